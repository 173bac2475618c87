"""Plant performance: physics step cost, open-loop and HIL lockstep real-time factors, memory, profile.

Run from the repo root:  .venv/bin/python benchmarks/bench_plant.py

It only measures and prints; no figure is a pass/fail (timings depend on the machine). The targets from the
issue are printed beside the figures for the reader to compare.
"""

from __future__ import annotations

import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
if str(REPO_ROOT) not in sys.path:
    sys.path.insert(0, str(REPO_ROOT))

import cProfile  # noqa: E402
import json  # noqa: E402
import multiprocessing as mp  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from multiprocessing.synchronize import Event as EventType  # noqa: E402

import numpy as np  # noqa: E402

from booster import protocol as p  # noqa: E402
from booster.link import MavEndpoint, UdpTransport, mavlink  # noqa: E402
from booster.mission import Mission, load_mission  # noqa: E402
from booster.protocol import N_CHANNELS, Channel, validate_controls  # noqa: E402
from plant.actuators import ActuatorCommand  # noqa: E402
from plant.dynamics import rk4_step  # noqa: E402
from plant.open_loop import OpenLoopResult, run_open_loop  # noqa: E402
from plant.server import HilServer, ServerResult  # noqa: E402
from plant.simulation import Plant  # noqa: E402

MISSIONS = REPO_ROOT / "missions"
F9_DOWNRANGE = MISSIONS / "f9_downrange.yaml"
THESIS_OPENLOOP = MISSIONS / "thesis_openloop.yaml"
HIL_TIME_LIMIT = "simulation.time_limit_s=30"

# Targets from the issue (printed, never enforced).
TARGET_OPEN_LOOP_RTF = 50.0
TARGET_HIL_OVERHEAD_MS = 0.2
TARGET_PEAK_MEMORY_MB = 150.0

STEP_SAMPLES = 10_000  # rk4_step calls timed one by one
FRAME_SAMPLES = 4_000  # Plant frames timed one by one
WARMUP_FRAMES = 300  # 3 s: engine lit (1.5 s ignition delay), fins deployed (2 s), throttle settled
OPEN_LOOP_REPEATS = 3
PROFILE_TOP = 12

WIDTH = 104


# --- small helpers ----------------------------------------------------------------------------------------
def percentile(values: Sequence[float], q: float) -> float:
    return float(np.percentile(np.asarray(values, dtype=float), q))


def median(values: Sequence[float]) -> float:
    return percentile(values, 50.0)


def heading(title: str) -> None:
    print()
    print(f"== {title} ".ljust(WIDTH, "="))


def row(label: str, value: str, target: str = "", note: str = "") -> None:
    print(f"  {label:<44} {value:>18}  {target:<10} {note}")


def table_header() -> None:
    row("", "figure", "target", "")
    print("  " + "-" * (WIDTH - 2))


def controls_command(mission: Mission, controls: list[float]) -> ActuatorCommand:
    ideal = mission.vehicle.actuators == "ideal_wrench"
    valid = validate_controls(controls, ideal_wrench=ideal)
    plant_scaling = Plant(mission, seed=0).scaling
    return ActuatorCommand.from_controls(valid, plant_scaling, ideal)


# --- 1. one physics step with all forces on -----------------------------------------------------------
def all_forces_controls() -> list[float]:
    c = [0.0] * N_CHANNELS
    c[Channel.SEPARATION] = 1.0
    c[Channel.ENGINES] = 1.0
    c[Channel.THROTTLE] = 0.7
    c[Channel.GIMBAL_PITCH] = 0.2
    c[Channel.GIMBAL_YAW] = -0.1
    c[Channel.FINS_DEPLOY] = 1.0
    c[Channel.FIN_1], c[Channel.FIN_2], c[Channel.FIN_3], c[Channel.FIN_4] = 0.3, -0.2, 0.25, -0.15
    c[Channel.COLD_GAS_1_Z], c[Channel.COLD_GAS_1_Y] = 0.5, -0.3
    c[Channel.COLD_GAS_2_Z], c[Channel.COLD_GAS_2_Y] = -0.4, 0.2
    return c


def bench_physics_step() -> None:
    heading("1. Physics step, all forces on (f9_downrange: thrust, aero, fins, cold gas, wind+turbulence)")
    mission = load_mission(F9_DOWNRANGE)
    command = controls_command(mission, all_forces_controls())
    plant = Plant(mission, seed=1)
    for _ in range(WARMUP_FRAMES):
        plant.step_frame(command)
    a = plant.actuators
    inp = plant._inputs()
    active = {
        "thrust": plant.thrust_n() > 0.0,
        "fins": a.fins_deployed >= 1.0 and any(f != 0.0 for f in a.fins_rad),
        "cold gas": any(g != 0.0 for g in a.cold_gas),
        "aero": mission.environment.aerodynamics,
        "turbulence": plant._turbulence is not None,
        "wind": any(w != 0.0 for w in inp.wind_ned_m_s),
    }
    print(
        f"  state after {WARMUP_FRAMES} warm-up frames: alt {-plant.state[2] / 1000:.1f} km, "
        f"thrust {plant.thrust_n() / 1000:.0f} kN, throttle {a.throttle:.2f}, fins {a.fins_deployed:.1f}; "
        f"active: " + ", ".join(f"{k}={'on' if v else 'OFF'}" for k, v in active.items())
    )
    print(f"  physics {mission.simulation.physics_rate_hz:g} Hz, {plant.substeps} substeps per FSW frame")

    # rk4_step alone: 4 derivative evaluations, the state carried on with the inputs held.
    model, dt = plant.model, plant.dt_s
    y = list(plant.state)
    clock = time.perf_counter_ns
    step_us: list[float] = []
    for _ in range(STEP_SAMPLES):
        t0 = clock()
        y = rk4_step(model, y, inp, dt)
        step_us.append((clock() - t0) / 1e3)
    deriv_us: list[float] = []
    for _ in range(STEP_SAMPLES):
        t0 = clock()
        model.derivative(y, inp)
        deriv_us.append((clock() - t0) / 1e3)

    # A whole frame: Plant.advance (actuators, wind, RK4, contact) + observe (loads, sensors, truth).
    adv_us: list[float] = []
    obs_us: list[float] = []
    frame_us: list[float] = []
    for _ in range(FRAME_SAMPLES):
        t0 = clock()
        plant.advance(command)
        t1 = clock()
        plant.observe()
        t2 = clock()
        adv_us.append((t1 - t0) / 1e3)
        obs_us.append((t2 - t1) / 1e3)
        frame_us.append((t2 - t0) / 1e3)
    if plant.finished is not None:
        print("  WARNING: the stage touched down during the frame benchmark; figures are not representative")
    n = plant.substeps
    print(f"  {'microseconds':<44} {'median':>10} {'p90':>10} {'samples':>9}")
    print("  " + "-" * (WIDTH - 2))
    for label, values, scale in (
        ("RigidBodyModel.derivative (1 evaluation)", deriv_us, 1),
        ("rk4_step (1 physics step = 4 evaluations)", step_us, 1),
        ("Plant.advance, per frame", adv_us, 1),
        ("Plant.observe, per frame", obs_us, 1),
        ("Plant.advance + observe, per frame", frame_us, 1),
        (f"Plant.advance + observe, per physics step (/{n})", frame_us, n),
    ):
        print(
            f"  {label:<44} {median(values) / scale:>10.1f} {percentile(values, 90) / scale:>10.1f} "
            f"{len(values):>9}"
        )


# --- 2. open-loop real-time factor ----------------------------------------------------------------------
def timed_open_loop(mission: Mission) -> tuple[OpenLoopResult, float]:
    with tempfile.TemporaryDirectory(prefix="bench_plant_") as tmp:
        t0 = time.perf_counter()
        result = run_open_loop(mission, seed=1, out_dir=Path(tmp))
        return result, time.perf_counter() - t0


def bench_open_loop() -> None:
    heading("2. Open-loop real-time factor (thesis_openloop, run_open_loop end to end incl. truth.csv)")
    mission = load_mission(THESIS_OPENLOOP)
    runs = [timed_open_loop(mission) for _ in range(OPEN_LOOP_REPEATS)]
    result = runs[0][0]
    walls = [w for _, w in runs]
    rtfs = [r.duration_s / w for r, w in runs]
    print(
        f"  {result.frames} frames, {result.duration_s:.2f} s simulated, outcome {result.outcome}; "
        f"physics {mission.simulation.physics_rate_hz:g} Hz, FSW {mission.fsw.rate_hz:g} Hz"
    )
    table_header()
    row("wall time per run, best / median", f"{min(walls):.3f} / {median(walls):.3f} s")
    row("wall per frame (median run)", f"{median(walls) / result.frames * 1e6:.1f} us")
    row("real-time factor, best", f"{max(rtfs):.1f}x", f">= {TARGET_OPEN_LOOP_RTF:g}x")
    row("real-time factor, median", f"{median(rtfs):.1f}x", f">= {TARGET_OPEN_LOOP_RTF:g}x")


# --- 3. HIL lockstep over real UDP ------------------------------------------------------------------------
def fsw_peer(plant_port: int, ready: EventType) -> None:
    """A minimal FSW in its own process: HEARTBEAT, then one HIL_ACTUATOR_CONTROLS per HIL_SENSOR."""
    transport = UdpTransport(p.LOCALHOST, 0, remote=(p.LOCALHOST, plant_port))
    endpoint = MavEndpoint(transport, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT)
    controls = [0.0] * N_CHANNELS
    controls[Channel.SEPARATION] = 1.0
    ready.set()
    endpoint.send(
        endpoint.mav.heartbeat_encode(mavlink.MAV_TYPE_ROCKET, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0)
    )
    last_heard = time.monotonic()
    try:
        while time.monotonic() - last_heard < p.PEER_SILENT_S:
            for message in endpoint.recv(0.5):
                last_heard = time.monotonic()
                kind = message.get_type()
                if kind == "HIL_SENSOR":
                    endpoint.send(
                        mavlink.MAVLink_hil_actuator_controls_message(
                            message.time_usec, controls, p.HIL_MODE_ARMED, p.HIL_FLAG_LOCKSTEP
                        )
                    )
                elif kind == "STATUSTEXT" and str(message.text).startswith(
                    (p.PLANT_END_PREFIX, p.PLANT_TOUCHDOWN_PREFIX)
                ):
                    return
    finally:
        endpoint.close()


@dataclass(slots=True)
class HilRun:
    result: ServerResult | None = None
    error: BaseException | None = None


def step_frame_wall_per_frame(mission: Mission, command: ActuatorCommand, frames: int) -> float:
    """Wall seconds per frame of Plant.step_frame alone (no link), same mission, seed and command."""
    plant = Plant(mission, seed=1)
    t0 = time.perf_counter()
    for _ in range(frames):
        plant.step_frame(command)
    return (time.perf_counter() - t0) / frames


def bench_hil() -> None:
    heading("3. HIL lockstep over UDP (thesis_openloop, 30 s; FSW peer in a separate process)")
    mission = load_mission(THESIS_OPENLOOP, overrides=(HIL_TIME_LIMIT,))
    transport = UdpTransport(p.LOCALHOST, 0)
    endpoint = MavEndpoint(transport, p.SYSID_PLANT, p.COMPID_PLANT)
    plant = Plant(mission, seed=1)
    server = HilServer(plant, endpoint, record_exchange=True)

    ctx = mp.get_context("spawn")
    ready = ctx.Event()
    peer = ctx.Process(target=fsw_peer, args=(transport.local_port, ready), daemon=True)
    peer.start()
    holder = HilRun()
    try:
        if not ready.wait(60.0):
            print("  the FSW peer did not start within 60 s; skipped")
            return

        def serve() -> None:
            try:
                holder.result = server.run()
            except BaseException as error:  # reported below, not swallowed
                holder.error = error

        # Started once the peer is up, so the server's wall time is the lockstep loop, not a process spawn.
        thread = threading.Thread(target=serve, name="hil-server")
        thread.start()
        thread.join()
    finally:
        peer.join(timeout=10.0)
        if peer.is_alive():
            peer.terminate()
            peer.join(timeout=5.0)
        endpoint.close()
    if holder.error is not None:
        raise holder.error
    assert holder.result is not None
    stats = holder.result.stats
    frames = stats.hil_frames
    wall = stats.wall_time_s
    exchange_ms = [s * 1e3 for s in stats.exchange_wall_s]
    per_frame_s = wall / frames
    idle = controls_command(mission, [1.0 if i == Channel.SEPARATION else 0.0 for i in range(N_CHANNELS)])
    physics_s = step_frame_wall_per_frame(mission, idle, frames)
    overhead_ms = (per_frame_s - physics_s) * 1e3
    print(
        f"  outcome {holder.result.outcome} ({holder.result.reason}); "
        f"{plant.mission_time_s:.2f} s simulated; "
        f"resends {stats.hil_resends}, stale {stats.stale_actuator_messages}, "
        f"rejected {stats.rejected_actuator_messages}, malformed {stats.malformed_datagrams}"
    )
    table_header()
    row("frames", f"{frames}")
    row("wall time", f"{wall:.3f} s")
    row("frames per second", f"{frames / wall:.0f}")
    row("lockstep real-time factor", f"{plant.mission_time_s / wall:.1f}x")
    row("exchange (send -> accepted answer), median", f"{median(exchange_ms):.3f} ms", "", "UDP+MAVLink+peer")
    row("exchange, mean", f"{float(np.mean(exchange_ms)):.3f} ms")
    row("exchange, p99", f"{percentile(exchange_ms, 99):.3f} ms")
    row("exchange, max", f"{max(exchange_ms):.3f} ms")
    row("wall per frame, lockstep", f"{per_frame_s * 1e3:.3f} ms")
    row("wall per frame, Plant.step_frame alone", f"{physics_s * 1e3:.3f} ms")
    row(
        "overhead on top of the physics, per frame",
        f"{overhead_ms:.3f} ms",
        f"< {TARGET_HIL_OVERHEAD_MS:g} ms",
        "lockstep - step_frame",
    )
    row(
        "  of which outside the exchange",
        f"{overhead_ms - float(np.mean(exchange_ms)):.3f} ms",
        "",
        "encode/pack, validate, truth log",
    )


# --- 4. peak memory ---------------------------------------------------------------------------------------
# Runs in a fresh interpreter so that only the plant's own imports and data count.
MEMORY_CHILD = """
import json, resource, sys, tempfile, tracemalloc
from pathlib import Path
sys.path.insert(0, sys.argv[1])
def rss_mb():
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: kilobytes
base = rss_mb()
from booster.mission import load_mission
from plant.open_loop import run_open_loop
mission = load_mission(sys.argv[2])
imports = rss_mb()
with tempfile.TemporaryDirectory() as tmp:
    run_open_loop(mission, seed=1, out_dir=Path(tmp))
peak = rss_mb()
tracemalloc.start()
with tempfile.TemporaryDirectory() as tmp:
    run_open_loop(mission, seed=1, out_dir=Path(tmp))
_, traced_peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
print(json.dumps({"base": base, "imports": imports, "peak": peak, "traced_peak": traced_peak / 2**20}))
"""


def bench_memory() -> None:
    heading("4. Peak memory (thesis_openloop open-loop run, fresh subprocess)")
    done = subprocess.run(
        [sys.executable, "-c", MEMORY_CHILD, str(REPO_ROOT), str(THESIS_OPENLOOP)],
        capture_output=True,
        text=True,
        check=True,
    )
    m = json.loads(done.stdout.strip().splitlines()[-1])
    table_header()
    row("ru_maxrss, bare interpreter", f"{m['base']:.1f} MiB")
    row("ru_maxrss, after imports + mission load", f"{m['imports']:.1f} MiB")
    row("ru_maxrss, after the run (peak)", f"{m['peak']:.1f} MiB", f"< {TARGET_PEAK_MEMORY_MB:g} MB")
    row("tracemalloc peak of Python allocations", f"{m['traced_peak']:.1f} MiB", "", "during one run")


# --- 5. profile -------------------------------------------------------------------------------------------
def short_location(file_name: str, line: int, name: str) -> str:
    path = Path(file_name)
    try:
        where = str(path.resolve().relative_to(REPO_ROOT))
    except (ValueError, OSError):
        where = path.name if file_name not in ("~", "") else ""
    return f"{where}:{line}({name})" if where else name


def print_profile(stats: pstats.Stats, title: str, sort: Callable[[pstats.FunctionProfile], float]) -> None:
    profile = stats.get_stats_profile()
    top = sorted(profile.func_profiles.items(), key=lambda item: sort(item[1]), reverse=True)[:PROFILE_TOP]
    print(f"  top {PROFILE_TOP} by {title}:")
    print(f"    {'ncalls':>12} {'tottime s':>10} {'cumtime s':>10}  function")
    for name, fp in top:
        where = short_location(fp.file_name, fp.line_number, name)
        print(f"    {fp.ncalls:>12} {fp.tottime:>10.3f} {fp.cumtime:>10.3f}  {where}")


def bench_profile() -> None:
    heading("5. Profile of the open-loop run (thesis_openloop, cProfile)")
    mission = load_mission(THESIS_OPENLOOP)
    profiler = cProfile.Profile()
    with tempfile.TemporaryDirectory(prefix="bench_plant_") as tmp:
        profiler.enable()
        run_open_loop(mission, seed=1, out_dir=Path(tmp))
        profiler.disable()
    stats = pstats.Stats(profiler)
    print(f"  total {stats.total_tt:.3f} s under the profiler (profiling overhead inflates it)")  # type: ignore[attr-defined]
    print_profile(stats, "cumulative time", lambda fp: fp.cumtime)
    print_profile(stats, "own time (tottime)", lambda fp: fp.tottime)


def main() -> None:
    started = time.perf_counter()
    print(
        f"bench_plant: Python {platform.python_version()} on {platform.machine()}, "
        f"{mp.cpu_count()} CPUs, {platform.platform(terse=True)}"
    )
    bench_physics_step()
    bench_open_loop()
    bench_hil()
    bench_memory()
    bench_profile()
    print()
    print(f"bench_plant: done in {time.perf_counter() - started:.1f} s")


if __name__ == "__main__":
    main()
