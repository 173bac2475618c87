"""Landing guidance speed: the 3-D convex burn (fsw/powered_descent.py) and the lateral plan it stands beside.

Run from the repo root:  .venv/bin/python benchmarks/bench_landing.py [--seeds 1,2] [--cases 20]

1. Plant-free: point masses that cannot hover (tests/fsw/point_mass.py: floor 12, full 30 m/s^2), coasting
   from random states at 900-1800 m and 110-170 m/s, light where the braking curve at 85 % says and are flown
   on the plan re-solved at 10 Hz (the lean lagging 0.5 s); each descent's first solve starts cold. Printed:
   OSQP's solve time (run_time) p50/p99/max, the whole call's (building the problem's values, the solve,
   putting the inputs inside the limits), iterations, the solves that failed (the caller's law flies those),
   and the miss at the aim.
2. Flights: `missions/f9_downrange.yaml` in lockstep in-process with GDN_PDG = 1 (the 3-D burn) and 0 (the
   speed profile with the lateral plan), the landing planner's solve times and the touchdown.

Nothing here passes or fails on a time; the issue's target (solve p99 under 10 ms at its rate) is printed
beside the figures.
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

import argparse  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from booster.mission import load_mission  # noqa: E402
from experiments.inprocess import fly_inprocess  # noqa: E402
from fsw.powered_descent import BurnReference, PoweredDescentQP, braking_curve  # noqa: E402
from tests.fsw import point_mass  # noqa: E402
from tests.fsw.point_mass import FULL, WEIGHTS, G, rk4  # noqa: E402

F9 = REPO_ROOT / "missions" / "f9_downrange.yaml"
TARGET_P99_MS = 10.0  # issue 5: landing guidance solve p99 under 10 ms at its rate
CEILING_SHARE, STEPS = 0.85, 25


def reference(t_go_s: float) -> BurnReference:
    return point_mass.reference(t_go_s, STEPS)


def plant_free(cases: int) -> None:
    rng = np.random.default_rng(5)
    curve = braking_curve(0.0, 3000.0, CEILING_SHARE * FULL, G, lambda h: 0.0)
    solve_ms: list[float] = []
    call_ms: list[float] = []
    iterations: list[int] = []
    misses: list[float] = []
    failures = solves = 0
    for _ in range(cases):
        qp = PoweredDescentQP(STEPS, WEIGHTS)
        x = np.zeros(8)
        x[:2] = rng.uniform(-60.0, 60.0, 2)
        x[2] = -rng.uniform(900.0, 1800.0)
        x[3:5] = rng.uniform(-6.0, 6.0, 2)
        x[5] = rng.uniform(110.0, 170.0)
        dt, t = 0.01, 0.0
        while x[5] - curve.speed_at(-x[2]) < 0.0:
            x = rk4(x, np.zeros(3), dt)
            t += dt
        end = t + curve.time_at(-x[2])
        u = np.array([0.0, 0.0, CEILING_SHARE * FULL])
        plan = None
        frame = 0
        while t < end - 1e-9:
            if (plan is None or frame % 10 == 0) and end - t > 1.0:
                start = time.perf_counter()
                new = qp.solve(t, x[:3], x[3:6], x[6:8], u, reference(end - t))
                call_ms.append((time.perf_counter() - start) * 1e3)
                solves += 1
                if new.ok:
                    plan = new
                    solve_ms.append(new.solve_time_s * 1e3)
                    iterations.append(new.iterations)
                else:
                    failures += 1
            frame += 1
            u = plan.input_at(t) if plan is not None else u
            x = rk4(x, u, dt)
            t += dt
        misses.append(float(np.linalg.norm(x[:3])))
    s = np.array(solve_ms)
    print(f"plant-free, {cases} descents, N {STEPS}, re-solved at 10 Hz: {solves} solves, {failures} failed")
    print(
        f"  solve ms p50 {np.percentile(s, 50):.2f}  p99 {np.percentile(s, 99):.2f}  max {s.max():.2f}"
        f"   (target p99 < {TARGET_P99_MS:g} ms)   iterations p50 {np.median(iterations):.0f}"
        f" p99 {np.percentile(iterations, 99):.0f}"
    )
    print(f"  whole call ms p50 {np.percentile(call_ms, 50):.2f}  p99 {np.percentile(call_ms, 99):.2f}")
    print(f"  miss at the aim: median {np.median(misses):.3f} m, worst {max(misses):.3f} m")


def flights(seeds: list[int]) -> None:
    for pdg in (1, 0):
        times: list[float] = []
        outcomes: list[str] = []
        for seed in seeds:
            mission = load_mission(F9, (f"fsw.parameters.GDN_PDG={pdg}",))
            run = fly_inprocess(mission, seed)
            g = run.executive.fsw.guidance
            times += [t * 1e3 for t in (g.burn.solve_times_s if pdg else g.plan_solve_times_s)]
            td = run.touchdown
            outcomes.append(
                f"seed {seed}: {td.outcome} miss {td.miss_distance_m:.1f} m" if td is not None else f"seed {seed}: -"
            )
        s = np.array(times)
        name = "3-D burn (GDN_PDG 1)" if pdg else "lateral plan (GDN_PDG 0)"
        print(f"{name}: {len(s)} solves over {len(seeds)} flights")
        if len(s):
            print(f"  solve ms p50 {np.percentile(s, 50):.2f}  p99 {np.percentile(s, 99):.2f}  max {s.max():.2f}")
        print("  " + "; ".join(outcomes))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", type=int, default=20, help="plant-free descents")
    parser.add_argument("--seeds", default="1,2", help="f9_downrange flights per guidance (comma-separated)")
    args = parser.parse_args()
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    plant_free(args.cases)
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    if seeds:
        flights(seeds)


if __name__ == "__main__":
    main()
