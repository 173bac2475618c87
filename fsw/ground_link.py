"""Vehicle side of the ground link: telemetry, commands, parameters and the landing-target mission.

Pure in the project's sense: no clock (the executive passes `now_s`, monotonic seconds), no socket (it is
given a `MavEndpoint`). Everything this component handles is declared in the tables below, F Prime style:
COMMANDS (MAV_CMD it answers), TELEMETRY (streams it sends), INCOMING (messages it reads) and EVENTS (the
STATUSTEXTs it can emit). `GroundLink.__init__` binds each entry to its handler and checks that the tables
and the handlers agree, so a table entry without code (or code without an entry) fails at construction.

Standard MAVLink behaviour throughout; the choices the standard leaves open are commented where they are
made (see also the module's tests, which assert on what went out on the wire).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Final, NamedTuple, Protocol

from booster import protocol as p
from booster.frames import euler_rad_from_quat
from booster.link import MavEndpoint, MavMessage, mavlink
from booster.protocol import FlightMode
from fsw.params import ParamError, ParamStore

# --- commands (COMMAND_LONG and COMMAND_INT; every one is answered with exactly one COMMAND_ACK) -----------
COMMANDS: Final[Mapping[int, str]] = {
    mavlink.MAV_CMD_COMPONENT_ARM_DISARM: "ARM_DISARM",  # param1 1 arm / 0 disarm, param2 ARM_FORCE_MAGIC
    mavlink.MAV_CMD_DO_SET_MODE: "SET_MODE",  # param1 base mode with CUSTOM_MODE_ENABLED, param2 FlightMode
    mavlink.MAV_CMD_MISSION_START: "MISSION_START",  # separation and the landing sequence
    mavlink.MAV_CMD_DO_FLIGHTTERMINATION: "TERMINATE",  # param1 > 0.5: safe the vehicle (no way back)
    mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: "MSG_INTERVAL",  # param1 message id, param2 us (-1 off, 0 default)
    mavlink.MAV_CMD_REQUEST_MESSAGE: "REQUEST_MSG",  # param1 message id, param2 its argument
}
# Any other command: MAV_RESULT_UNSUPPORTED. A supported one with a non-finite param: MAV_RESULT_DENIED.

# --- telemetry streams: name -> message id; default rates in booster.protocol.TELEMETRY_RATES_HZ -----------
TELEMETRY: Final[Mapping[str, int]] = {
    "HEARTBEAT": mavlink.MAVLINK_MSG_ID_HEARTBEAT,
    "SYS_STATUS": mavlink.MAVLINK_MSG_ID_SYS_STATUS,
    "ATTITUDE": mavlink.MAVLINK_MSG_ID_ATTITUDE,
    "ATTITUDE_QUATERNION": mavlink.MAVLINK_MSG_ID_ATTITUDE_QUATERNION,
    "LOCAL_POSITION_NED": mavlink.MAVLINK_MSG_ID_LOCAL_POSITION_NED,
    "GLOBAL_POSITION_INT": mavlink.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
    "VFR_HUD": mavlink.MAVLINK_MSG_ID_VFR_HUD,
    "EXTENDED_SYS_STATE": mavlink.MAVLINK_MSG_ID_EXTENDED_SYS_STATE,
    "ESTIMATOR_STATUS": mavlink.MAVLINK_MSG_ID_ESTIMATOR_STATUS,
    "ACTUATOR_OUTPUT_STATUS": mavlink.MAVLINK_MSG_ID_ACTUATOR_OUTPUT_STATUS,
    "NAMED_VALUE_FLOAT": mavlink.MAVLINK_MSG_ID_NAMED_VALUE_FLOAT,  # one message per named value
    "CURRENT_MODE": mavlink.MAVLINK_MSG_ID_CURRENT_MODE,
}
assert set(TELEMETRY) == set(p.TELEMETRY_RATES_HZ), "every stream needs a default rate, and vice versa"
# The GCS detects a lost link by the heartbeat: its rate is not negotiable.
FIXED_RATE_STREAMS: Final = frozenset({"HEARTBEAT"})
# MAV_CMD_REQUEST_MESSAGE answers these besides the telemetry streams (sent once from the newest snapshot).
REQUESTABLE_EXTRA: Final = frozenset({mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES, mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL})

# --- incoming messages handled; every other type is ignored ----------------------------------------------
INCOMING: Final = frozenset(
    {
        "HEARTBEAT",  # from a GCS: only tracks gcs_connected
        "COMMAND_LONG",
        "COMMAND_INT",
        "PARAM_REQUEST_LIST",
        "PARAM_REQUEST_READ",
        "PARAM_SET",
        "MISSION_COUNT",  # upload starts
        "MISSION_ITEM_INT",
        "MISSION_REQUEST_LIST",  # download starts
        "MISSION_REQUEST_INT",
        "MISSION_REQUEST",  # legacy download request: answered with MISSION_ITEM_INT all the same
        "MISSION_CLEAR_ALL",
    }
)


# --- events (STATUSTEXT) ------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Event:
    severity: int  # MAV_SEVERITY
    template: str  # str.format with the event's named arguments


EVENTS: Final[Mapping[str, Event]] = {
    "MODE": Event(mavlink.MAV_SEVERITY_NOTICE, "{mode}: {text}"),
    "MODE_ABORT": Event(mavlink.MAV_SEVERITY_CRITICAL, "{mode}: {text}"),
    "COMMAND_REFUSED": Event(mavlink.MAV_SEVERITY_WARNING, "{command} {result}: {text}"),
    "PARAM_REFUSED": Event(mavlink.MAV_SEVERITY_WARNING, "PARAM_SET refused: {error}"),
    "PARAM_UNKNOWN": Event(mavlink.MAV_SEVERITY_WARNING, "no parameter {what}"),
    "MISSION_REFUSED": Event(mavlink.MAV_SEVERITY_WARNING, "mission refused ({result}): {text}"),
    "MISSION_TIMEOUT": Event(mavlink.MAV_SEVERITY_WARNING, "mission upload abandoned: no item {seq}"),
    "MISSION_ACCEPTED": Event(mavlink.MAV_SEVERITY_INFO, "landing target {lat:.7f} {lon:.7f} {alt:.1f} m"),
    "MISSION_ITEMS_IGNORED": Event(mavlink.MAV_SEVERITY_INFO, "mission: {n} items besides NAV_LAND ignored"),
}

# HEARTBEAT.system_status per mode: on the ground or safed is STANDBY, any flight phase ACTIVE.
SYSTEM_STATUS: Final[Mapping[FlightMode, int]] = {
    FlightMode.STANDBY: mavlink.MAV_STATE_STANDBY,
    FlightMode.COAST: mavlink.MAV_STATE_ACTIVE,
    FlightMode.FLIP: mavlink.MAV_STATE_ACTIVE,
    FlightMode.ENTRY_BURN: mavlink.MAV_STATE_ACTIVE,
    FlightMode.AERO_DESCENT: mavlink.MAV_STATE_ACTIVE,
    FlightMode.LANDING_BURN: mavlink.MAV_STATE_ACTIVE,
    FlightMode.LANDED: mavlink.MAV_STATE_STANDBY,
    FlightMode.SAFED: mavlink.MAV_STATE_STANDBY,
    FlightMode.ABORT: mavlink.MAV_STATE_EMERGENCY,
}
assert set(SYSTEM_STATUS) == set(FlightMode)

_MODE_VALUES: Final = frozenset(int(mode) for mode in FlightMode)
MISSION_FRAMES: Final = frozenset({mavlink.MAV_FRAME_GLOBAL_INT, mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT})
NAMED_VALUE_NAME_MAX: Final = 10  # NAMED_VALUE_FLOAT.name is char[10]
STATUSTEXT_CHUNK: Final = 50  # STATUSTEXT.text is char[50]; longer texts go out in chunks sharing an id
STATUSTEXT_MAX_CHUNKS: Final = 4
_DUE_TOLERANCE_S: Final = 1e-6  # accumulated float error must not push a due message to the next cycle

_INT16: Final = (-(2**15), 2**15 - 1)
_INT32: Final = (-(2**31), 2**31 - 1)
_UINT16_MAX: Final = 2**16 - 1
_UINT32_MASK: Final = 2**32 - 1
_UINT64_MASK: Final = 2**64 - 1
_ACTUATOR_SLOTS: Final = 32  # ACTUATOR_OUTPUT_STATUS.actuator is float[32]


# --- the seams with the rest of the FSW ----------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Telemetry:
    """One snapshot per FSW cycle, built by the executive from the estimate and the commands."""

    time_boot_ms: int
    time_usec: int
    mode: FlightMode
    armed: bool
    pos_ned_m: tuple[float, float, float]
    vel_ned_m_s: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]  # body to NED
    omega_b_rad_s: tuple[float, float, float]
    lat_deg: float  # geodetic position of the estimate
    lon_deg: float
    alt_m: float
    airspeed_m_s: float
    throttle: float  # 0..1
    landed: bool  # EXTENDED_SYS_STATE landed_state ON_GROUND, else IN_AIR
    estimator_flags: int  # ESTIMATOR_STATUS_FLAGS bitmask
    vel_ratio: float
    pos_horiz_ratio: float
    pos_vert_ratio: float
    hagl_ratio: float
    pos_horiz_accuracy_m: float
    pos_vert_accuracy_m: float
    actuators: tuple[float, ...]  # the 16 normalised HIL channels
    load_permille: int  # cycle time / period * 1000
    named_values: tuple[tuple[str, float], ...]  # NAMED_VALUE_FLOAT, names of at most 10 ASCII characters


class CommandResult(NamedTuple):
    result: int  # MAV_RESULT
    text: str = ""  # the reason, sent as STATUSTEXT when the result is not ACCEPTED


class VehicleCommands(Protocol):
    """What the ground link asks of the FSW application; each answer is forwarded to the GCS."""

    def arm(self, arm: bool, force: bool) -> CommandResult: ...

    def set_mode(self, mode: FlightMode) -> CommandResult: ...

    def mission_start(self) -> CommandResult: ...

    def safe(self) -> CommandResult: ...

    def set_target(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[bool, str]: ...

    def target(self) -> tuple[float, float, float]: ...


@dataclass(slots=True)
class LinkStats:
    commands: int = 0  # COMMAND_LONG / COMMAND_INT addressed to us
    acks: int = 0  # COMMAND_ACK sent
    denied: int = 0  # COMMAND_ACK with any result but ACCEPTED
    param_sets: int = 0
    param_rejected: int = 0
    missions_accepted: int = 0
    missions_rejected: int = 0  # refused, abandoned on a bad sequence, or timed out
    gcs_heartbeats: int = 0
    messages_sent: int = 0


# --- internals ------------------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class _Command:
    command: int
    params: tuple[float, float, float, float, float, float, float]  # COMMAND_INT: x, y as param5, param6
    sender: tuple[int, int]


@dataclass(slots=True)
class _Stream:
    default_interval_s: float | None  # None: off
    interval_s: float | None
    next_due_s: float | None = None  # None: due at the next service


@dataclass(frozen=True, slots=True)
class _Item:
    seq: int
    frame: int
    command: int
    x: int
    y: int
    z: float


@dataclass(slots=True)
class _Upload:
    count: int
    sender: tuple[int, int]
    requested_s: float  # when the pending item was last requested
    items: list[_Item]
    tries: int = 1  # requests sent for the pending item


class _MissionRefusedError(Exception):
    def __init__(self, result: int, text: str) -> None:
        super().__init__(text)
        self.result = result
        self.text = text


def _interval(rate_hz: float) -> float | None:
    return 1.0 / rate_hz if rate_hz > 0.0 else None


def _integral(value: float) -> int | None:
    """A float param that must carry an integer: the integer, or None."""
    return int(value) if math.isfinite(value) and value == int(value) else None


def _clamp_int(value: float, bounds: tuple[int, int], invalid: int = 0) -> int:
    # A diverged estimate must not crash the link: NaN maps to `invalid`, infinities to the bounds.
    if math.isnan(value):
        return invalid
    return round(min(max(value, float(bounds[0])), float(bounds[1])))


def _heading_deg(q_wxyz: tuple[float, float, float, float]) -> float:
    return math.degrees(euler_rad_from_quat(q_wxyz)[2]) % 360.0


def _enum_name(enum: str, value: int) -> str:
    entry = mavlink.enums[enum].get(value)
    return entry.name if entry is not None else str(value)


class GroundLink:
    """The vehicle's MAVLink ground link; call `service` once per FSW cycle."""

    def __init__(
        self,
        endpoint: MavEndpoint,
        params: ParamStore,
        commands: VehicleCommands,
        phase_s: Mapping[str, float] | None = None,
    ) -> None:
        """`phase_s`: a stream's first slot (s on the clock `service` is given), its cadence from there; a stream
        without one is due at the first service."""
        self._endpoint = endpoint
        self._params = params
        self._commands = commands
        # Our own identity is the endpoint's: messages for another system or component are not ours.
        self._sysid: int = endpoint.mav.srcSystem
        self._compid: int = endpoint.mav.srcComponent
        self.stats = LinkStats()
        self._now_s = 0.0
        self._last_service_s: float | None = None
        self._last_gcs_heartbeat_s: float | None = None
        self._telemetry: Telemetry | None = None
        self._provider: Callable[[], Telemetry] = self._no_snapshot
        self._upload: _Upload | None = None
        # The last upload's sender, last seq and MISSION_ACK result: a GCS that lost our ACK resends its
        # last item, and gets the same ACK again instead of silence.
        self._finished: tuple[tuple[int, int], int, int] | None = None
        self._statustext_id = 0
        self._after_ack: list[MavMessage] = []  # what a command asked for goes out after its COMMAND_ACK

        phases = phase_s or {}
        unknown = set(phases) - set(p.TELEMETRY_RATES_HZ)
        if unknown:
            raise ValueError(f"phase for streams the link does not send: {sorted(unknown)}")
        self._streams = {
            name: _Stream(_interval(rate), _interval(rate), phases.get(name))
            for name, rate in p.TELEMETRY_RATES_HZ.items()
        }
        self._next_due_s = -math.inf  # the earliest stream's due time; -inf: walk the streams at the next service
        self._stream_by_id = {message_id: name for name, message_id in TELEMETRY.items()}
        self._builders: dict[str, Callable[[Telemetry], list[MavMessage]]] = {
            "HEARTBEAT": lambda t: [self._heartbeat(t)],
            "SYS_STATUS": lambda t: [self._sys_status(t)],
            "ATTITUDE": lambda t: [self._attitude(t)],
            "ATTITUDE_QUATERNION": lambda t: [self._attitude_quaternion(t)],
            "LOCAL_POSITION_NED": lambda t: [self._local_position(t)],
            "GLOBAL_POSITION_INT": lambda t: [self._global_position(t)],
            "VFR_HUD": lambda t: [self._vfr_hud(t)],
            "EXTENDED_SYS_STATE": lambda t: [self._extended_sys_state(t)],
            "ESTIMATOR_STATUS": lambda t: [self._estimator_status(t)],
            "ACTUATOR_OUTPUT_STATUS": lambda t: [self._actuator_output_status(t)],
            "NAMED_VALUE_FLOAT": self._named_values,
            "CURRENT_MODE": lambda t: [self._current_mode(t.mode)],
        }
        self._command_handlers: dict[int, Callable[[_Command], CommandResult]] = {
            mavlink.MAV_CMD_COMPONENT_ARM_DISARM: self._cmd_arm,
            mavlink.MAV_CMD_DO_SET_MODE: self._cmd_set_mode,
            mavlink.MAV_CMD_MISSION_START: lambda _: self._commands.mission_start(),
            mavlink.MAV_CMD_DO_FLIGHTTERMINATION: self._cmd_terminate,
            mavlink.MAV_CMD_SET_MESSAGE_INTERVAL: self._cmd_message_interval,
            mavlink.MAV_CMD_REQUEST_MESSAGE: self._cmd_request_message,
        }
        self._message_handlers: dict[str, Callable[[MavMessage], None]] = {
            "HEARTBEAT": self._on_heartbeat,
            "COMMAND_LONG": self._on_command_long,
            "COMMAND_INT": self._on_command_int,
            "PARAM_REQUEST_LIST": self._on_param_request_list,
            "PARAM_REQUEST_READ": self._on_param_request_read,
            "PARAM_SET": self._on_param_set,
            "MISSION_COUNT": self._on_mission_count,
            "MISSION_ITEM_INT": self._on_mission_item_int,
            "MISSION_REQUEST_LIST": self._on_mission_request_list,
            "MISSION_REQUEST_INT": self._on_mission_request,
            "MISSION_REQUEST": self._on_mission_request,
            "MISSION_CLEAR_ALL": self._on_mission_clear_all,
        }
        # The tables at the top are the declaration; these are the implementation. They must agree.
        assert set(self._builders) == set(TELEMETRY)
        assert set(self._command_handlers) == set(COMMANDS)
        assert set(self._message_handlers) == INCOMING

    # --- public ------------------------------------------------------------------------------------------
    @property
    def gcs_connected(self) -> bool:
        """A GCS heartbeat within GCS_HEARTBEAT_TIMEOUT_S of the last `service` call."""
        if self._last_service_s is None or self._last_gcs_heartbeat_s is None:
            return False
        return self._last_service_s - self._last_gcs_heartbeat_s <= p.GCS_HEARTBEAT_TIMEOUT_S

    def service(self, now_s: float, telemetry: Telemetry | Callable[[], Telemetry], max_messages: int = 50) -> None:
        """Answer what came in, send the telemetry that is due, and retry a stalled mission upload.

        `telemetry` may be a snapshot or a function that builds one: it is then built only when some
        message needs it, at most once per call (most 100 Hz cycles send nothing)."""
        self._now_s = now_s
        self._last_service_s = now_s
        self._provider = telemetry if callable(telemetry) else (lambda: telemetry)
        self._telemetry = None  # answers to REQUEST_MESSAGE come from this very snapshot
        self._drain(max_messages)
        self._send_due(now_s)
        self._retry_upload(now_s)

    @staticmethod
    def _no_snapshot() -> Telemetry:
        raise RuntimeError("telemetry asked for outside service()")

    def _snapshot(self) -> Telemetry:
        if self._telemetry is None:
            self._telemetry = self._provider()
        return self._telemetry

    def announce_mode(self, mode: FlightMode, text: str) -> None:
        """A mode transition: STATUSTEXT and CURRENT_MODE at once, not at the next stream slot."""
        event = "MODE_ABORT" if mode is FlightMode.ABORT else "MODE"
        self._event(event, mode=mode.name, text=text)
        self._send(self._current_mode(mode))

    def statustext(self, text: str, severity: int) -> None:
        """STATUSTEXT; a text longer than one message goes out in chunks that share a non-zero id."""
        data = text.encode("ascii", "replace")
        if len(data) <= STATUSTEXT_CHUNK:
            self._send(mavlink.MAVLink_statustext_message(severity=severity, text=data, id=0, chunk_seq=0))
            return
        data = data[: STATUSTEXT_CHUNK * STATUSTEXT_MAX_CHUNKS - 1]  # keep room for the terminating NUL
        chunks = [data[i : i + STATUSTEXT_CHUNK] for i in range(0, len(data), STATUSTEXT_CHUNK)]
        if len(chunks[-1]) == STATUSTEXT_CHUNK:
            chunks.append(b"")  # a full chunk has no NUL: an empty one tells the receiver the text ended
        self._statustext_id = self._statustext_id % _UINT16_MAX + 1
        for seq, chunk in enumerate(chunks):
            self._send(
                mavlink.MAVLink_statustext_message(severity=severity, text=chunk, id=self._statustext_id, chunk_seq=seq)
            )

    # --- plumbing ----------------------------------------------------------------------------------------------
    def _send(self, message: MavMessage) -> None:
        self._endpoint.send(message)
        self.stats.messages_sent += 1

    def _event(self, name: str, **arguments: object) -> None:
        event = EVENTS[name]
        self.statustext(event.template.format(**arguments), event.severity)

    def _drain(self, max_messages: int) -> None:
        budget = max_messages
        while budget > 0:
            before = self._endpoint.counters.datagrams_in
            messages = self._endpoint.recv(0.0)
            if self._endpoint.counters.datagrams_in == before:
                break  # empty; a malformed datagram also gives no message, but it counts and we go on
            budget -= max(1, len(messages))
            for message in messages:
                self._handle(message)

    def _handle(self, message: MavMessage) -> None:
        handler = self._message_handlers.get(message.get_type())
        if handler is None or message.get_srcSystem() == self._sysid:
            return  # unknown type, or our own datagram looped back
        target_system = getattr(message, "target_system", 0)
        target_component = getattr(message, "target_component", 0)
        if target_system not in (0, self._sysid) or target_component not in (0, self._compid):
            return  # for someone else: their answer, not ours
        handler(message)

    def _send_due(self, now_s: float) -> None:
        if now_s + _DUE_TOLERANCE_S < self._next_due_s:
            return  # most cycles: nothing due, and no walk over the streams
        burst: list[MavMessage] = []
        next_due_s = math.inf
        for name, stream in self._streams.items():
            if stream.interval_s is None:
                continue
            if stream.next_due_s is None or now_s + _DUE_TOLERANCE_S >= stream.next_due_s:
                burst.extend(self._builders[name](self._snapshot()))
                # Keep the cadence (no drift from the call period), but never try to catch up on a gap.
                due = (now_s if stream.next_due_s is None else stream.next_due_s) + stream.interval_s
                stream.next_due_s = due if due > now_s + _DUE_TOLERANCE_S else now_s + stream.interval_s
            next_due_s = min(next_due_s, stream.next_due_s)
        self._next_due_s = next_due_s
        if burst:
            # One cycle's streams share datagrams (MAVLink over UDP allows whole packets back to back).
            self._endpoint.send_batch(burst)
            self.stats.messages_sent += len(burst)

    # --- telemetry builders -----------------------------------------------------------------------------------
    def _heartbeat(self, t: Telemetry) -> MavMessage:
        base_mode = p.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if t.armed else 0)
        return mavlink.MAVLink_heartbeat_message(
            type=p.MAV_TYPE_ROCKET,
            autopilot=p.MAV_AUTOPILOT_GENERIC,
            base_mode=base_mode,
            custom_mode=int(t.mode),
            system_status=SYSTEM_STATUS[t.mode],
            mavlink_version=3,
        )

    def _sys_status(self, t: Telemetry) -> MavMessage:
        # Sensor health lives in ESTIMATOR_STATUS; no battery (-1 / UINT16_MAX: unknown).
        errors = min(self._endpoint.counters.malformed_datagrams, _UINT16_MAX)
        return mavlink.MAVLink_sys_status_message(
            onboard_control_sensors_present=0,
            onboard_control_sensors_enabled=0,
            onboard_control_sensors_health=0,
            load=_clamp_int(t.load_permille, (0, _UINT16_MAX)),  # above 1000: the cycle overran
            voltage_battery=_UINT16_MAX,
            current_battery=-1,
            battery_remaining=-1,
            drop_rate_comm=0,
            errors_comm=errors,
            errors_count1=0,
            errors_count2=0,
            errors_count3=0,
            errors_count4=0,
        )

    def _attitude(self, t: Telemetry) -> MavMessage:
        roll, pitch, yaw = euler_rad_from_quat(t.q_wxyz)
        p_rate, q_rate, r_rate = t.omega_b_rad_s
        return mavlink.MAVLink_attitude_message(
            time_boot_ms=t.time_boot_ms & _UINT32_MASK,
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            rollspeed=p_rate,
            pitchspeed=q_rate,
            yawspeed=r_rate,
        )

    def _attitude_quaternion(self, t: Telemetry) -> MavMessage:
        w, x, y, z = t.q_wxyz
        p_rate, q_rate, r_rate = t.omega_b_rad_s
        return mavlink.MAVLink_attitude_quaternion_message(
            time_boot_ms=t.time_boot_ms & _UINT32_MASK,
            q1=w,
            q2=x,
            q3=y,
            q4=z,
            rollspeed=p_rate,
            pitchspeed=q_rate,
            yawspeed=r_rate,
            repr_offset_q=[0.0, 0.0, 0.0, 0.0],  # zeros: no display offset
        )

    def _local_position(self, t: Telemetry) -> MavMessage:
        x, y, z = t.pos_ned_m
        vx, vy, vz = t.vel_ned_m_s
        return mavlink.MAVLink_local_position_ned_message(
            time_boot_ms=t.time_boot_ms & _UINT32_MASK, x=x, y=y, z=z, vx=vx, vy=vy, vz=vz
        )

    def _global_position(self, t: Telemetry) -> MavMessage:
        vx, vy, vz = t.vel_ned_m_s
        alt_mm = _clamp_int(t.alt_m * 1000.0, _INT32)
        heading = _heading_deg(t.q_wxyz)
        return mavlink.MAVLink_global_position_int_message(
            time_boot_ms=t.time_boot_ms & _UINT32_MASK,
            lat=_clamp_int(t.lat_deg * 1e7, _INT32),
            lon=_clamp_int(t.lon_deg * 1e7, _INT32),
            alt=alt_mm,
            relative_alt=alt_mm,  # the estimate's altitude; the target's is the GCS's business
            # int16 cm/s holds +-327 m/s: a re-entering booster is faster, so the speed is clamped.
            vx=_clamp_int(vx * 100.0, _INT16),
            vy=_clamp_int(vy * 100.0, _INT16),
            vz=_clamp_int(vz * 100.0, _INT16),
            hdg=_clamp_int(heading * 100.0, (0, 35_999), invalid=_UINT16_MAX),  # UINT16_MAX: unknown
        )

    def _vfr_hud(self, t: Telemetry) -> MavMessage:
        vn, ve, vd = t.vel_ned_m_s
        return mavlink.MAVLink_vfr_hud_message(
            airspeed=t.airspeed_m_s,
            groundspeed=math.hypot(vn, ve),
            heading=_clamp_int(_heading_deg(t.q_wxyz), (0, 359)),
            throttle=_clamp_int(t.throttle * 100.0, (0, 100)),
            alt=t.alt_m,
            climb=-vd,
        )

    def _extended_sys_state(self, t: Telemetry) -> MavMessage:
        landed = mavlink.MAV_LANDED_STATE_ON_GROUND if t.landed else mavlink.MAV_LANDED_STATE_IN_AIR
        return mavlink.MAVLink_extended_sys_state_message(
            vtol_state=mavlink.MAV_VTOL_STATE_UNDEFINED, landed_state=landed
        )

    def _estimator_status(self, t: Telemetry) -> MavMessage:
        return mavlink.MAVLink_estimator_status_message(
            time_usec=t.time_usec & _UINT64_MASK,
            flags=t.estimator_flags & _UINT16_MAX,
            vel_ratio=t.vel_ratio,
            pos_horiz_ratio=t.pos_horiz_ratio,
            pos_vert_ratio=t.pos_vert_ratio,
            mag_ratio=0.0,  # no magnetometer
            hagl_ratio=t.hagl_ratio,
            tas_ratio=0.0,  # no airspeed sensor
            pos_horiz_accuracy=t.pos_horiz_accuracy_m,
            pos_vert_accuracy=t.pos_vert_accuracy_m,
        )

    def _actuator_output_status(self, t: Telemetry) -> MavMessage:
        values = list(t.actuators[:_ACTUATOR_SLOTS])
        return mavlink.MAVLink_actuator_output_status_message(
            time_usec=t.time_usec & _UINT64_MASK,
            active=(1 << len(values)) - 1,
            actuator=values + [0.0] * (_ACTUATOR_SLOTS - len(values)),
        )

    def _named_values(self, t: Telemetry) -> list[MavMessage]:
        messages = []
        for name, value in t.named_values:
            encoded = name.encode("ascii")
            if not encoded or len(encoded) > NAMED_VALUE_NAME_MAX:
                # A programming error in the executive's table: loud, on the first cycle that sends it.
                raise ValueError(f"NAMED_VALUE_FLOAT name {name!r} must have 1 to 10 ASCII characters")
            messages.append(
                mavlink.MAVLink_named_value_float_message(
                    time_boot_ms=t.time_boot_ms & _UINT32_MASK, name=encoded, value=value
                )
            )
        return messages

    def _current_mode(self, mode: FlightMode) -> MavMessage:
        # The sequencer decides the mode; intended and current are the same mode as far as the link knows.
        return mavlink.MAVLink_current_mode_message(
            standard_mode=0, custom_mode=int(mode), intended_custom_mode=int(mode)
        )

    def _available_modes(self, index: int) -> MavMessage:
        mode = list(FlightMode)[index - 1]
        return mavlink.MAVLink_available_modes_message(
            number_modes=len(FlightMode),
            mode_index=index,
            standard_mode=0,
            custom_mode=int(mode),
            properties=0,
            mode_name=mode.name.encode("ascii"),
        )

    # --- heartbeat --------------------------------------------------------------------------------------
    def _on_heartbeat(self, message: MavMessage) -> None:
        if message.type == mavlink.MAV_TYPE_GCS:
            self.stats.gcs_heartbeats += 1
            self._last_gcs_heartbeat_s = self._now_s

    # --- commands -----------------------------------------------------------------------------------------
    def _on_command_long(self, m: MavMessage) -> None:
        params = (m.param1, m.param2, m.param3, m.param4, m.param5, m.param6, m.param7)
        self._command(_Command(m.command, params, (m.get_srcSystem(), m.get_srcComponent())))

    def _on_command_int(self, m: MavMessage) -> None:
        params = (m.param1, m.param2, m.param3, m.param4, float(m.x), float(m.y), m.z)
        self._command(_Command(m.command, params, (m.get_srcSystem(), m.get_srcComponent())))

    def _command(self, command: _Command) -> None:
        self.stats.commands += 1
        self._after_ack = []
        handler = self._command_handlers.get(command.command)
        if handler is None:
            outcome = CommandResult(mavlink.MAV_RESULT_UNSUPPORTED, "not supported")
        elif not all(math.isfinite(value) for value in command.params):
            outcome = CommandResult(mavlink.MAV_RESULT_DENIED, "non-finite parameter")
        else:
            outcome = handler(command)
        self._send(
            mavlink.MAVLink_command_ack_message(
                command=command.command,
                result=outcome.result,
                progress=0,
                result_param2=0,
                target_system=command.sender[0],
                target_component=command.sender[1],
            )
        )
        self.stats.acks += 1
        if outcome.result != mavlink.MAV_RESULT_ACCEPTED:
            self.stats.denied += 1
            name = COMMANDS.get(command.command, f"MAV_CMD {command.command}")
            result = _enum_name("MAV_RESULT", outcome.result).removeprefix("MAV_RESULT_")
            self._event("COMMAND_REFUSED", command=name, result=result, text=outcome.text)
        for message in self._after_ack:
            self._send(message)
        self._after_ack = []

    def _cmd_arm(self, c: _Command) -> CommandResult:
        arm = _integral(c.params[0])
        if arm not in (0, 1):
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"param1 {c.params[0]} is neither 0 nor 1")
        return self._commands.arm(arm == 1, force=c.params[1] == p.ARM_FORCE_MAGIC)

    def _cmd_set_mode(self, c: _Command) -> CommandResult:
        base_mode = _integral(c.params[0])
        if base_mode is None or not base_mode & p.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
            return CommandResult(mavlink.MAV_RESULT_DENIED, "only custom modes (base mode flag 1)")
        custom = _integral(c.params[1])
        if custom is None or custom not in _MODE_VALUES:
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"no custom mode {c.params[1]:g}")
        return self._commands.set_mode(FlightMode(custom))

    def _cmd_terminate(self, c: _Command) -> CommandResult:
        if c.params[0] > 0.5:
            return self._commands.safe()
        return CommandResult(mavlink.MAV_RESULT_DENIED, "termination cannot be undone")

    def _cmd_message_interval(self, c: _Command) -> CommandResult:
        message_id, interval_us = _integral(c.params[0]), c.params[1]
        name = self._stream_by_id.get(message_id) if message_id is not None else None
        if name is None:
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"message {c.params[0]:g} is not streamed")
        if name in FIXED_RATE_STREAMS:
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"{name} rate is fixed")
        stream = self._streams[name]
        if interval_us == -1.0:
            stream.interval_s = None
        elif interval_us == 0.0:
            stream.interval_s = stream.default_interval_s
        elif interval_us > 0.0:
            stream.interval_s = interval_us * 1e-6
        else:
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"interval {interval_us:g} us")
        stream.next_due_s = None  # the new rate starts now, not after the old interval
        self._next_due_s = -math.inf
        return CommandResult(mavlink.MAV_RESULT_ACCEPTED)

    def _cmd_request_message(self, c: _Command) -> CommandResult:
        message_id, argument = _integral(c.params[0]), c.params[1]
        if message_id == mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES:
            index = _integral(argument)
            if index == 0:
                self._after_ack.extend(self._available_modes(i) for i in range(1, len(FlightMode) + 1))
            elif index is not None and 1 <= index <= len(FlightMode):
                self._after_ack.append(self._available_modes(index))
            else:
                return CommandResult(mavlink.MAV_RESULT_DENIED, f"no mode index {argument:g}")
            return CommandResult(mavlink.MAV_RESULT_ACCEPTED)
        if message_id == mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL:
            wanted = _integral(argument)
            if wanted is None or not 0 <= wanted <= _UINT16_MAX:
                return CommandResult(mavlink.MAV_RESULT_DENIED, f"no message id {argument:g}")
            name = self._stream_by_id.get(wanted)
            # MESSAGE_INTERVAL.interval_us: -1 disabled, 0 not available, else the interval.
            interval_us = 0
            if name is not None:
                interval_s = self._streams[name].interval_s
                interval_us = -1 if interval_s is None else round(interval_s * 1e6)
            self._after_ack.append(mavlink.MAVLink_message_interval_message(message_id=wanted, interval_us=interval_us))
            return CommandResult(mavlink.MAV_RESULT_ACCEPTED)
        name = self._stream_by_id.get(message_id) if message_id is not None else None
        if name is None:
            return CommandResult(mavlink.MAV_RESULT_DENIED, f"message {c.params[0]:g} not available")
        self._after_ack.extend(self._builders[name](self._snapshot()))
        return CommandResult(mavlink.MAV_RESULT_ACCEPTED)

    # --- parameters -----------------------------------------------------------------------------------------
    def _param_value(self, name: str) -> MavMessage:
        names = self._params.names()
        return mavlink.MAVLink_param_value_message(
            param_id=name.encode("ascii"),
            param_value=self._params[name],
            param_type=mavlink.MAV_PARAM_TYPE_REAL32,
            param_count=len(names),
            param_index=self._params.index(name),
        )

    def _on_param_request_list(self, _: MavMessage) -> None:
        for name in self._params.names():
            self._send(self._param_value(name))

    def _on_param_request_read(self, m: MavMessage) -> None:
        names = self._params.names()
        if m.param_index < 0:
            if m.param_id in names:
                self._send(self._param_value(m.param_id))
                return
            what = repr(m.param_id)
        else:
            if m.param_index < len(names):
                self._send(self._param_value(names[m.param_index]))
                return
            what = f"#{m.param_index}"
        # The standard answers nothing; a text tells the operator why the read timed out.
        self._event("PARAM_UNKNOWN", what=what)

    def _on_param_set(self, m: MavMessage) -> None:
        # Every value is REAL32 on this vehicle, whatever param_type the GCS sent.
        name = m.param_id
        try:
            self._params.set(name, m.param_value)
        except ParamError as error:
            self.stats.param_rejected += 1
            self._event("PARAM_REFUSED", error=str(error))
            if name in self._params.names():
                self._send(self._param_value(name))  # the old value: the GCS sees its set did not take
            return
        self.stats.param_sets += 1
        self._send(self._param_value(name))

    # --- mission: one NAV_LAND item, the landing target -----------------------------------------------------
    def _mission_ack(self, sender: tuple[int, int], result: int, mission_type: int = 0) -> None:
        self._send(
            mavlink.MAVLink_mission_ack_message(
                target_system=sender[0], target_component=sender[1], type=result, mission_type=mission_type
            )
        )

    def _request_item(self, upload: _Upload) -> None:
        self._send(
            mavlink.MAVLink_mission_request_int_message(
                target_system=upload.sender[0],
                target_component=upload.sender[1],
                seq=len(upload.items),
                mission_type=mavlink.MAV_MISSION_TYPE_MISSION,
            )
        )
        upload.requested_s = self._now_s

    def _refuse_mission(self, sender: tuple[int, int], result: int, text: str) -> None:
        self.stats.missions_rejected += 1
        self._mission_ack(sender, result)
        name = _enum_name("MAV_MISSION_RESULT", result).removeprefix("MAV_MISSION_")
        self._event("MISSION_REFUSED", result=name, text=text)

    def _only_plain_missions(self, m: MavMessage, *, also: int | None = None) -> bool:
        """Fence and rally plans are not supported: MISSION_ACK UNSUPPORTED, and False."""
        if m.mission_type in (mavlink.MAV_MISSION_TYPE_MISSION, also):
            return True
        self._mission_ack((m.get_srcSystem(), m.get_srcComponent()), mavlink.MAV_MISSION_UNSUPPORTED, m.mission_type)
        return False

    def _on_mission_count(self, m: MavMessage) -> None:
        if not self._only_plain_missions(m):
            return
        sender = (m.get_srcSystem(), m.get_srcComponent())
        self._upload = None  # a new count restarts any upload in progress (the GCS has given up on it)
        self._finished = None
        if m.count == 0:
            self._refuse_mission(sender, mavlink.MAV_MISSION_INVALID, "a mission needs a NAV_LAND item")
        elif m.count > p.MISSION_MAX_ITEMS:
            self._refuse_mission(sender, mavlink.MAV_MISSION_NO_SPACE, f"at most {p.MISSION_MAX_ITEMS} items")
        else:
            self._upload = _Upload(count=m.count, sender=sender, requested_s=self._now_s, items=[])
            self._request_item(self._upload)

    def _on_mission_item_int(self, m: MavMessage) -> None:
        upload = self._upload
        sender = (m.get_srcSystem(), m.get_srcComponent())
        if not self._only_plain_missions(m):
            return
        if upload is None:
            if self._finished is not None and self._finished[:2] == (sender, m.seq):
                self._mission_ack(sender, self._finished[2])
            return  # otherwise no upload is in progress: nothing to do with a stray item
        if sender != upload.sender:
            return  # another GCS's item cannot belong to this upload
        expected = len(upload.items)
        if m.seq == expected - 1:
            return  # a duplicate of the item just taken (our retry crossed it): harmless
        if m.seq != expected:
            self._upload = None
            self._refuse_mission(
                upload.sender, mavlink.MAV_MISSION_INVALID_SEQUENCE, f"item {m.seq}, expected {expected}"
            )
            return
        upload.items.append(_Item(m.seq, m.frame, m.command, m.x, m.y, m.z))
        upload.tries = 1
        if len(upload.items) < upload.count:
            self._request_item(upload)
            return
        self._upload = None
        self._finished = (upload.sender, m.seq, self._finish_upload(upload))

    def _finish_upload(self, upload: _Upload) -> int:
        """Validate the whole mission, hand the target over, and return the MISSION_ACK result sent."""
        try:
            land = self._landing_item(upload.items)
        except _MissionRefusedError as refusal:
            self._refuse_mission(upload.sender, refusal.result, refusal.text)
            return refusal.result
        lat, lon, alt = land.x * 1e-7, land.y * 1e-7, land.z
        # Both frames pass z unchanged: the application owns the meaning of the target altitude.
        accepted, text = self._commands.set_target(lat, lon, alt)
        if not accepted:
            self._refuse_mission(upload.sender, mavlink.MAV_MISSION_DENIED, text)
            return mavlink.MAV_MISSION_DENIED
        self.stats.missions_accepted += 1
        self._mission_ack(upload.sender, mavlink.MAV_MISSION_ACCEPTED)
        self._event("MISSION_ACCEPTED", lat=lat, lon=lon, alt=alt)
        if len(upload.items) > 1:
            self._event("MISSION_ITEMS_IGNORED", n=len(upload.items) - 1)
        return mavlink.MAV_MISSION_ACCEPTED

    @staticmethod
    def _landing_item(items: list[_Item]) -> _Item:
        lands = [item for item in items if item.command == p.MAV_CMD_NAV_LAND]
        if len(lands) != 1:
            raise _MissionRefusedError(mavlink.MAV_MISSION_INVALID, f"{len(lands)} NAV_LAND items, need exactly 1")
        land = lands[0]
        if land.frame not in MISSION_FRAMES:
            raise _MissionRefusedError(mavlink.MAV_MISSION_UNSUPPORTED_FRAME, f"NAV_LAND in frame {land.frame}")
        if not abs(land.x) <= 900_000_000:
            raise _MissionRefusedError(mavlink.MAV_MISSION_INVALID_PARAM5_X, f"latitude {land.x * 1e-7}")
        if not abs(land.y) <= 1_800_000_000:
            raise _MissionRefusedError(mavlink.MAV_MISSION_INVALID_PARAM6_Y, f"longitude {land.y * 1e-7}")
        if not math.isfinite(land.z):
            raise _MissionRefusedError(mavlink.MAV_MISSION_INVALID_PARAM7, f"altitude {land.z}")
        return land

    def _retry_upload(self, now_s: float) -> None:
        upload = self._upload
        if upload is None or now_s - upload.requested_s + _DUE_TOLERANCE_S < p.MISSION_ITEM_TIMEOUT_S:
            return
        if upload.tries >= p.MISSION_MAX_TRIES:
            self._upload = None
            self.stats.missions_rejected += 1
            self._mission_ack(upload.sender, mavlink.MAV_MISSION_ERROR)
            self._event("MISSION_TIMEOUT", seq=len(upload.items))
            return
        upload.tries += 1
        self._request_item(upload)

    def _on_mission_request_list(self, m: MavMessage) -> None:
        if not self._only_plain_missions(m):
            return
        self._send(
            mavlink.MAVLink_mission_count_message(
                target_system=m.get_srcSystem(),
                target_component=m.get_srcComponent(),
                count=1,
                mission_type=mavlink.MAV_MISSION_TYPE_MISSION,
            )
        )

    def _on_mission_request(self, m: MavMessage) -> None:
        if not self._only_plain_missions(m):
            return
        sender = (m.get_srcSystem(), m.get_srcComponent())
        if m.seq != 0:
            self._mission_ack(sender, mavlink.MAV_MISSION_INVALID_SEQUENCE)
            return
        lat, lon, alt = self._commands.target()
        self._send(
            mavlink.MAVLink_mission_item_int_message(
                target_system=sender[0],
                target_component=sender[1],
                seq=0,
                frame=mavlink.MAV_FRAME_GLOBAL_INT,
                command=p.MAV_CMD_NAV_LAND,
                current=0,
                autocontinue=1,
                param1=0.0,
                param2=0.0,
                param3=0.0,
                param4=0.0,
                x=_clamp_int(lat * 1e7, _INT32),
                y=_clamp_int(lon * 1e7, _INT32),
                z=alt,
                mission_type=mavlink.MAV_MISSION_TYPE_MISSION,
            )
        )

    def _on_mission_clear_all(self, m: MavMessage) -> None:
        # MAV_MISSION_TYPE_ALL clears everything we have, which is the plain mission.
        if not self._only_plain_missions(m, also=mavlink.MAV_MISSION_TYPE_ALL):
            return
        # Accepted, but the landing target stays: a booster in flight always needs somewhere to land, and
        # the mission file's target is the fallback. A download after a clear still shows that target.
        self._upload = None
        self._mission_ack((m.get_srcSystem(), m.get_srcComponent()), mavlink.MAV_MISSION_ACCEPTED)
