"""What the ground station knows of the flight, from the vehicle's messages alone. Pure: no socket, no clock.

`FlightState.handle(message)` keeps the vehicle time, the mode history, the status texts (chunks joined),
the newest values for the status line and the figures the report takes from telemetry (pitch tracking),
and returns the events a person should see (mode changes, texts). `series_of(message)` turns a telemetry
message into named scalar series for plotting, from one table per message type.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Final

from booster import protocol as p
from booster.link import MavMessage, mavlink
from booster.protocol import Channel, FlightMode

FLIGHT_MODES: Final = frozenset(
    {FlightMode.COAST, FlightMode.FLIP, FlightMode.ENTRY_BURN, FlightMode.AERO_DESCENT, FlightMode.LANDING_BURN}
)
STATUSTEXT_CHUNK: Final = 50  # STATUSTEXT.text is char[50]: a shorter chunk ends a chunked text


@dataclass(frozen=True, slots=True)
class ModeChange:
    t_s: float  # vehicle time (the plant clock the FSW stamps its telemetry with)
    mode: FlightMode
    previous: FlightMode | None


@dataclass(frozen=True, slots=True)
class Text:
    t_s: float
    severity: int  # MAV_SEVERITY
    text: str


Event = ModeChange | Text


def _text(raw: str | bytes) -> str:
    return raw.decode("ascii", "replace") if isinstance(raw, bytes) else raw


def vehicle_time_s(message: MavMessage) -> float | None:
    """The vehicle clock a message carries, if any."""
    usec = getattr(message, "time_usec", None)
    if usec is not None and message.get_type() in ("ACTUATOR_OUTPUT_STATUS", "ESTIMATOR_STATUS"):
        return float(usec) * 1e-6
    ms = getattr(message, "time_boot_ms", None)
    return float(ms) * 1e-3 if ms is not None else None


class StatusTextAssembler:
    """STATUSTEXT chunks sharing a non-zero id make one text; id 0 is a whole text."""

    def __init__(self) -> None:
        self._parts: dict[int, list[str]] = {}

    def add(self, message: MavMessage) -> str | None:
        raw = message.text if isinstance(message.text, bytes) else message.text.encode("ascii", "replace")
        chunk = raw.split(b"\0", 1)[0].decode("ascii", "replace")
        if message.id == 0:
            return chunk
        parts = self._parts.setdefault(message.id, [])
        parts.append(chunk)
        if len(raw.rstrip(b"\0")) < STATUSTEXT_CHUNK:  # a short (or empty) chunk closes the text
            return "".join(self._parts.pop(message.id))
        return None


@dataclass(slots=True)
class Tracking:
    """Pitch against its setpoint, sampled where both come in the same NAMED_VALUE_FLOAT batch, in flight."""

    errors_deg: list[float] = field(default_factory=list)
    _pitch: tuple[float, float] | None = None  # (time, value) of the newest pitch_deg
    _setpoint: tuple[float, float] | None = None

    def add(self, name: str, t_s: float, value: float, in_flight: bool) -> None:
        if name == "pitch_deg":
            self._pitch = (t_s, value)
        elif name == "pitch_sp":
            self._setpoint = (t_s, value)
        else:
            return
        pitch, setpoint = self._pitch, self._setpoint
        if not in_flight or pitch is None or setpoint is None or pitch[0] != setpoint[0]:
            return
        if math.isfinite(pitch[1] - setpoint[1]):
            # Both lie in (-180, 180]: a stage near 180 deg (engines first, retrograde) is the same attitude
            # on either side of the wrap.
            self.errors_deg.append(abs((pitch[1] - setpoint[1] + 180.0) % 360.0 - 180.0))
        self._pitch = self._setpoint = None  # one sample per pair


@dataclass(slots=True)
class FlightState:
    t_s: float = 0.0
    mode: FlightMode | None = None
    armed: bool = False
    modes: list[ModeChange] = field(default_factory=list)
    texts: list[Text] = field(default_factory=list)
    latest: dict[str, float] = field(default_factory=dict)  # status-line values, by series name
    named: dict[str, float] = field(default_factory=dict)  # newest NAMED_VALUE_FLOAT by name
    unknown_named: set[str] = field(default_factory=set)  # names not in booster.protocol.NAMED_VALUES
    tracking: Tracking = field(default_factory=Tracking)
    counts: dict[str, int] = field(default_factory=dict)
    _assembler: StatusTextAssembler = field(default_factory=StatusTextAssembler)

    @property
    def separation_t_s(self) -> float | None:
        for change in self.modes:
            if change.mode in FLIGHT_MODES:
                return change.t_s
        return None

    @property
    def has_flown(self) -> bool:
        return self.separation_t_s is not None

    @property
    def in_flight(self) -> bool:
        return self.mode in FLIGHT_MODES

    def handle(self, message: MavMessage) -> list[Event]:
        kind = message.get_type()
        self.counts[kind] = self.counts.get(kind, 0) + 1
        t = vehicle_time_s(message)
        if t is not None and t > self.t_s:
            self.t_s = t
        events: list[Event] = []
        if kind == "HEARTBEAT":
            if message.type == mavlink.MAV_TYPE_GCS:
                return events
            self.armed = bool(message.base_mode & mavlink.MAV_MODE_FLAG_SAFETY_ARMED)
            self._set_mode(message.custom_mode, events)
        elif kind == "CURRENT_MODE":
            self._set_mode(message.custom_mode, events)
        elif kind == "STATUSTEXT":
            text = self._assembler.add(message)
            if text is not None:
                entry = Text(self.t_s, int(message.severity), text)
                self.texts.append(entry)
                events.append(entry)
        elif kind == "NAMED_VALUE_FLOAT":
            name = _text(message.name).split("\0", 1)[0]
            self.named[name] = float(message.value)
            if name not in p.NAMED_VALUES:
                self.unknown_named.add(name)
            self.tracking.add(name, self.t_s, float(message.value), self.in_flight)
        for name, value in series_of(message):
            self.latest[name] = value
        return events

    def _set_mode(self, custom_mode: int, events: list[Event]) -> None:
        try:
            mode = FlightMode(custom_mode)
        except ValueError:
            return  # a mode this ground station does not know: keep showing the last known one
        if mode is self.mode:
            return
        change = ModeChange(self.t_s, mode, self.mode)
        self.mode = mode
        self.modes.append(change)
        events.append(change)

    def mode_intervals(self, end_t_s: float) -> list[tuple[FlightMode, float, float]]:
        """(mode, start, end) in vehicle time; the last mode ends at `end_t_s`."""
        out = []
        for change, following in zip(self.modes, [*self.modes[1:], None], strict=True):
            end = following.t_s if following is not None else max(end_t_s, change.t_s)
            out.append((change.mode, change.t_s, end))
        return out


# --- plotting series: entity path -> value, per message type --------------------------------------------------
Extractor = Callable[[MavMessage], float]


def _actuator(index: int) -> Extractor:
    return lambda m: float(m.actuator[index])


SERIES: Final[Mapping[str, tuple[tuple[str, Extractor], ...]]] = {
    "LOCAL_POSITION_NED": (
        ("altitude/estimated_m", lambda m: -float(m.z)),
        ("speed/descent_m_s", lambda m: float(m.vz)),
        ("speed/horizontal_m_s", lambda m: math.hypot(m.vx, m.vy)),
        ("speed/total_m_s", lambda m: math.sqrt(m.vx * m.vx + m.vy * m.vy + m.vz * m.vz)),
    ),
    "ATTITUDE": (
        ("attitude/roll_deg", lambda m: math.degrees(m.roll)),
        ("attitude/yaw_deg", lambda m: math.degrees(m.yaw)),
        ("attitude/rate_p_deg_s", lambda m: math.degrees(m.rollspeed)),
        ("attitude/rate_q_deg_s", lambda m: math.degrees(m.pitchspeed)),
        ("attitude/rate_r_deg_s", lambda m: math.degrees(m.yawspeed)),
    ),
    "ACTUATOR_OUTPUT_STATUS": (
        ("throttle/command", _actuator(Channel.THROTTLE)),
        ("throttle/engines_lit", _actuator(Channel.ENGINES)),
        ("gimbal/pitch", _actuator(Channel.GIMBAL_PITCH)),
        ("gimbal/yaw", _actuator(Channel.GIMBAL_YAW)),
        *((f"fins/fin_{i + 1}", _actuator(c)) for i, c in enumerate(p.FIN_CHANNELS)),
        *((f"cold_gas/{c.name.removeprefix('COLD_GAS_').lower()}", _actuator(c)) for c in p.COLD_GAS_CHANNELS),
    ),
    "ESTIMATOR_STATUS": (
        ("estimator/vel_ratio", lambda m: float(m.vel_ratio)),
        ("estimator/pos_horiz_ratio", lambda m: float(m.pos_horiz_ratio)),
        ("estimator/pos_vert_ratio", lambda m: float(m.pos_vert_ratio)),
        ("estimator/hagl_ratio", lambda m: float(m.hagl_ratio)),
        ("estimator/pos_horiz_accuracy_m", lambda m: float(m.pos_horiz_accuracy)),
    ),
    "SYS_STATUS": (("loop/load_permille", lambda m: float(m.load)),),
    "VFR_HUD": (("speed/airspeed_m_s", lambda m: float(m.airspeed)),),
}

# NAMED_VALUE_FLOAT name -> entity path (every name of booster.protocol.NAMED_VALUES has a place).
NAMED_SERIES: Final[Mapping[str, str]] = {
    "mach": "mach/estimated",
    "qbar_pa": "qbar/estimated_pa",
    "prop_kg": "propellant/estimated_kg",
    "pitch_deg": "pitch/actual_deg",
    "pitch_sp": "pitch/setpoint_deg",
    "point_err": "pitch/pointing_error_deg",
    "unalloc_my": "allocation/unallocated_my_n_m",
    "thrust_n": "throttle/thrust_n",
    "alloc_ms": "loop/alloc_ms",
    "exec_ms": "loop/exec_ms",
    "miss_m": "guidance/predicted_miss_m",
    "inno_gps": "estimator/innovation_gps",
    "inno_radar": "estimator/innovation_radar",
    "inno_mag": "estimator/innovation_mag",
    "wind_n": "wind/estimate_north_m_s",
    "wind_e": "wind/estimate_east_m_s",
    "push_n": "sideways/push_north_m_s2",
    "push_e": "sideways/push_east_m_s2",
    "lean_n": "sideways/lean_north_m_s2",
    "lean_e": "sideways/lean_east_m_s2",
}
assert set(NAMED_SERIES) == set(p.NAMED_VALUES), "every named value the FSW streams has a series"


def series_of(message: MavMessage) -> list[tuple[str, float]]:
    """The plotted values a message carries (empty for messages that are not plotted)."""
    kind = message.get_type()
    if kind == "NAMED_VALUE_FLOAT":
        name = _text(message.name).split("\0", 1)[0]
        path = NAMED_SERIES.get(name, f"other/{name}")
        return [(path, float(message.value))]
    table = SERIES.get(kind)
    if table is None:
        return []
    return [(path, extract(message)) for path, extract in table]
