"""`booster fsw`: the fixed-rate executive. The only FSW module with sockets and clocks.

One cycle per frame, its tasks in data-flow order from one table (task, divider, budget, phase), every cycle
timed. The control phase ends with the actuator answer; the background phase (the guidance for the next
cycle, the attitude MPC's next sample, the impact prediction and the 10 Hz landing plan, whose results the
next cycle reads) runs after it, while the plant steps, as a slower rate group does beside the fast one: a
landing-plan solve (about 1.5 ms) then delays no answer, and the guidance (60-150 us a cycle) and the MPC's
solve (about 70 us a sample) are off the lockstep's critical path.
Lockstep: one cycle per HIL_SENSOR frame, answered with HIL_ACTUATOR_CONTROLS for that frame; a frame the
plant resends (our answer was lost) gets the same answer again, not a second cycle. Until separation the
frames are answered at most at the wall-clock rate, so a vehicle waiting on the pad for its operator does not
spin the CPU or flood the ground station (an unattended run, SEQ_AUTOSTART_S, has no operator to wait for).
Real time: the loop keeps its own period on the monotonic clock, sleeping to absolute deadlines, and uses the
newest sensor data.
"""

from __future__ import annotations

import json
import logging
import math
import resource
import sys
import time
from array import array
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from booster import framing
from booster import protocol as p
from booster.csv_rows import NumericCsv
from booster.frames import geodetic_to_ned, ned_to_geodetic
from booster.heap import freeze_startup_heap
from booster.link import LOCKSTEP_SPIN_S, MavEndpoint, MavMessage, UdpTransport, mavlink
from booster.mission import Mission
from booster.protocol import FlightMode
from fsw.flight_software import FlightSoftware
from fsw.ground_link import CommandResult, GroundLink, Telemetry
from fsw.guidance import vector_norm
from fsw.hil_io import HilDecoder, SensorFrame, TruthSample, actuator_message
from fsw.params import ParamStore
from fsw.thesis_pitch import build_flight_software

_TRUTH_MSG_ID = mavlink.MAVLINK_MSG_ID_HIL_STATE_QUATERNION
# The telemetry's slots, in frames into each 100 ms: off frame 0, where the GPS update (the plant's fixes come
# every tenth frame) and the 10 Hz landing plan already load the cycle, and the 5 Hz bulk (twenty named values)
# apart from the 10 Hz streams. Each group's burst then fits in the slack the plant's step leaves a frame; all
# in frame 0, they delayed the next frame's answer (0.1-0.6 s of a lockstep flight's 14-16 s of wall time).
TELEMETRY_SLOT_FRAMES = 3
TELEMETRY_BULK_SLOT_FRAMES = {"NAMED_VALUE_FLOAT": 6, "GLOBAL_POSITION_INT": 6}
# In lockstep the ground link (telemetry, commands, parameters) is serviced while the plant steps, not after
# each answer: a burst that outlasts the plant's step delays the next frame (0.15-0.25 ms, in the aero descent
# 0.2 s of a flight). While the plant's next frame is already waiting, the link waits for it, up to this many
# frames (30 ms at 100 Hz); the flight is the same, only when its telemetry goes out moves.
TELEMETRY_DEFER_MAX_FRAMES = 3
log = logging.getLogger("booster.fsw")
SPIN_S = 0.0015  # the end of each real-time period is waited for by spinning, not sleeping


@dataclass(frozen=True, slots=True)
class Task:
    name: str
    divider: int  # runs every `divider` cycles
    budget_ms: float
    run: Callable[[], None]
    background: bool = False  # after the actuator answer: its result is the next cycle's


@dataclass(slots=True)
class TaskStats:
    runs: int = 0
    total_s: float = 0.0
    max_s: float = 0.0
    over_budget: int = 0


@dataclass(slots=True)
class LoopStats:
    cycles: int = 0
    deadline_misses: int = 0
    exec_s: array[float] = field(default_factory=lambda: array("d"))
    answer_s: array[float] = field(default_factory=lambda: array("d"))  # the control phase: frame to answer
    jitter_s: array[float] = field(default_factory=lambda: array("d"))
    alloc_s: array[float] = field(default_factory=lambda: array("d"))
    tasks: dict[str, TaskStats] = field(default_factory=dict)
    duplicate_frames: int = 0
    hil_malformed: int = 0
    gcs_malformed: int = 0

    def summary(self, rate_hz: float) -> dict[str, object]:
        def pct(values: array[float], q: float) -> float:
            return float(np.percentile(values, q)) * 1e3 if values else 0.0

        return {
            "rate_hz": rate_hz,
            "cycles": self.cycles,
            "deadline_misses": self.deadline_misses,
            "exec_time_p50_ms": pct(self.exec_s, 50),
            "exec_time_p99_ms": pct(self.exec_s, 99),
            "exec_time_max_ms": pct(self.exec_s, 100),
            "answer_time_p50_ms": pct(self.answer_s, 50),
            "answer_time_p99_ms": pct(self.answer_s, 99),
            "jitter_p99_ms": pct(self.jitter_s, 99),
            "alloc_solve_p50_ms": pct(self.alloc_s, 50),
            "alloc_solve_p99_ms": pct(self.alloc_s, 99),
            "duplicate_frames": self.duplicate_frames,
            "hil_malformed_datagrams": self.hil_malformed,
            "gcs_malformed_datagrams": self.gcs_malformed,
            "tasks": {
                name: {
                    "runs": s.runs,
                    "mean_ms": s.total_s / s.runs * 1e3 if s.runs else 0.0,
                    "max_ms": s.max_s * 1e3,
                    "over_budget": s.over_budget,
                }
                for name, s in self.tasks.items()
            },
        }


_RESIDENT_KINDS = {"RssAnon:": "anonymous_mb", "RssFile:": "file_mb", "RssShmem:": "shared_memory_mb"}


def resident_split_mb() -> dict[str, float] | None:
    """This process's resident memory now, by kind (Linux): private (anonymous: heap, arrays, the interpreter's
    objects) and mapped files (shared libraries, clean and shared with every process that maps them). The file
    share is not all ours to cut: the same libllvmlite.so maps 28 to 72 MB in a fresh process depending on how
    the kernel holds it in its page cache (measured 2026-12-21, one file, two copies)."""
    split: dict[str, float] = {}
    try:
        for fields in (line.split() for line in Path("/proc/self/status").read_text().splitlines()):
            if fields and fields[0] in _RESIDENT_KINDS:
                split[_RESIDENT_KINDS[fields[0]]] = int(fields[1]) / 1024.0
    except OSError:
        return None
    return split or None


def peak_rss_mb() -> float:
    """This process's own peak resident memory. VmHWM, because ru_maxrss survives exec: a process started by a
    big parent reports the parent's peak."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


class Commands:
    """The ground link's view of the FSW: every command answered, none ignored."""

    def __init__(self, fsw: FlightSoftware) -> None:
        self.fsw = fsw

    def arm(self, arm: bool, force: bool) -> CommandResult:
        return CommandResult(*self.fsw.arm(arm, force))

    def set_mode(self, mode: FlightMode) -> CommandResult:
        return CommandResult(*self.fsw.request_mode(mode))

    def mission_start(self) -> CommandResult:
        return CommandResult(*self.fsw.mission_start())

    def safe(self) -> CommandResult:
        return CommandResult(*self.fsw.safe())

    def set_target(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[bool, str]:
        if self.fsw.sequencer.mode in (FlightMode.LANDING_BURN, FlightMode.LANDED, FlightMode.SAFED):
            return False, f"cannot move the target in {self.fsw.sequencer.mode.name}"
        mission = self.fsw.mission
        n, e, _ = geodetic_to_ned(
            lat_deg, lon_deg, alt_m, mission.sensors.reference, mission.environment.earth_radius_m
        )
        if math.hypot(n, e) > 50_000.0:
            return False, f"target {math.hypot(n, e) / 1000:.0f} km from the planned one: beyond divert capability"
        self.fsw.guidance.target_ned_m = np.array([n, e, 0.0])
        return True, "target set"

    def target(self) -> tuple[float, float, float]:
        mission = self.fsw.mission
        t = self.fsw.guidance.target_ned_m
        return ned_to_geodetic(
            (float(t[0]), float(t[1]), 0.0), mission.sensors.reference, mission.environment.earth_radius_m
        )


class NavLog:
    """Estimate, its covariance and the logged truth, one row per cycle after separation (nav.csv)."""

    COLUMNS = (
        "time_usec",
        "t_s",
        "mode",
        "est_n_m",
        "est_e_m",
        "est_d_m",
        "est_vn_m_s",
        "est_ve_m_s",
        "est_vd_m_s",
        "est_qw",
        "est_qx",
        "est_qy",
        "est_qz",
        "sig_n_m",
        "sig_e_m",
        "sig_d_m",
        "sig_vn_m_s",
        "sig_ve_m_s",
        "sig_vd_m_s",
        "sig_att_x_rad",
        "sig_att_y_rad",
        "sig_att_z_rad",
        "truth_n_m",
        "truth_e_m",
        "truth_d_m",
        "truth_qw",
        "truth_qx",
        "truth_qy",
        "truth_qz",
        "exec_ms",
    )

    ROW = 23  # values kept per cycle: the columns without the 7 truth ones
    TRUTH = 7

    def __init__(self, decode_truth: Callable[[bytes], TruthSample]) -> None:
        # Flat arrays of doubles, not tuples of float objects: a 600 s flight is 60k rows, ~10 MB this way.
        self._rows = array("d")
        # HIL truth closes its frame after the cycle: joined on write. Its packets are kept as they came, end to
        # end in one buffer, and decoded then, for the log only (decoding them as they came was 10 us a cycle; kept
        # as a bytes object each, with a tuple per row on write, they raised the FSW's peak RSS from 181 to 194 MB,
        # this way 186).
        self._truth_packets = bytearray()
        self._truth_ends = array("L")
        self._truth_samples: list[TruthSample] = []  # truth that came decoded (not alone in its datagram)
        self._decode_truth = decode_truth

    def append(self, fsw: FlightSoftware, time_usec: int, exec_s: float) -> None:
        # Every cycle, so no numpy on 3-vectors here: the variances go in, their roots come out in `write`.
        # The row goes in with one extend: Ctrl-C raises between bytecodes, and a row added in parts could be
        # cut short by it, which left nav.csv a last row of missing fields (and the launcher's report unwritten).
        ekf = fsw.ekf
        self._rows.extend(
            (
                time_usec,
                fsw.t_s,
                int(fsw.sequencer.mode),
                *ekf.p.tolist(),
                *ekf.v.tolist(),
                *ekf.q,
                *ekf.P.diagonal()[:9].tolist(),
                exec_s * 1e3,
            )
        )

    def add_truth(self, truth: bytes | TruthSample) -> None:
        """One frame's truth: its HIL_STATE_QUATERNION packet as it came, or decoded already."""
        if isinstance(truth, bytes):
            self._truth_packets += truth
            self._truth_ends.append(len(self._truth_packets))
        else:
            self._truth_samples.append(truth)

    def _truths(self) -> Iterator[TruthSample]:
        start = 0
        for end in self._truth_ends:
            yield self._decode_truth(bytes(self._truth_packets[start:end]))
            start = end
        yield from self._truth_samples

    def write(self, path: Path) -> None:
        table = NumericCsv(self.COLUMNS, precision=9)
        table.write(path, map(table.line, self._table()))

    def _table(self) -> Iterator[tuple[float | int, ...]]:
        missing = (math.nan,) * self.TRUTH
        # Doubles in one array and a row index per frame, not a tuple per frame (part of the 194 MB above).
        values, truth_at = array("d"), {}
        for sample in self._truths():
            truth_at[sample.time_usec] = len(values) // self.TRUTH
            values.extend((*sample.pos_ned_m, *sample.q_wxyz))
        for start in range(0, len(self._rows), self.ROW):
            row = self._rows[start : start + self.ROW]
            at = truth_at.get(int(row[0]))
            truth = missing if at is None else tuple(values[at * self.TRUTH : (at + 1) * self.TRUTH])
            sig = (math.sqrt(max(variance, 0.0)) for variance in row[13:22])
            yield (int(row[0]), row[1], int(row[2]), *row[3:13], *sig, *truth, row[-1])


@dataclass(frozen=True, slots=True)
class ExecutiveTiming:
    first_contact_s: float = p.FIRST_CONTACT_S
    silent_s: float = p.PEER_SILENT_S
    linger_s: float = 1.0  # keep talking to the ground after the plant ended, for its last telemetry


class Executive:
    def __init__(
        self,
        fsw: FlightSoftware,
        plant: MavEndpoint,
        ground: MavEndpoint,
        *,
        realtime: bool = False,
        speed: float = 1.0,
        timing: ExecutiveTiming = ExecutiveTiming(),
        clock: Callable[[], float] = time.monotonic,
        sleep: Callable[[float], None] = time.sleep,
        pace_standby: bool = True,
    ) -> None:
        self.fsw = fsw
        self.plant = plant
        self.ground_endpoint = ground
        self.commands = Commands(fsw)
        self.ground = GroundLink(
            ground,
            fsw.params,
            self.commands,
            phase_s={
                name: TELEMETRY_BULK_SLOT_FRAMES.get(name, TELEMETRY_SLOT_FRAMES) * fsw.frame_dt_s
                for name in p.TELEMETRY_RATES_HZ
            },
        )
        self.realtime = realtime
        self.speed = speed
        self.timing = timing
        self.clock = clock
        self.sleep = sleep
        self.pace_standby = pace_standby
        self.decoder = HilDecoder(fsw.mission)
        self.stats = LoopStats()
        self.nav_log = NavLog(self._decode_truth)
        self.period_s = fsw.frame_dt_s / speed
        self._frame: SensorFrame | None = None
        self._last_usec = -1
        self._last_answer: bytes | None = None
        self._plant_ended = ""
        self._cycle_index = 0
        self._announced = 0
        self._param_version = -1  # the parameters' version the FSW last derived its settings from
        self.tasks = (
            Task("read_sensors", 1, 0.1, self._task_read_sensors),
            Task("estimate", 1, 0.8, fsw.task_estimate),
            Task("sequence", 1, 0.1, fsw.task_sequence),
            Task("guide", 1, 0.2, fsw.task_guide_now),
            Task("control_allocate", 1, 0.8, fsw.task_control_and_allocate),
            Task("command", 1, 0.1, fsw.task_command),
            Task("guide_ahead", 1, 0.2, fsw.task_guide_ahead, background=True),
            Task("control_ahead", 1, 0.5, fsw.task_control_ahead, background=True),
            Task("predict", 1, 1.0, fsw.task_predict, background=True),
            Task("plan", 10, 5.0, fsw.task_plan, background=True),
        )
        self.stats.tasks["transmit"] = TaskStats()

    @property
    def tasks(self) -> tuple[Task, ...]:
        """The rate-group table, in data-flow order."""
        return self._tasks

    @tasks.setter
    def tasks(self, tasks: tuple[Task, ...]) -> None:
        self._tasks = tasks
        for task in tasks:
            self.stats.tasks.setdefault(task.name, TaskStats())
        # Each phase's tasks with their stats and budgets in seconds, looked up once, not per task per cycle.
        self._phases = {
            phase: tuple(
                (task, self.stats.tasks[task.name], task.budget_ms * 1e-3) for task in tasks if task.background is phase
            )
            for phase in (False, True)
        }

    # --- one cycle ----------------------------------------------------------------------------------------
    def _task_read_sensors(self) -> None:
        frame = self._frame
        if frame is not None:
            self.fsw.on_imu(frame.imu, frame.pressure_alt_m)

    def _cycle(self, background: bool = False) -> float:
        """One phase of the cycle (module docstring): the control tasks, or the background ones."""
        started = self.clock()
        index, now = self._cycle_index, time.perf_counter
        for task, s, budget_s in self._phases[background]:
            if index % task.divider:
                continue
            t0 = now()
            task.run()
            elapsed = now() - t0
            s.runs += 1
            s.total_s += elapsed
            if elapsed > s.max_s:
                s.max_s = elapsed
            if elapsed > budget_s:
                s.over_budget += 1
        if background:
            self._cycle_index += 1
            return self.clock() - started
        self._announce_transitions()
        if self.fsw.sequencer.in_flight or self.fsw.sequencer.mode in (FlightMode.LANDED, FlightMode.ABORT):
            self.stats.alloc_s.append(self.fsw.out.alloc_solve_s)
        return self.clock() - started

    def _announce_transitions(self) -> None:
        seq = self.fsw.sequencer
        while seq.pending:
            record = seq.pending.pop(0)
            log.info("mode %s at t=%.2f s: %s", record.mode.name, record.t_start_s, record.reason)
            self.ground.announce_mode(record.mode, record.reason)

    def _params_changed(self) -> None:
        # Every cycle: a comparison of one counter (the table of values, compared whole, was 3 % of the cycle).
        if self.fsw.params.version != self._param_version:
            self._param_version = self.fsw.params.version
            self.fsw.params_changed()

    def telemetry(self) -> Telemetry:
        fsw, ekf = self.fsw, self.fsw.ekf
        mission = fsw.mission
        lat, lon, alt = ned_to_geodetic(
            (float(ekf.p[0]), float(ekf.p[1]), float(ekf.p[2])),
            mission.sensors.reference,
            mission.environment.earth_radius_m,
        )
        stats = ekf.stats
        sig_h, sig_v = ekf.pos_sigma_m if ekf.initialised else (math.inf, math.inf)
        exec_s = self.stats.exec_s[-1] if self.stats.exec_s else 0.0
        out, guidance = fsw.out, fsw.guidance
        named = (
            ("mach", out.mach),
            ("qbar_pa", out.dynamic_pressure_pa),
            ("prop_kg", fsw.mass_kg - fsw.model.dry_mass_kg),
            ("pitch_deg", fsw.pitch_deg()),
            ("pitch_sp", fsw.pitch_setpoint_deg()),
            ("point_err", math.degrees(out.pointing_error_rad) if math.isfinite(out.pointing_error_rad) else -1.0),
            ("unalloc_my", out.unallocated_n_m[1]),
            ("thrust_n", fsw.thrust_cmd_n),
            ("alloc_ms", out.alloc_solve_s * 1e3),
            ("exec_ms", exec_s * 1e3),
            ("miss_m", vector_norm(fsw.guidance.impact_error_m())),
            ("inno_gps", stats.gps_pos),
            ("inno_radar", stats.radar),
            ("inno_mag", stats.mag),
            *zip(("wind_n", "wind_e"), (float(w) for w in guidance.wind.wind_ne_m_s), strict=True),
            *zip(("push_n", "push_e"), (float(d) for d in guidance.lateral_disturbance_m_s2), strict=True),
            *zip(("lean_n", "lean_e"), (float(a) for a in guidance.lean_accel_m_s2), strict=True),
        )
        omega = ekf.omega_b
        return Telemetry(
            time_boot_ms=round(fsw.t_s * 1e3),
            time_usec=round(fsw.t_s * 1e6),
            mode=fsw.sequencer.mode,
            armed=fsw.sequencer.armed,
            pos_ned_m=(float(ekf.p[0]), float(ekf.p[1]), float(ekf.p[2])),
            vel_ned_m_s=(float(ekf.v[0]), float(ekf.v[1]), float(ekf.v[2])),
            q_wxyz=ekf.q,
            omega_b_rad_s=(float(omega[0]), float(omega[1]), float(omega[2])),
            lat_deg=lat,
            lon_deg=lon,
            alt_m=alt,
            airspeed_m_s=vector_norm(ekf.v),
            throttle=fsw.controls[p.Channel.THROTTLE],
            landed=fsw.sequencer.mode in (FlightMode.STANDBY, FlightMode.LANDED, FlightMode.SAFED),
            estimator_flags=ekf.flags(fsw.t_s - fsw._last_radar_t_s < 1.0),
            vel_ratio=stats.gps_vel,
            pos_horiz_ratio=stats.gps_pos,
            pos_vert_ratio=max(stats.gps_pos, stats.baro),
            hagl_ratio=stats.radar,
            pos_horiz_accuracy_m=sig_h,
            pos_vert_accuracy_m=sig_v,
            actuators=tuple(fsw.controls),
            load_permille=min(1000, round(exec_s / self.period_s * 1000)),
            named_values=named,
        )

    def _transmit(self) -> None:
        t0 = time.perf_counter()
        self._params_changed()
        self.ground.service(self.fsw.t_s, self.telemetry)
        elapsed = time.perf_counter() - t0
        s = self.stats.tasks["transmit"]
        s.runs += 1
        s.total_s += elapsed
        s.max_s = max(s.max_s, elapsed)

    # --- plant messages -------------------------------------------------------------------------------------
    def _receive(self, timeout_s: float) -> tuple[bool, bool]:
        """The plant's next datagram, handled: (whether one came with anything in it, whether it held a new
        HIL_SENSOR frame). The truth comes alone in its own datagram each frame, for the log: kept as it came."""
        data = self.plant.recv_datagram(timeout_s)
        if data is None:
            return False, False
        if framing.single_packet_id(data) == _TRUTH_MSG_ID:
            self.plant.counters.messages_in += 1
            if self.fsw.separated:
                self.nav_log.add_truth(data)
            return True, False
        messages = self.plant.parse(data)
        due = False
        for message in messages:
            due = self._route(message) or due
        return bool(messages), due

    def _route(self, message: MavMessage) -> bool:
        """Handle a plant message; True when it is a HIL_SENSOR frame that needs a cycle."""
        kind = message.get_type()
        if kind == "HIL_SENSOR":
            if message.time_usec == self._last_usec:
                self.stats.duplicate_frames += 1
                if self._last_answer is not None:
                    self.plant.send_bytes(self._last_answer)  # our answer was lost: the same answer again
                return False
            if message.time_usec < self._last_usec:
                return False  # stale, from before a resend we already answered
            self._frame = self.decoder.sensor_frame(message)
            return True
        if kind == "GPS_INPUT":
            self.fsw.on_gps(self.decoder.gps(message))
        elif kind == "DISTANCE_SENSOR":
            self.fsw.on_radar(*self.decoder.radar(message))
        elif kind == "HIL_STATE_QUATERNION":
            if self.fsw.separated:
                self.nav_log.add_truth(self.decoder.truth(message))
        elif kind == "STATUSTEXT":
            text = message.text if isinstance(message.text, str) else message.text.decode("ascii", "replace")
            if text.startswith(p.PLANT_TOUCHDOWN_PREFIX):
                self.fsw.plant_touchdown = True
                self._plant_ended = text
            elif text.startswith(p.PLANT_END_PREFIX):
                self._plant_ended = text
        return False

    def take_frames(self) -> None:
        """Handle every datagram the plant has sent, a cycle for each new frame, without waiting: for a caller
        that steps the plant itself, in the same process (`experiments/inprocess.py`, tests)."""
        while True:
            heard, due = self._receive(0.0)
            if due:
                self._finish_frame(lockstep=True)
            if not heard:
                return

    def _decode_truth(self, packet: bytes) -> TruthSample:
        messages = framing.decode_datagram(packet)  # `_receive` kept it only if this takes it
        assert messages is not None and len(messages) == 1
        return self.decoder.truth(messages[0])

    def _answer(self, lockstep: bool) -> None:
        assert self._frame is not None
        message = actuator_message(self._frame.time_usec, self.fsw.controls, self.fsw.sequencer.armed, lockstep)
        self._last_answer = self.plant.pack(message)
        self.plant.send_bytes(self._last_answer)
        self._last_usec = self._frame.time_usec

    def _hello(self) -> None:
        self.plant.send(
            mavlink.MAVLink_heartbeat_message(
                p.MAV_TYPE_ROCKET, p.MAV_AUTOPILOT_GENERIC, 0, 0, 0, mavlink.MAV_STATE_STANDBY
            )
        )

    def _finish_frame(self, lockstep: bool, transmit: bool = True) -> None:
        control_s = self._cycle()
        self._answer(lockstep)
        exec_s = control_s + self._cycle(background=True)  # the whole cycle's work, both phases
        self.stats.cycles += 1
        self.stats.exec_s.append(exec_s)
        self.stats.answer_s.append(control_s)
        if lockstep and exec_s > self.fsw.frame_dt_s:
            self.stats.deadline_misses += 1  # in real time the loop itself counts a late period, once
        if self.fsw.separated and self._frame is not None:
            self.nav_log.append(self.fsw, self._frame.time_usec, exec_s)
        if transmit:
            self._transmit()

    # --- loops ------------------------------------------------------------------------------------------
    def run(self) -> str:
        """Fly until the plant ends the run; returns why it ended."""
        freeze_startup_heap()
        return self._realtime() if self.realtime else self._lockstep()

    def _lockstep(self) -> str:
        start = self.clock()
        last_plant = None
        next_hello = start
        next_pace = start
        owed = 0  # frames answered since the ground link was last serviced
        while True:
            now = self.clock()
            if last_plant is None and now >= next_hello:
                self._hello()
                next_hello = now + 0.5
            if last_plant is None and now - start > self.timing.first_contact_s:
                return f"no plant contact within {self.timing.first_contact_s:g} s"
            if last_plant is not None and now - last_plant > self.timing.silent_s:
                return f"plant silent for {self.timing.silent_s:g} s"
            # Owing the ground link, look for what came meanwhile without waiting: nothing means the plant is
            # still stepping, and the link is serviced in that idle time (below).
            heard, due = self._receive(0.0 if owed else 0.01)
            if heard:
                last_plant = self.clock()
            if due:
                if self.pace_standby and not self.fsw.separated and self.fsw.params["SEQ_AUTOSTART_S"] <= 0.0:
                    # On the pad, waiting for an operator: no faster than the wall clock. An unattended run (it
                    # starts itself at SEQ_AUTOSTART_S of plant time) waits for no one: its second or so of pad
                    # time was a tenth of a 20x flight's wall time.
                    wait = next_pace - self.clock()
                    if wait > 0.0:
                        self.sleep(wait)
                    next_pace = max(next_pace, self.clock()) + self.fsw.frame_dt_s
                # The plant's next frame was already here: answer it first, the link waits (at most a few
                # frames, then it goes out after the answer as before).
                serviced = owed >= TELEMETRY_DEFER_MAX_FRAMES
                self._finish_frame(lockstep=True, transmit=serviced)
                owed = 0 if serviced else owed + 1
            elif not heard:
                self._transmit()  # in the plant's step, or to keep the ground link alive between frames
                owed = 0
            if self._plant_ended:
                return self._linger()

    def _realtime(self) -> str:
        next_deadline = self.clock()
        start = next_deadline
        last_plant: float | None = None
        while True:
            for _ in range(64):
                heard, _ = self._receive(0.0)
                if not heard:
                    break
                last_plant = self.clock()
            now = self.clock()
            if last_plant is None:
                if now - start > self.timing.first_contact_s:
                    return f"no plant contact within {self.timing.first_contact_s:g} s"
                self._hello()
            elif now - last_plant > self.timing.silent_s:
                return f"plant silent for {self.timing.silent_s:g} s"
            if self._frame is not None:
                self.stats.jitter_s.append(max(0.0, now - next_deadline))
                self._finish_frame(lockstep=False)
            if self._plant_ended:
                return self._linger()
            next_deadline += self.period_s
            if self.clock() > next_deadline:
                self.stats.deadline_misses += 1
                next_deadline = self.clock()  # do not try to catch up with a burst of late cycles
            else:
                self._wait_until(next_deadline)

    def _wait_until(self, deadline: float) -> None:
        """Sleep to just short of an absolute deadline, then spin: the OS wakes a sleeper late by up to a
        millisecond or so, which is the whole jitter budget."""
        remaining = deadline - self.clock()
        if remaining > SPIN_S:
            self.sleep(remaining - SPIN_S)
        while self.clock() < deadline:
            pass

    def _linger(self) -> str:
        # The run is over; the touchdown is recorded, the vehicle safed: say so, then let the GCS hear it.
        if self.fsw.sequencer.mode == FlightMode.LANDING_BURN and self.fsw.plant_touchdown:
            self.fsw.sequencer.enter(FlightMode.LANDED, self.fsw.t_s, "touchdown (leg contact)")
        if self.fsw.sequencer.mode not in (FlightMode.SAFED,):
            self.fsw.sequencer.armed = False
            self.fsw.sequencer.enter(FlightMode.SAFED, self.fsw.t_s, "plant ended the run: safed")
        self._announce_transitions()
        end = self.clock() + self.timing.linger_s
        while self.clock() < end:
            self._transmit()
            self.sleep(0.02)
        return self._plant_ended

    # --- outputs ------------------------------------------------------------------------------------------
    def summary(self, ended: str) -> dict[str, object]:
        seq = self.fsw.sequencer
        modes = []
        for record, following in zip(seq.history, [*seq.history[1:], None], strict=True):
            modes.append(
                {
                    "mode": record.mode.name,
                    "t_start_s": record.t_start_s,
                    "t_end_s": following.t_start_s if following else self.fsw.t_s,
                    "reason": record.reason,
                }
            )
        self.stats.hil_malformed = self.plant.counters.malformed_datagrams
        self.stats.gcs_malformed = self.ground_endpoint.counters.malformed_datagrams
        return {
            "mission": self.fsw.mission.name,
            "controller": self.fsw.mission.fsw.controller,
            "ended": ended,
            "separation_t_s": self.fsw.separation_t_s,
            "modes": modes,
            "loop": self.stats.summary(
                self.fsw.mission.fsw.rate_hz / self.speed if self.realtime else self.fsw.mission.fsw.rate_hz
            ),
            "estimator": {
                "accepted": dict(self.fsw.ekf.stats.accepted),
                "rejected": dict(self.fsw.ekf.stats.rejected),
                "bad_frames": self.fsw.ekf.stats.bad_frames,
            },
            "allocator_failures": self.fsw.qp.failures,
            "landing_plan": self._plan_summary(),
            "attitude_mpc": self._mpc_summary(),
            "peak_rss_mb": peak_rss_mb(),
            "rss_at_end": resident_split_mb(),
            "controller_rejected_inputs": self.fsw.attitude.rejected,
            "gcs": {
                "messages_sent": self.ground.stats.messages_sent,
                "commands": self.ground.stats.commands,
                "acks": self.ground.stats.acks,
            },
        }

    def _plan_summary(self) -> dict[str, float | int]:
        g = self.fsw.guidance
        times = np.asarray(g.plan_solve_times_s) * 1e3
        return {
            "solves": g.plan_solves,
            "failures": g.planner.failures,
            "solve_p50_ms": float(np.percentile(times, 50)) if times.size else 0.0,
            "solve_p99_ms": float(np.percentile(times, 99)) if times.size else 0.0,
        }

    def _mpc_summary(self) -> dict[str, float | int | str]:
        """Which controller flew, and the MPC's solves, fallbacks, samples (how many of them were solved in the
        frame before) and solve times (zeros when PID flew)."""
        mpc = self.fsw.mpc
        times = np.asarray(self.fsw.mpc_solve_times_s) * 1e3
        return {
            "controller": "mpc" if mpc is not None else "pid",
            "solves": mpc.solves if mpc is not None else 0,
            "fallbacks": mpc.fallbacks if mpc is not None else 0,
            "samples": self.fsw.mpc_samples,
            "samples_solved_ahead": self.fsw.mpc_samples_ahead,
            "solve_p50_ms": float(np.percentile(times, 50)) if times.size else 0.0,
            "solve_p99_ms": float(np.percentile(times, 99)) if times.size else 0.0,
            "solve_max_ms": float(times.max()) if times.size else 0.0,
        }

    def write_outputs(self, out_dir: Path, ended: str) -> None:
        out_dir.mkdir(parents=True, exist_ok=True)
        self.nav_log.write(out_dir / "nav.csv")
        (out_dir / "fsw.json").write_text(json.dumps(self.summary(ended), indent=2) + "\n", encoding="utf-8")


def serve(
    mission: Mission,
    *,
    plant_address: tuple[str, int],
    gcs_address: tuple[str, int],
    out_dir: Path,
    realtime: bool,
    speed: float,
) -> int:
    """Run the FSW against a plant and a ground station over UDP; 0 when the run ended in a landing."""

    logging.basicConfig(level=logging.INFO, format="%(asctime)s fsw %(levelname)s %(message)s", stream=sys.stderr)
    params = ParamStore(mission.fsw.parameters)
    fsw = build_flight_software(mission, params)
    spin_s = 0.0 if realtime else LOCKSTEP_SPIN_S
    plant = MavEndpoint(
        UdpTransport(p.LOCALHOST, 0, remote=plant_address, spin_s=spin_s), p.SYSID_VEHICLE, p.COMPID_AUTOPILOT
    )
    ground = MavEndpoint(UdpTransport(p.LOCALHOST, 0, remote=gcs_address), p.SYSID_VEHICLE, p.COMPID_AUTOPILOT)
    executive = Executive(fsw, plant, ground, realtime=realtime, speed=speed)
    log.info(
        "%s: plant %s:%d, ground %s:%d, %s",
        mission.name,
        *plant_address,
        *gcs_address,
        "real time" if realtime else "lockstep",
    )
    ended = "interrupted"
    try:
        ended = executive.run()
    finally:
        executive.write_outputs(out_dir, ended)
        plant.close()
        ground.close()
        log.info("%s: %s; %d cycles", mission.name, ended, executive.stats.cycles)
    landed = fsw.plant_touchdown and ended.startswith(f"{p.PLANT_TOUCHDOWN_PREFIX} landed")
    return 0 if landed else 1
