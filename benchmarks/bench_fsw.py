"""Flight-software figures: lockstep flights over UDP with plant and FSW as separate processes (real-time
factor end to end, FSW cycle time, allocation QP time, peak memory), and a real-time run at 100 Hz beside the
plant (deadline misses, jitter). Prints; never fails on a time.

    .venv/bin/python benchmarks/bench_fsw.py [--seeds N] [--mission missions/f9_downrange.yaml]
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

REPO = Path(__file__).resolve().parents[1]


def estimator_errors(out: Path) -> tuple[float, float, float, float]:
    """(position m, velocity m/s, attitude deg) maxima and the mean position+velocity NEES, from the FSW's
    nav.csv against the plant's truth.csv, joined on the frame's time_usec."""
    with (out / "fsw" / "nav.csv").open() as handle:
        nav = {int(r["time_usec"]): r for r in csv.DictReader(handle)}
    with (out / "plant" / "truth.csv").open() as handle:
        truth = {int(r["time_usec"]): r for r in csv.DictReader(handle)}
    pos = vel = att = 0.0
    nees = []
    for key, row in nav.items():
        t = truth.get(key)
        if t is None:
            continue
        dp = np.array([float(row[f"est_{a}_m"]) - float(t[f"pos_{a}_m"]) for a in "ned"])
        dv = np.array([float(row[f"est_v{a}_m_s"]) - float(t[f"vel_{a}_m_s"]) for a in "ned"])
        q_est = np.array([float(row[f"est_q{c}"]) for c in "wxyz"])
        q_true = np.array([float(t[f"q_{c}"]) for c in "wxyz"])
        sigma = np.array(
            [float(row[c]) for c in ("sig_n_m", "sig_e_m", "sig_d_m", "sig_vn_m_s", "sig_ve_m_s", "sig_vd_m_s")]
        )
        pos = max(pos, float(np.linalg.norm(dp)))
        vel = max(vel, float(np.linalg.norm(dv)))
        att = max(att, 2.0 * math.degrees(math.acos(min(1.0, abs(float(q_est @ q_true))))))
        nees.append(float(np.sum((np.concatenate((dp, dv)) / sigma) ** 2)))
    return pos, vel, att, float(np.mean(nees)) if nees else math.nan


@dataclass(frozen=True)
class Run:
    wall_s: float
    verdict: dict[str, Any]
    fsw: dict[str, Any]
    nav_errors: tuple[float, float, float, float]  # position m, velocity m/s, attitude deg maxima; mean NEES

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
    plant = subprocess.Popen(
        [*cli, "plant", str(mission), "--port", "0", "--out", str(out / "plant"), *mode, *common],
        cwd=REPO,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    assert plant.stdout is not None
    port = plant.stdout.readline().split()[1]
    fsw = subprocess.Popen(
        [*cli, "fsw", str(mission), "--plant", f"127.0.0.1:{port}", "--gcs", "127.0.0.1:9", "--out", str(out / "fsw"),
         *mode, *common],
        cwd=REPO,
        stderr=subprocess.DEVNULL,
    )  # fmt: skip
    plant.wait()
    wall = time.perf_counter() - started
    fsw.wait(60)
    verdict = json.loads((out / "plant" / "touchdown.json").read_text())
    summary = json.loads((out / "fsw" / "fsw.json").read_text())
    return Run(wall, verdict, summary, estimator_errors(out))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--mission", type=Path, default=REPO / "missions" / "f9_downrange.yaml")
    parser.add_argument("--seeds", type=int, default=3)
    parser.add_argument("--realtime-s", type=float, default=20.0, help="length of the real-time run")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="mission override")
    args = parser.parse_args()
    nan = float("nan")
    with tempfile.TemporaryDirectory() as tmp:
        print(f"== lockstep over UDP, {args.mission.name}, {args.seeds} seeds (plant and FSW as processes) ==")
        header = ("seed", "outcome", "t_s", "wall_s", "RTF", "vz", "vh", "tilt", "miss_m", "prop_kg", "exec_p50",
                  "exec_p99", "qp_p99", "rss_MB", "nav_pos", "nav_vel", "nav_att", "NEES")  # fmt: skip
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
                f"{loop['exec_time_p99_ms']:.3f}", f"{loop['alloc_solve_p99_ms']:.3f}", f"{run.fsw['peak_rss_mb']:.1f}",
                *(f"{v:.2f}" for v in run.nav_errors),
            )  # fmt: skip
            print(" ".join(f"{c:>8}" for c in cells))
        landed = sum(1 for r in runs if r.verdict["outcome"] == "landed")
        if runs:
            rtf = statistics.median(float(r.verdict.get("mission_time_s", 0.0)) / r.wall_s for r in runs)
            print(
                f"landed {landed} of {len(runs)} (target: all); real-time factor median {rtf:.1f}x (target >= 20x); "
                f"FSW cycle p99 worst {max(r.loop['exec_time_p99_ms'] for r in runs):.3f} ms (target < 2 ms); "
                f"allocation QP p99 worst {max(r.loop['alloc_solve_p99_ms'] for r in runs):.3f} ms (target < 0.3 ms); "
                f"FSW peak RSS {max(r.fsw['peak_rss_mb'] for r in runs):.0f} MB (target < 200 MB)"
            )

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
