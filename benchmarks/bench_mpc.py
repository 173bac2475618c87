"""Attitude MPC speed and tracking: closed loops on a rigid body flying the thesis's pitch profile.

Run from the repo root:  .venv/bin/python benchmarks/bench_mpc.py

For each configuration (ours: Ts 0.02 s, N 20; the thesis's: Ts 0.1 s, N 5, Nc 2) the MPC is called every Ts
with the setpoints over its horizon, the stage (thesis inertia at m0, Euler's equations, RK4) integrated in
between, for the whole profile: ramp 45 -> 175 deg at 5 deg/s, hold 4 s, ramp down to 90 deg, hold. Printed:
OSQP's solve time (run_time: value update, factorisation and iterations) p50/p99/max, the wall time of a
whole `update` call (Python around the solver included), iterations, fallbacks (the PID flies those samples,
as in the FSW), and the pitch error against the setpoint. Nothing here passes or fails on a time; the issue's
target is printed beside the figures.
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

import argparse  # noqa: E402
import math  # noqa: E402
import os  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from dataclasses import dataclass, replace  # noqa: E402

import numpy as np  # noqa: E402
import osqp  # noqa: E402

from booster.frames import thesis_pitch_rad  # noqa: E402
from booster.mission import load_mission  # noqa: E402
from fsw.attitude_mpc import THESIS_SETTINGS, AttitudeMpc, MpcSettings  # noqa: E402
from fsw.control import AttitudeController, AttitudeGains, attitude_gains  # noqa: E402
from fsw.params import ParamStore  # noqa: E402
from fsw.vehicle_model import VehicleModel  # noqa: E402
from tests.fsw.rigid_body import RigidBody, pitch_axis, pitch_quat  # noqa: E402

THESIS_PITCH = REPO_ROOT / "missions" / "thesis_pitch.yaml"
TARGET_P99_MS = 1.0  # issue 5: horizon >= 20 at >= 50 Hz, solve p99 under 1 ms
THESIS_MEAN_DEG, THESIS_MAX_DEG = 0.078, 0.412  # ERRATA.md, section 6 table (MPC)
SUBSTEPS = 10  # RK4 steps of the body per MPC sample
DURATION_S = 80.0


def pitch_profile_rad(t_s: float) -> float:
    """The thesis's setpoint shape: ramp from theta0 = 45 deg to 175, hold, ramp down to 90, hold."""
    up_end = (175.0 - 45.0) / 5.0
    hold_end = up_end + 4.0
    if t_s < up_end:
        return math.radians(45.0 + 5.0 * t_s)
    if t_s < hold_end:
        return math.radians(175.0)
    return math.radians(max(90.0, 175.0 - 5.0 * (t_s - hold_end)))


@dataclass(frozen=True, slots=True)
class Case:
    name: str
    settings: MpcSettings
    moment_limit_n_m: float
    moment_rate_n_m_s: float
    disturbance_n_m: float = 0.0


@dataclass(frozen=True, slots=True)
class Result:
    solve_s: np.ndarray
    call_s: np.ndarray
    iterations: np.ndarray
    fallbacks: int
    error_deg: np.ndarray


def pid_gains() -> AttitudeGains:
    """The flight PID, from the parameter table: the fallback."""
    return attitude_gains(ParamStore())


def fly(case: Case, inertia: tuple[float, float, float]) -> Result:
    s = case.settings
    ts = s.sample_time_s
    mpc = AttitudeMpc(s)
    pid = AttitudeController(pid_gains())
    accel_limit = (
        case.moment_limit_n_m / inertia[0],
        case.moment_limit_n_m / inertia[1],
        case.moment_limit_n_m / inertia[2],
    )
    body = RigidBody(pitch_quat(pitch_profile_rad(0.0)), np.zeros(3), inertia)
    d = np.array((0.0, case.disturbance_n_m, 0.0))
    calls = round(DURATION_S / ts)
    solve_s, call_s, iterations, error = np.empty(calls), np.empty(calls), np.empty(calls), np.empty(calls)
    for k in range(calls):
        t = k * ts
        ahead = [pitch_axis(pitch_profile_rad(t + j * ts)) for j in range(1, s.horizon + 1)]
        q = (float(body.q[0]), float(body.q[1]), float(body.q[2]), float(body.q[3]))
        started = time.perf_counter()
        out = mpc.update(
            q,
            body.omega,
            pitch_axis(pitch_profile_rad(t)),
            inertia,
            (case.moment_limit_n_m,) * 3,
            (case.moment_rate_n_m_s,) * 3,
            d,  # the disturbance known exactly (the observer's job, tested in tests/fsw)
            ahead,
        )
        call_s[k] = time.perf_counter() - started
        solve_s[k] = out.solve_time_s
        iterations[k] = out.iterations
        # A fallback flies the PID for this sample, as the FSW will; the MPC's next increment starts from it.
        if out.fallback:
            pid_out = pid.update(q, body.omega, pitch_axis(pitch_profile_rad(t)), inertia, accel_limit, ts)
            moment = np.clip(np.array(pid_out.moment_b_n_m), -case.moment_limit_n_m, case.moment_limit_n_m)
        else:
            moment = np.array(out.moment_b_n_m)
        mpc.applied(moment)
        for _ in range(SUBSTEPS):
            body.step(moment + d, ts / SUBSTEPS)
        q = (float(body.q[0]), float(body.q[1]), float(body.q[2]), float(body.q[3]))
        error[k] = math.degrees(thesis_pitch_rad(q, 0.0) - pitch_profile_rad(t + ts))
    return Result(solve_s, call_s, iterations, mpc.fallbacks, error)


def ms(values: np.ndarray, pct: float) -> str:
    return f"{np.percentile(values, pct) * 1e3:6.3f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--horizon", type=int, default=MpcSettings().horizon, help="N of our configuration")
    parser.add_argument("--control-horizon", type=int, default=MpcSettings().control_horizon)
    parser.add_argument("--sample-time", type=float, default=MpcSettings().sample_time_s, help="s")
    args = parser.parse_args()
    ours = replace(
        MpcSettings(), horizon=args.horizon, control_horizon=args.control_horizon, sample_time_s=args.sample_time
    )
    inertia = VehicleModel(load_mission(THESIS_PITCH)).inertia_kg_m2(228_000.0)
    # Gimbal-class authority (3 engines x 854 kN x sin 10 deg x ~16 m ~ 7e6 N m) and the ideal wrench of
    # missions/thesis_pitch.yaml (1e8 N m); moment rate: full authority in 0.5 s.
    cases = [
        Case(f"ours   Ts {ours.sample_time_s:g} N {ours.horizon} Nc {ours.control_horizon}", ours, 1e7, 2e7),
        Case(f"ours   Ts {ours.sample_time_s:g} N {ours.horizon} Nc {ours.control_horizon}", ours, 1e8, 2e8),
        Case(f"ours   Ts {ours.sample_time_s:g} N {ours.horizon} Nc {ours.control_horizon}", ours, 1e7, 2e7, 1e6),
        Case("thesis Ts 0.1 N 5 Nc 2", THESIS_SETTINGS, 1e7, 2e7),
        Case("thesis Ts 0.1 N 5 Nc 2", THESIS_SETTINGS, 1e8, 2e8),
        Case("thesis Ts 0.1 N 5 Nc 2", THESIS_SETTINGS, 1e7, 2e7, 1e6),
        # Real-time mode: a 1 ms wall-clock budget; late solves fall back to the PID (load-dependent).
        Case("ours, 1 ms budget", replace(ours, solve_budget_s=1e-3), 1e7, 2e7),
        # The same QP before its states are eliminated (fsw.mpc_condensing): what condensing saves.
        Case("ours, sparse QP", replace(ours, condensed=False), 1e7, 2e7),
        Case("thesis, sparse QP", replace(THESIS_SETTINGS, condensed=False), 1e7, 2e7),
    ]
    print(
        f"attitude MPC benchmark: python {platform.python_version()}, osqp {osqp.__version__}, numpy {np.__version__}"
    )
    load = os.getloadavg()
    print(f"{os.cpu_count()} CPUs, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} (other work stretches tails)")
    print(f"stage inertia (Ixx, Iyy, Izz) = ({inertia[0]:.4g}, {inertia[1]:.4g}, {inertia[2]:.4g}) kg m2 at 228 t")
    print(f"profile 45 -> 175 -> 90 deg at 5 deg/s, {DURATION_S:g} s; target: solve p99 < {TARGET_P99_MS} ms")
    print(f"thesis MPC for reference: pitch error mean {THESIS_MEAN_DEG} deg, max {THESIS_MAX_DEG} deg")
    print()
    header = (
        f"{'configuration':24} {'|M|max N m':>10} {'dist N m':>8} {'vars':>4} {'cons':>4} {'nnzA':>5} {'calls':>5} "
        f"{'solve p50/p99/max ms':>22} {'call p50/p99 ms':>16} {'iter p50/p99/max':>16} {'fallbk':>6} "
        f"{'err mean/max deg':>17} {'(t>3s)':>15}"
    )
    print(header)
    print("-" * len(header))
    for case in cases:
        result = fly(case, inertia)
        mpc = AttitudeMpc(case.settings)
        it = result.iterations
        err = np.abs(result.error_deg)
        after = err[np.arange(len(err)) * case.settings.sample_time_s >= 3.0]
        print(
            f"{case.name:24} {case.moment_limit_n_m:10.0e} {case.disturbance_n_m:8.0e} {mpc.n_var:4d} {mpc.n_con:4d} "
            f"{mpc.nnz_A:5d} {len(it):5d} "
            f"{ms(result.solve_s, 50)}/{ms(result.solve_s, 99)}/{result.solve_s.max() * 1e3:6.3f} "
            f"{ms(result.call_s, 50)}/{ms(result.call_s, 99)} "
            f"{np.percentile(it, 50):5.0f}/{np.percentile(it, 99):4.0f}/{it.max():4.0f} {result.fallbacks:6d} "
            f"{err.mean():8.4f}/{err.max():7.3f}  {after.mean():7.4f}/{after.max():6.3f}"
        )


if __name__ == "__main__":
    main()
