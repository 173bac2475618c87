"""Flight-software figures: lockstep flights over UDP with plant and FSW as separate processes (real-time
factor end to end, FSW cycle time, allocation QP time, peak memory), and a real-time run at 100 Hz beside the
plant (deadline misses, jitter). Prints; never fails on a time.

    .venv/bin/python benchmarks/bench_fsw.py [--seeds N] [--mission missions/f9_downrange.yaml]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
ACCURACY_M = 10.0  # issue 3: within 10 m of the target (the mission's accuracy_radius_m)
sys.path.insert(0, str(REPO))  # run as a script from anywhere

from booster.link import bound_udp_socket  # noqa: E402
from booster.protocol import LOCALHOST  # noqa: E402
from groundstation.nav_check import NavErrors, nav_errors  # noqa: E402


@dataclass(frozen=True)
class Run:
    wall_s: float
    verdict: dict[str, Any]
    fsw: dict[str, Any]
    nav: NavErrors

    @property
    def touchdown(self) -> dict[str, float]:
        return self.verdict.get("touchdown") or {}

    @property
    def loop(self) -> dict[str, Any]:
        loop: dict[str, Any] = self.fsw["loop"]
        return loop


def fly(mission: Path, seed: int, out: Path, realtime: bool = False, extra: tuple[str, ...] = ()) -> Run:
    """Plant and FSW as two processes over loopback UDP, autostarted; returns the run's figures."""
    common = ["--seed", str(seed), "--set", "fsw.parameters.SEQ_AUTOSTART_S=0.5", *extra]
    mode = ["--realtime"] if realtime else []
    cli = [sys.executable, "-m", "booster.cli"]
    started = time.perf_counter()
    # As `booster fly` does: the plant's socket bound here and handed down, so the FSW starts beside it.
    with bound_udp_socket(LOCALHOST) as plant_socket:
        port = plant_socket.getsockname()[1]
        fd = plant_socket.fileno()
        plant = subprocess.Popen(
            [*cli, "plant", str(mission), "--socket-fd", str(fd), "--out", str(out / "plant"), *mode, *common],
            cwd=REPO,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            pass_fds=(fd,),
        )
    fsw = subprocess.Popen(
        [*cli, "fsw", str(mission), "--plant", f"{LOCALHOST}:{port}", "--gcs", "127.0.0.1:9", "--out", str(out / "fsw"),
         *mode, *common],
        cwd=REPO,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    plant.wait()
    wall = time.perf_counter() - started
    fsw.wait(60)
    verdict = json.loads((out / "plant" / "touchdown.json").read_text())
    summary = json.loads((out / "fsw" / "fsw.json").read_text())
    return Run(wall, verdict, summary, nav_errors(out / "fsw" / "nav.csv", out / "plant" / "truth.csv"))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--mission", type=Path, default=REPO / "missions" / "f9_downrange.yaml")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--realtime-s", type=float, default=20.0, help="length of the real-time run (0: none)")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="mission override")
    args = parser.parse_args()
    nan = float("nan")
    with tempfile.TemporaryDirectory() as tmp:
        print(f"== lockstep over UDP, {args.mission.name}, {args.seeds} seeds (plant and FSW as processes) ==")
        header = ("seed", "outcome", "t_s", "wall_s", "RTF", "vz", "vh", "tilt", "miss_m", "prop_kg", "exec_p50",
                  "exec_p99", "ans_p99", "qp_p99", "rss_MB", "anon_MB", "file_MB", "nav_pos", "nav_vel", "nav_att",
                  "NEES")  # fmt: skip
        print(" ".join(f"{h:>8}" for h in header))
        runs = []
        for seed in range(1, args.seeds + 1):
            overrides = tuple(item for value in args.set for item in ("--set", value))
            run = fly(args.mission, seed, Path(tmp) / f"s{seed}", extra=overrides)
            runs.append(run)
            td, loop = run.touchdown, run.loop
            t = float(run.verdict.get("mission_time_s", 0.0))
            cells = (
                f"{seed}", run.verdict["outcome"], f"{t:.1f}", f"{run.wall_s:.1f}", f"{t / run.wall_s:.1f}",
                f"{td.get('vertical_speed_m_s', nan):.2f}", f"{td.get('horizontal_speed_m_s', nan):.2f}",
                f"{td.get('tilt_deg', nan):.1f}", f"{td.get('miss_distance_m', nan):.1f}",
                f"{td.get('propellant_remaining_kg', nan):.0f}", f"{loop['exec_time_p50_ms']:.3f}",
                f"{loop['exec_time_p99_ms']:.3f}", f"{loop['answer_time_p99_ms']:.3f}",
                f"{loop['alloc_solve_p99_ms']:.3f}", f"{run.fsw['peak_rss_mb']:.1f}",
                f"{(run.fsw.get('rss_at_end') or {}).get('anonymous_mb', nan):.1f}",
                f"{(run.fsw.get('rss_at_end') or {}).get('file_mb', nan):.1f}",
                f"{run.nav.position_max_m:.2f}", f"{run.nav.velocity_max_m_s:.2f}",
                f"{run.nav.attitude_max_deg:.2f}", f"{run.nav.nees_mean:.2f}",
            )  # fmt: skip
            print(" ".join(f"{c:>8}" for c in cells))
        landed = [r for r in runs if r.verdict["outcome"] == "landed"]
        accurate = [r for r in landed if r.touchdown.get("miss_distance_m", nan) <= ACCURACY_M]
        if runs:
            rtf = statistics.median(float(r.verdict.get("mission_time_s", 0.0)) / r.wall_s for r in runs)
            for name in ("vertical_speed_m_s", "horizontal_speed_m_s", "tilt_deg", "miss_distance_m"):
                values = [float(r.touchdown[name]) for r in runs if name in r.touchdown]
                if values:
                    print(
                        f"touchdown {name}: median {statistics.median(values):.2f}, "
                        f"worst {max(values):.2f} over {len(values)} flights"
                    )
            print(
                f"landed (the mission's limits, on the deck) {len(landed)} of {len(runs)}; landed within "
                f"{ACCURACY_M:g} m of the target (issue 3) {len(accurate)} of {len(runs)} (target: all); "
                f"real-time factor median {rtf:.1f}x (target >= 20x); "
                f"FSW cycle p99 worst {max(r.loop['exec_time_p99_ms'] for r in runs):.3f} ms (target < 2 ms), "
                f"of which before the answer {max(r.loop['answer_time_p99_ms'] for r in runs):.3f} ms; "
                f"allocation QP p99 worst {max(r.loop['alloc_solve_p99_ms'] for r in runs):.3f} ms (target < 0.3 ms); "
                f"FSW peak RSS {max(r.fsw['peak_rss_mb'] for r in runs):.0f} MB (target < 200 MB; anon_MB and "
                "file_MB split the resident memory at the end into private and mapped files, whose share of a "
                "shared library varies with the kernel's page cache)"
            )

            # Where a lockstep frame's wall time goes (the plant's link figures and the FSW's task table).
            frames = sum(int(r.verdict["link"]["hil_frames"]) for r in runs)
            wall = sum(float(r.verdict["link"]["wall_time_s"]) for r in runs)
            waited = sum(float(r.verdict["link"]["answer_wait_s"]) for r in runs)
            tasks: dict[str, float] = {}
            for r in runs:
                for name, t in r.loop["tasks"].items():
                    tasks[name] = tasks.get(name, 0.0) + t["mean_ms"] * t["runs"] / frames
            print(
                f"per lockstep frame {1e3 * wall / frames:.3f} ms: the plant {1e3 * (wall - waited) / frames:.3f} ms "
                f"(physics, sensors, encoding, truth log, start-up), waiting for the FSW's answer "
                f"{1e3 * waited / frames:.3f} ms; the FSW's tasks (mean ms per frame; 'answer' phase: read_sensors "
                "to command, the rest while the plant steps): " + ", ".join(f"{k} {v:.3f}" for k, v in tasks.items())
            )

        if args.realtime_s <= 0.0:
            return  # no real-time run asked for
        print(f"\n== real time at 100 Hz beside the plant, {args.realtime_s:g} s of terminal_descent ==")
        limit = ("--set", f"simulation.time_limit_s={args.realtime_s}")
        run = fly(REPO / "missions" / "terminal_descent.yaml", 1, Path(tmp) / "rt", realtime=True, extra=limit)
        loop = run.loop
        cycles, misses = loop["cycles"], loop["deadline_misses"]
        print(
            f"cycles {cycles}, deadline misses {misses} ({100.0 * misses / max(cycles, 1):.3f} %, target < 0.1 %), "
            f"jitter p99 {loop['jitter_p99_ms']:.3f} ms (target < 1 ms), exec p99 {loop['exec_time_p99_ms']:.3f} ms"
        )
        tasks = loop["tasks"]
        print(
            "where the cycle goes (mean ms per run): " + ", ".join(f"{k} {v['mean_ms']:.3f}" for k, v in tasks.items())
        )


if __name__ == "__main__":
    main()
