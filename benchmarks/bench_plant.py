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
import os  # noqa: E402
import platform  # noqa: E402
import pstats  # noqa: E402
import shutil  # noqa: E402
import subprocess  # noqa: E402
import tempfile  # noqa: E402
import threading  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable, Sequence  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from multiprocessing.connection import Connection  # noqa: E402
from multiprocessing.synchronize import Event as EventType  # noqa: E402

import numpy as np  # noqa: E402

from booster import protocol as p  # noqa: E402
from booster.jit import JIT_ENV  # noqa: E402
from booster.link import MavEndpoint, MavMessage, UdpTransport, mavlink  # noqa: E402
from booster.mission import Mission, load_mission  # noqa: E402
from booster.protocol import N_CHANNELS, Channel, validate_controls  # noqa: E402
from plant.actuators import ActuatorCommand  # noqa: E402
from plant.dynamics import rk4_step  # noqa: E402
from plant.open_loop import OpenLoopResult, run_open_loop  # noqa: E402
from plant.server import HilServer, ServerResult, ServerStats  # noqa: E402
from plant.simulation import FrameOutput, Plant, TruthSample, channel_scaling  # noqa: E402
from plant.truth_log import TruthLog  # noqa: E402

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
HIL_FLIGHTS = 3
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
    return ActuatorCommand.from_controls(valid, channel_scaling(mission), ideal)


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
        print(f"  {label:<44} {median(values) / scale:>10.1f} {percentile(values, 90) / scale:>10.1f} {len(values):>9}")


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
def pin_to(cpu: int | None) -> None:
    """Pin the calling thread (Linux: pid 0 is the calling thread) to one CPU; None leaves it free."""
    if cpu is not None:
        os.sched_setaffinity(0, {cpu})


def fsw_peer(plant_port: int, ready: EventType, report: Connection, cpu: int | None) -> None:
    """A minimal FSW in its own process: HEARTBEAT, then one HIL_ACTUATOR_CONTROLS per HIL_SENSOR.

    Sends back (answers, seconds spent from a HIL_SENSOR datagram in hand to its answer sent).
    """
    pin_to(cpu)
    transport = UdpTransport(p.LOCALHOST, 0, remote=(p.LOCALHOST, plant_port))
    endpoint = MavEndpoint(transport, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT)
    mav = endpoint.mav
    controls = [0.0] * N_CHANNELS
    controls[Channel.SEPARATION] = 1.0
    answers, busy_s = 0, 0.0
    ready.set()
    endpoint.send(mav.heartbeat_encode(mavlink.MAV_TYPE_ROCKET, mavlink.MAV_AUTOPILOT_GENERIC, 0, 0, 0))
    last_heard = time.monotonic()
    try:
        while time.monotonic() - last_heard < p.PEER_SILENT_S:
            data = transport.recv(0.5)
            if data is None:
                continue
            t0 = time.perf_counter()
            last_heard = time.monotonic()
            for message in mav.parse_buffer(data) or ():
                kind = message.get_type()
                if kind == "HIL_SENSOR":
                    endpoint.send(
                        mavlink.MAVLink_hil_actuator_controls_message(
                            message.time_usec, controls, p.HIL_MODE_ARMED, p.HIL_FLAG_LOCKSTEP
                        )
                    )
                    answers += 1
                    busy_s += time.perf_counter() - t0
                elif kind == "STATUSTEXT" and str(message.text).startswith(
                    (p.PLANT_END_PREFIX, p.PLANT_TOUCHDOWN_PREFIX)
                ):
                    return
    finally:
        report.send((answers, busy_s))
        report.close()
        endpoint.close()


class Tally:
    """Wall seconds summed per named part of the server's frame loop (instrumented run only)."""

    def __init__(self) -> None:
        self.total_s: dict[str, float] = {}
        self.calls: dict[str, int] = {}

    def add(self, part: str, seconds: float) -> None:
        self.total_s[part] = self.total_s.get(part, 0.0) + seconds
        self.calls[part] = self.calls.get(part, 0) + 1


# The instrumented classes only wrap the real methods with a clock; they change no behaviour.
class TimedPlant(Plant):
    def __init__(self, mission: Mission, seed: int, tally: Tally) -> None:
        super().__init__(mission, seed)
        self.tally = tally

    def advance(self, command: ActuatorCommand | None) -> None:
        t0 = time.perf_counter()
        super().advance(command)
        self.tally.add("physics", time.perf_counter() - t0)

    def observe(self) -> FrameOutput:
        t0 = time.perf_counter()
        out = super().observe()
        self.tally.add("physics", time.perf_counter() - t0)
        return out


class TimedEndpoint(MavEndpoint):
    def __init__(self, transport: UdpTransport, system_id: int, component_id: int, tally: Tally) -> None:
        super().__init__(transport, system_id, component_id)
        self.tally = tally

    def send_bytes(self, data: bytes) -> None:
        t0 = time.perf_counter()
        super().send_bytes(data)
        self.tally.add("sendto", time.perf_counter() - t0)

    def _parse(self, data: bytes) -> list[MavMessage]:
        t0 = time.perf_counter()
        messages = super()._parse(data)
        self.tally.add("parse", time.perf_counter() - t0)
        return messages


class TimedTruthLog(TruthLog):
    def __init__(self, tally: Tally) -> None:
        super().__init__(eager=True)  # as the server's
        self.tally = tally

    def append(self, sample: TruthSample) -> None:
        t0 = time.perf_counter()
        super().append(sample)
        self.tally.add("truth", time.perf_counter() - t0)


class TimedHilServer(HilServer):
    def __init__(self, plant: Plant, endpoint: MavEndpoint, tally: Tally) -> None:
        super().__init__(plant, endpoint, record_exchange=True)
        self.tally = tally
        self.truth = TimedTruthLog(tally)

    def _send_frame(self, out: FrameOutput) -> list[bytes]:
        t0 = time.perf_counter()
        packets = super()._send_frame(out)
        self.tally.add("send_frame", time.perf_counter() - t0)
        return packets

    def _accept(self, message: MavMessage, frame_usec: int | None) -> bool:
        t0 = time.perf_counter()
        accepted = super()._accept(message, frame_usec)
        self.tally.add("accept", time.perf_counter() - t0)
        return accepted


@dataclass(slots=True)
class HilRun:
    server: HilServer
    result: ServerResult | None = None
    error: BaseException | None = None
    peer_answers: int = 0
    peer_busy_s: float = 0.0

    @property
    def stats(self) -> ServerStats:
        assert self.result is not None
        return self.result.stats

    @property
    def per_frame_s(self) -> float:
        return self.stats.wall_time_s / self.stats.hil_frames


def run_lockstep(mission: Mission, tally: Tally | None, cpus: tuple[int, int] | None) -> HilRun:
    """One lockstep flight: the server in a thread here, the FSW peer in a spawned process.

    `cpus`: pin the server thread to the first CPU and the peer to the second; None lets the OS place them.
    """
    server_cpu, peer_cpu = cpus if cpus is not None else (None, None)
    transport = UdpTransport(p.LOCALHOST, 0)
    if tally is None:
        endpoint = MavEndpoint(transport, p.SYSID_PLANT, p.COMPID_PLANT)
        server = HilServer(Plant(mission, seed=1), endpoint, record_exchange=True)
    else:
        endpoint = TimedEndpoint(transport, p.SYSID_PLANT, p.COMPID_PLANT, tally)
        server = TimedHilServer(TimedPlant(mission, 1, tally), endpoint, tally)
    run = HilRun(server)
    ctx = mp.get_context("spawn")
    ready = ctx.Event()
    report_in, report_out = ctx.Pipe(duplex=False)
    peer = ctx.Process(target=fsw_peer, args=(transport.local_port, ready, report_out, peer_cpu), daemon=True)
    peer.start()
    report_out.close()
    try:
        deadline = time.monotonic() + 60.0
        while not ready.wait(0.1):
            if not peer.is_alive() or time.monotonic() > deadline:
                raise RuntimeError(f"the FSW peer process did not start (exit code {peer.exitcode})")

        def serve() -> None:
            try:
                pin_to(server_cpu)
                run.result = server.run()
            except BaseException as error:  # re-raised below in the main thread
                run.error = error

        # Started once the peer is up, so the server's wall time is the lockstep loop, not a process spawn.
        thread = threading.Thread(target=serve, name="hil-server")
        thread.start()
        thread.join()
    finally:
        if report_in.poll(10.0 if peer.is_alive() else 0.0):
            run.peer_answers, run.peer_busy_s = report_in.recv()
        report_in.close()
        peer.join(timeout=10.0)
        if peer.is_alive():
            peer.terminate()
            peer.join(timeout=5.0)
        endpoint.close()
    if run.error is not None:
        raise run.error
    if run.result is None:
        raise RuntimeError("the HIL server returned no result")
    return run


def step_frame_wall_per_frame(mission: Mission, command: ActuatorCommand, frames: int) -> float:
    """Wall seconds per frame of Plant.step_frame alone (no link), same mission, seed and command."""
    plant = Plant(mission, seed=1)
    t0 = time.perf_counter()
    for _ in range(frames):
        plant.step_frame(command)
    return (time.perf_counter() - t0) / frames


@dataclass(frozen=True, slots=True)
class Placement:
    """One way of placing the plant's server thread and the FSW peer on the CPUs, and its flights."""

    name: str
    flights: list[HilRun]  # sorted by wall time
    timed: HilRun  # the instrumented extra flight
    tally: Tally

    @property
    def median_flight(self) -> HilRun:
        return self.flights[len(self.flights) // 2]

    @property
    def exchange_ms(self) -> list[float]:
        return [s * 1e3 for f in self.flights for s in f.stats.exchange_wall_s]  # pooled over the flights


def fly(mission: Mission, name: str, cpus: tuple[int, int] | None) -> Placement:
    flights = sorted((run_lockstep(mission, None, cpus) for _ in range(HIL_FLIGHTS)), key=lambda r: r.per_frame_s)
    tally = Tally()
    return Placement(name, flights, run_lockstep(mission, tally, cpus), tally)


def breakdown(placement: Placement) -> list[tuple[str, float]]:
    """Mean microseconds per frame of each part of the server's loop, from the instrumented flight."""
    stats, tally = placement.timed.stats, placement.tally
    n = stats.hil_frames
    part = tally.total_s.get
    waiting = sum(stats.exchange_wall_s) - part("parse", 0.0) - part("accept", 0.0)
    parts = [
        ("physics: Plant.advance + observe", part("physics", 0.0)),
        ("truth log row (TruthLog.append)", part("truth", 0.0)),
        # _send_frame logs the truth after sending: its share is the truth row's, not the encoder's.
        ("encode + pack (HilEncoder, pymavlink)", part("send_frame", 0.0) - part("sendto", 0.0) - part("truth", 0.0)),
        (f"sendto ({tally.calls.get('sendto', 0) / n:.2f} datagrams per frame)", part("sendto", 0.0)),
        ("wait for the answer (select/recv + peer)", waiting),
        ("parse the answer (pymavlink)", part("parse", 0.0)),
        ("validate + ActuatorCommand (_accept)", part("accept", 0.0)),
    ]
    parts.append(("rest of the loop", stats.wall_time_s - sum(seconds for _, seconds in parts)))
    parts.append(("= wall per frame", stats.wall_time_s))
    parts.append(("peer: parse, pack, send (overlaps the above)", placement.timed.peer_busy_s))
    return [(label, seconds / n * 1e6) for label, seconds in parts]


def bench_hil() -> None:
    heading(f"3. HIL lockstep over UDP (thesis_openloop, 30 s, {HIL_FLIGHTS} flights each; FSW peer in a process)")
    mission = load_mission(THESIS_OPENLOOP, overrides=(HIL_TIME_LIMIT,))
    placements = [fly(mission, "scheduler", None)]
    if hasattr(os, "sched_setaffinity"):
        allowed = sorted(os.sched_getaffinity(0))
        placements.append(fly(mission, "one CPU", (allowed[0], allowed[0])))
        if len(allowed) > 1:
            placements.append(fly(mission, "two CPUs", (allowed[0], allowed[1])))
    frames = placements[0].median_flight.stats.hil_frames
    idle = controls_command(mission, [1.0 if i == Channel.SEPARATION else 0.0 for i in range(N_CHANNELS)])
    physics_s = median([step_frame_wall_per_frame(mission, idle, frames) for _ in range(HIL_FLIGHTS)])

    everything = [f for pl in placements for f in [*pl.flights, pl.timed]]
    first = placements[0].median_flight
    assert first.result is not None
    print(
        f"  outcome {first.result.outcome} ({first.result.reason}), {first.server.plant.mission_time_s:.2f} s "
        f"simulated; over all {len(everything)} flights: resends {sum(f.stats.hil_resends for f in everything)}, "
        f"stale {sum(f.stats.stale_actuator_messages for f in everything)}, "
        f"rejected {sum(f.stats.rejected_actuator_messages for f in everything)}, "
        f"malformed {sum(f.stats.malformed_datagrams for f in everything)}"
    )
    print(
        "  placement: 'scheduler' = server thread and FSW peer left to the OS; 'one CPU' = both pinned to the\n"
        "  same CPU; 'two CPUs' = pinned to different CPUs"
    )
    names = [pl.name for pl in placements]
    print(f"  {'':<44}" + "".join(f"{n:>16}" for n in names) + "  target")
    print("  " + "-" * (WIDTH - 2))

    def line(label: str, values: list[str], target: str = "") -> None:
        print(f"  {label:<44}" + "".join(f"{v:>16}" for v in values) + f"  {target}")

    def each(fmt: Callable[[Placement], str]) -> list[str]:
        return [fmt(pl) for pl in placements]

    line("frames per flight", each(lambda pl: f"{pl.median_flight.stats.hil_frames}"))
    line("wall time, median flight", each(lambda pl: f"{pl.median_flight.stats.wall_time_s:.3f} s"))
    line(
        "wall time, fastest - slowest flight",
        each(lambda pl: f"{pl.flights[0].stats.wall_time_s:.2f}-{pl.flights[-1].stats.wall_time_s:.2f} s"),
    )
    line("frames per second", each(lambda pl: f"{1.0 / pl.median_flight.per_frame_s:.0f}"))
    line(
        "lockstep real-time factor",
        each(lambda pl: f"{pl.median_flight.server.plant.mission_time_s / pl.median_flight.stats.wall_time_s:.1f}x"),
    )
    line("exchanges (pooled over the flights)", each(lambda pl: f"{len(pl.exchange_ms)}"))
    line("exchange (send -> accepted answer), median", each(lambda pl: f"{median(pl.exchange_ms):.3f} ms"))
    line("exchange, mean", each(lambda pl: f"{float(np.mean(pl.exchange_ms)):.3f} ms"))
    line("exchange, p99", each(lambda pl: f"{percentile(pl.exchange_ms, 99):.3f} ms"))
    line("exchange, max", each(lambda pl: f"{max(pl.exchange_ms):.3f} ms"))
    line("wall per frame, lockstep (median flight)", each(lambda pl: f"{pl.median_flight.per_frame_s * 1e3:.3f} ms"))
    line("wall per frame, Plant.step_frame alone", [f"{physics_s * 1e3:.3f} ms"] * len(placements))
    line(
        "overhead on top of the physics, per frame",
        each(lambda pl: f"{(pl.median_flight.per_frame_s - physics_s) * 1e3:.3f} ms"),
        f"< {TARGET_HIL_OVERHEAD_MS:g} ms",
    )
    line(
        "  overhead, fastest - slowest flight",
        each(
            lambda pl: (
                f"{(pl.flights[0].per_frame_s - physics_s) * 1e3:.3f}-"
                f"{(pl.flights[-1].per_frame_s - physics_s) * 1e3:.3f}"
            )
        ),
    )
    print()
    print("  per-frame breakdown of the server loop (one more, instrumented flight per placement), us/frame:")
    rows = [breakdown(pl) for pl in placements]
    for i, (label, _) in enumerate(rows[0]):
        line(f"  {label}", [f"{r[i][1]:.1f}" for r in rows])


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
with open("/proc/self/status") as status:
    hwm = float(status.read().split("VmHWM:")[1].split()[0]) / 1024.0
tracemalloc.start()
with tempfile.TemporaryDirectory() as tmp:
    run_open_loop(mission, seed=1, out_dir=Path(tmp))
_, traced_peak = tracemalloc.get_traced_memory()
tracemalloc.stop()
figures = {"base": base, "imports": imports, "peak": peak, "hwm": hwm, "traced_peak": traced_peak / 2**20}
print(json.dumps(figures))
"""


def _memory_child(jit: bool) -> dict[str, float]:
    command = [sys.executable, "-c", MEMORY_CHILD, str(REPO_ROOT), str(THESIS_OPENLOOP)]
    # Linux carries a parent's ru_maxrss over fork + exec into the child (the high-water mark survives exec),
    # so a direct child would report at least this benchmark's own footprint. Launching it from a small
    # /bin/sh (which forks it, since a command follows) starts the high-water mark from the shell's few MB.
    sh = shutil.which("sh")
    if sh is not None:
        command = [sh, "-c", '"$0" "$@"; exit $?', *command]
    env = {**os.environ, JIT_ENV: "1" if jit else "0"}
    done = subprocess.run(command, capture_output=True, text=True, check=True, env=env)
    figures: dict[str, float] = json.loads(done.stdout.strip().splitlines()[-1])
    return figures


def bench_memory() -> None:
    heading("4. Peak memory (thesis_openloop open-loop run, fresh subprocess)")
    print(
        f"  compiled: the default (ahead of time, booster.aot: no numba, whose LLVM runtime cost ~110 MB just in time);"
        f" plain Python: {JIT_ENV}=0"
    )
    jit, plain = _memory_child(True), _memory_child(False)
    print(f"  {'':48s} {'compiled':>12s} {'plain Python':>14s}  target")
    print("  " + "-" * (WIDTH - 2))
    rows = (
        ("ru_maxrss, bare interpreter", "base", ""),
        ("ru_maxrss, after imports + mission load", "imports", ""),
        ("ru_maxrss, after the run (peak)", "peak", f"< {TARGET_PEAK_MEMORY_MB:g} MB"),
        ("VmHWM (/proc/self/status), same point", "hwm", "cross-check"),
        ("tracemalloc peak of Python allocations", "traced_peak", "during one run"),
    )
    for label, key, note in rows:
        print(f"  {label:48s} {jit[key]:8.1f} MiB {plain[key]:10.1f} MiB  {note}")


# --- 5. profile -------------------------------------------------------------------------------------------
def short_location(file_name: str, line: int, name: str) -> str:
    if file_name in ("~", ""):  # a built-in: its name says it all
        return name
    path = Path(file_name)
    try:
        where = str(path.resolve().relative_to(REPO_ROOT))
    except (ValueError, OSError):
        where = path.name
    return f"{where}:{line}({name})"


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
