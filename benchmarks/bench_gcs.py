"""Ground-station figures: does it keep up? Lockstep `booster fly` flights with the rerun sink on and off (wall
time of the flight, from MISSION_START to the end; target: on at most 15 % slower than off), and the
telemetry the FSW sent against what the ground station received and the tlog holds (target: no drops).
Also the ground station's own CPU time, on and off: less noisy than wall time on a shared machine.
Prints; never fails on a time.

    .venv/bin/python benchmarks/bench_gcs.py [--mission missions/f9_downrange.yaml] [--repeats 2]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from pymavlink import mavutil

REPO = Path(__file__).resolve().parents[1]
VEHICLE_SYSID = 1  # booster.protocol.SYSID_VEHICLE (this script runs without the package on the path)


def fly(mission: Path, out: Path, seed: int, rerun: bool) -> tuple[float, dict[str, Any]]:
    args = [sys.executable, "-m", "booster.cli", "fly", str(mission), "--seed", str(seed), "--out", str(out)]
    if not rerun:
        args.append("--no-rerun")
    started = time.perf_counter()
    subprocess.run(args, cwd=REPO, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, check=False)
    wall = time.perf_counter() - started
    report: dict[str, Any] = json.loads((out / "report.json").read_text())
    return wall, report


def flight_wall_s(report: dict[str, Any]) -> float:
    """Wall time of the flight itself: mission time over the real-time factor."""
    return float(report["flight"]["duration_s"]) / float(report["realtime_factor"])


def tlog_from_vehicle(path: Path) -> int:
    log = mavutil.mavlink_connection(str(path), dialect="development")
    count = 0
    while (message := log.recv_match()) is not None:
        count += message.get_srcSystem() == VEHICLE_SYSID
    return count


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--mission", type=Path, default=REPO / "missions" / "f9_downrange.yaml")
    parser.add_argument("--repeats", type=int, default=2, help="flights per setting, interleaved on/off")
    parser.add_argument("--seed", type=int, default=1)
    args = parser.parse_args()
    walls: dict[bool, list[float]] = {True: [], False: []}
    totals: dict[bool, list[float]] = {True: [], False: []}
    cpu: dict[bool, list[float]] = {True: [], False: []}
    print(f"== booster fly {args.mission.name}, lockstep, seed {args.seed}: rerun sink on vs off ==")
    header = ("sink", "run", "outcome", "mission_s", "flight_wall_s", "total_wall_s", "RTF", "gcs_cpu_s", "fsw_sent",
              "gcs_recv", "tlog_vehicle", "dropped")  # fmt: skip
    print(" ".join(f"{h:>13}" for h in header))
    with tempfile.TemporaryDirectory() as tmp:
        for repeat in range(args.repeats):
            for rerun in (False, True):
                out = Path(tmp) / f"{'on' if rerun else 'off'}{repeat}"
                total, report = fly(args.mission, out, args.seed, rerun)
                link = report["link"]
                sent, received = link["fsw_messages_sent"], link["gcs_messages"]
                in_tlog = tlog_from_vehicle(out / "flight.tlog")
                wall = flight_wall_s(report)
                walls[rerun].append(wall)
                totals[rerun].append(total)
                mission_s = report["flight"]["duration_s"]
                cpu[rerun].append(report["gcs_cpu_s"])
                cells = ("on" if rerun else "off", repeat + 1, report["outcome"], f"{mission_s:.1f}", f"{wall:.2f}",
                         f"{total:.2f}", f"{report['realtime_factor']:.1f}", f"{report['gcs_cpu_s']:.2f}", sent,
                         received, in_tlog, sent - in_tlog)  # fmt: skip
                print(" ".join(f"{c!s:>13}" for c in cells))
    on, off = statistics.median(walls[True]), statistics.median(walls[False])
    print(
        f"flight wall time median: sink off {off:.2f} s, sink on {on:.2f} s, ratio {on / off:.3f} "
        f"({100.0 * (on / off - 1.0):+.1f} %, target <= +15 %); whole command median: off "
        f"{statistics.median(totals[False]):.2f} s, on {statistics.median(totals[True]):.2f} s"
    )
    print(
        f"ground-station CPU median: sink off {statistics.median(cpu[False]):.2f} s, "
        f"on {statistics.median(cpu[True]):.2f} s (on a shared machine the CPU the sink adds is what can slow a "
        "lockstep flight)"
    )


if __name__ == "__main__":
    main()
