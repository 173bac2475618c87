"""GroundLink driven over an in-memory pipe by a pymavlink "GCS" that sends and parses real MAVLink 2 bytes.

The tests assert on what went out on the wire (F Prime style) and on what reached the fake application.
"""

from __future__ import annotations

import dataclasses
import math
from collections import Counter
from typing import Any

import pytest

from booster import protocol as p
from booster.link import ETHERNET_UDP_PAYLOAD_BYTES, MavEndpoint, MavMessage, MemoryTransport, mavlink
from booster.protocol import FlightMode
from fsw.ground_link import CommandResult, GroundLink, Telemetry
from fsw.params import PARAMS, ParamStore

ACCEPTED = mavlink.MAV_RESULT_ACCEPTED
DENIED = mavlink.MAV_RESULT_DENIED
UNSUPPORTED = mavlink.MAV_RESULT_UNSUPPORTED
TARGET = (28.5, -80.5, 3.0)  # lat, lon, alt of the fake application's initial landing target


def snapshot(**changes: Any) -> Telemetry:
    base = Telemetry(
        time_boot_ms=1234,
        time_usec=1_234_000,
        mode=FlightMode.STANDBY,
        armed=False,
        pos_ned_m=(10.0, -20.0, -30_000.0),
        vel_ned_m_s=(1.5, -2.5, 40.0),
        q_wxyz=(1.0, 0.0, 0.0, 0.0),
        omega_b_rad_s=(0.01, 0.02, 0.03),
        lat_deg=28.5001,
        lon_deg=-80.4999,
        alt_m=30_000.0,
        airspeed_m_s=41.0,
        throttle=0.7,
        landed=False,
        estimator_flags=mavlink.ESTIMATOR_ATTITUDE | mavlink.ESTIMATOR_VELOCITY_HORIZ,
        vel_ratio=0.1,
        pos_horiz_ratio=0.2,
        pos_vert_ratio=0.3,
        hagl_ratio=0.4,
        pos_horiz_accuracy_m=1.5,
        pos_vert_accuracy_m=2.5,
        actuators=tuple(float(i) / 16.0 for i in range(16)),
        load_permille=420,
        named_values=(("mach", 2.5), ("qbar_pa", 12_000.0), ("prop_kg", 30_000.0)),
    )
    return dataclasses.replace(base, **changes)


class FakeCommands:
    """Records every call; results are set per method by the test."""

    def __init__(self) -> None:
        self.calls: list[tuple[Any, ...]] = []
        self.results: dict[str, CommandResult] = {}
        self.target_result: tuple[bool, str] = (True, "")
        self.current_target = TARGET

    def _answer(self, name: str, *args: Any) -> CommandResult:
        self.calls.append((name, *args))
        return self.results.get(name, CommandResult(ACCEPTED, ""))

    def arm(self, arm: bool, force: bool) -> CommandResult:
        return self._answer("arm", arm, force)

    def set_mode(self, mode: FlightMode) -> CommandResult:
        return self._answer("set_mode", mode)

    def mission_start(self) -> CommandResult:
        return self._answer("mission_start")

    def safe(self) -> CommandResult:
        return self._answer("safe")

    def set_target(self, lat_deg: float, lon_deg: float, alt_m: float) -> tuple[bool, str]:
        self.calls.append(("set_target", lat_deg, lon_deg, alt_m))
        if self.target_result[0]:
            self.current_target = (lat_deg, lon_deg, alt_m)
        return self.target_result

    def target(self) -> tuple[float, float, float]:
        return self.current_target


class Rig:
    """The vehicle's GroundLink on one end of a memory pipe, a GCS endpoint on the other."""

    def __init__(self) -> None:
        vehicle_side, gcs_side = MemoryTransport.pair()
        self.vehicle = MavEndpoint(vehicle_side, p.SYSID_VEHICLE, p.COMPID_AUTOPILOT)
        self.gcs = MavEndpoint(gcs_side, p.SYSID_GCS, p.COMPID_GCS)
        self.gcs_transport = gcs_side
        self.params = ParamStore()
        self.commands = FakeCommands()
        self.link = GroundLink(self.vehicle, self.params, self.commands)
        self.now = 0.0
        self.telemetry = snapshot()
        self.inbox: list[MavMessage] = []

    def send(self, message: MavMessage) -> None:
        self.gcs.send(message)

    def service(self, now: float | None = None, **kwargs: Any) -> list[MavMessage]:
        """Service once and return what the GCS received from that call."""
        if now is not None:
            self.now = now
        self.link.service(self.now, self.telemetry, **kwargs)
        return self.drain()

    def drain(self) -> list[MavMessage]:
        out: list[MavMessage] = []
        while True:
            before = self.gcs.counters.datagrams_in
            messages = self.gcs.recv(0.0)
            if self.gcs.counters.datagrams_in == before:
                break
            out.extend(messages)
        self.inbox.extend(out)
        return out

    def exchange(self, message: MavMessage) -> list[MavMessage]:
        """Send one message and service once; telemetry streams are switched off first by `quiet`."""
        self.send(message)
        return self.service()

    def quiet(self) -> None:
        """Service once so that every stream has just been sent: the next call at the same time sends none."""
        self.service(0.0)


def of(messages: list[MavMessage], kind: str) -> list[MavMessage]:
    return [m for m in messages if m.get_type() == kind]


def texts(messages: list[MavMessage]) -> list[str]:
    """STATUSTEXTs as the operator reads them: chunks (same non-zero id) joined."""
    out: list[str] = []
    pending: dict[int, str] = {}
    for m in of(messages, "STATUSTEXT"):
        if m.id == 0:
            out.append(m.text)
            continue
        pending[m.id] = pending.get(m.id, "") + m.text
        if len(m.text) < 50:
            out.append(pending.pop(m.id))
    assert not pending, "a chunked text never ended"
    return out


def command_long(command: int, *params: float, target: int = p.SYSID_VEHICLE) -> MavMessage:
    values = [*params, *([0.0] * (7 - len(params)))]
    return mavlink.MAVLink_command_long_message(target, p.COMPID_AUTOPILOT, command, 0, *values)


def command_int(command: int, *params: float, target: int = p.SYSID_VEHICLE) -> MavMessage:
    values = [*params, *([0.0] * (7 - len(params)))]
    return mavlink.MAVLink_command_int_message(
        target,
        p.COMPID_AUTOPILOT,
        mavlink.MAV_FRAME_GLOBAL_INT,
        command,
        0,
        0,
        *values[:4],
        int(values[4]),
        int(values[5]),
        values[6],
    )


def ack_of(rig: Rig, message: MavMessage) -> MavMessage:
    acks = of(rig.exchange(message), "COMMAND_ACK")
    assert len(acks) == 1
    return acks[0]


@pytest.fixture
def rig() -> Rig:
    r = Rig()
    r.quiet()
    return r


# --- heartbeat and telemetry rates --------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("mode", "armed", "status"),
    [
        (FlightMode.STANDBY, False, mavlink.MAV_STATE_STANDBY),
        (FlightMode.COAST, True, mavlink.MAV_STATE_ACTIVE),
        (FlightMode.FLIP, True, mavlink.MAV_STATE_ACTIVE),
        (FlightMode.ENTRY_BURN, True, mavlink.MAV_STATE_ACTIVE),
        (FlightMode.AERO_DESCENT, True, mavlink.MAV_STATE_ACTIVE),
        (FlightMode.LANDING_BURN, True, mavlink.MAV_STATE_ACTIVE),
        (FlightMode.LANDED, False, mavlink.MAV_STATE_STANDBY),
        (FlightMode.SAFED, False, mavlink.MAV_STATE_STANDBY),
        (FlightMode.ABORT, True, mavlink.MAV_STATE_EMERGENCY),
    ],
)
def test_heartbeat_content(mode: FlightMode, armed: bool, status: int) -> None:
    rig = Rig()
    rig.telemetry = snapshot(mode=mode, armed=armed)
    (beat,) = of(rig.service(0.0), "HEARTBEAT")
    assert beat.get_srcSystem() == p.SYSID_VEHICLE
    assert beat.get_srcComponent() == p.COMPID_AUTOPILOT
    assert beat.type == mavlink.MAV_TYPE_ROCKET
    assert beat.autopilot == mavlink.MAV_AUTOPILOT_GENERIC
    expected_base = mavlink.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | (128 if armed else 0)
    assert beat.base_mode == expected_base
    assert beat.custom_mode == int(mode)
    assert beat.system_status == status


def test_heartbeat_at_1_hz() -> None:
    rig = Rig()
    for now in (0.0, 0.5, 1.0, 2.0):
        rig.service(now)
    assert len(of(rig.inbox, "HEARTBEAT")) == 3


def run_for(rig: Rig, start: float, seconds: float, rate_hz: float = 100.0) -> list[MavMessage]:
    """Service at `rate_hz` over [start, start + seconds) and return everything received."""
    out: list[MavMessage] = []
    for i in range(round(seconds * rate_hz)):
        out.extend(rig.service(start + i / rate_hz))
    return out


def test_default_rates_over_one_second() -> None:
    rig = Rig()
    got = run_for(rig, 0.0, 1.0)
    counts = Counter(m.get_type() for m in got)
    for name, rate in p.TELEMETRY_RATES_HZ.items():
        if name == "NAMED_VALUE_FLOAT":
            continue
        assert abs(counts[name] - rate) <= 1, (name, counts[name], rate)
    per_name = Counter(m.name for m in of(got, "NAMED_VALUE_FLOAT"))
    assert set(per_name) == {name for name, _ in rig.telemetry.named_values}
    for name, count in per_name.items():
        assert abs(count - p.TELEMETRY_RATES_HZ["NAMED_VALUE_FLOAT"]) <= 1, name


def test_a_stream_with_a_phase_starts_at_it_and_keeps_its_rate() -> None:
    """The executive spreads the streams' bursts over the frames; each keeps its cadence from its slot."""
    rig = Rig()
    rig.link = GroundLink(rig.vehicle, rig.params, rig.commands, phase_s={"ATTITUDE": 0.03, "HEARTBEAT": 0.5})
    sent_at: dict[str, list[float]] = {"ATTITUDE": [], "HEARTBEAT": [], "LOCAL_POSITION_NED": []}
    for i in range(200):
        now = i / 100.0
        for message in rig.service(now):
            if message.get_type() in sent_at:
                sent_at[message.get_type()].append(now)
    assert sent_at["ATTITUDE"] == pytest.approx([0.03 + 0.1 * k for k in range(20)])
    assert sent_at["HEARTBEAT"] == pytest.approx([0.5, 1.5])
    assert sent_at["LOCAL_POSITION_NED"] == pytest.approx([0.1 * k for k in range(20)])  # no phase: at once


def test_a_phase_for_a_stream_the_link_does_not_send_is_an_error() -> None:
    rig = Rig()
    with pytest.raises(ValueError, match="ATTITUDE_TARGET"):
        GroundLink(rig.vehicle, rig.params, rig.commands, phase_s={"ATTITUDE_TARGET": 0.01})


def test_a_cycles_telemetry_shares_datagrams_within_an_ethernet_frame() -> None:
    """Every stream is due at the first service: one burst of packets, back to back in as few datagrams as fit
    1472 bytes (no IP fragmentation on a LAN), each one whole for pymavlink's own byte parser, in order."""
    rig = Rig()
    names = [f"value_{i:02d}" for i in range(60)]  # enough named values to need several datagrams
    rig.telemetry = snapshot(named_values=tuple((name, float(i)) for i, name in enumerate(names)))
    rig.link.service(0.0, rig.telemetry)
    datagrams = []
    while (data := rig.gcs_transport.recv(0.0)) is not None:
        datagrams.append(data)
    parser = mavlink.MAVLink(None)
    parsed = []
    for data in datagrams:
        assert len(data) <= ETHERNET_UDP_PAYLOAD_BYTES
        batch = parser.parse_buffer(data) or []
        assert parser.buf_len() == 0, "a datagram ended inside a packet"
        parsed.extend(batch)
    assert all(m.get_type() != "BAD_DATA" for m in parsed)
    # Greedy filling: each datagram but the last was too full for the next packet.
    longest = max(len(m.get_msgbuf()) for m in parsed)
    for data in datagrams[:-1]:
        assert len(data) > ETHERNET_UDP_PAYLOAD_BYTES - longest
    assert len(datagrams) >= 2
    assert len(parsed) == rig.link.stats.messages_sent == len(p.TELEMETRY_RATES_HZ) - 1 + len(names)
    assert [m.name for m in of(parsed, "NAMED_VALUE_FLOAT")] == names
    # The next cycle has nothing due: nothing is sent.
    rig.link.service(0.001, rig.telemetry)
    assert rig.gcs_transport.recv(0.0) is None


def test_set_message_interval_changes_disables_and_restores() -> None:
    rig = Rig()
    rig.service(0.0)
    attitude = mavlink.MAVLINK_MSG_ID_ATTITUDE
    rig.send(command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 20_000))  # 50 Hz
    got = run_for(rig, 0.01, 1.0)
    assert of(got, "COMMAND_ACK")[0].result == ACCEPTED
    assert abs(len(of(got, "ATTITUDE")) - 50) <= 1
    assert abs(len(of(got, "ATTITUDE_QUATERNION")) - 10) <= 1  # the others keep their rate

    rig.send(command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, -1))
    got = run_for(rig, 1.01, 1.0)
    assert of(got, "COMMAND_ACK")[0].result == ACCEPTED
    assert of(got, "ATTITUDE") == []

    rig.send(command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, attitude, 0))
    got = run_for(rig, 2.01, 1.0)
    assert abs(len(of(got, "ATTITUDE")) - p.TELEMETRY_RATES_HZ["ATTITUDE"]) <= 1


@pytest.mark.parametrize(
    "message_id",
    [
        mavlink.MAVLINK_MSG_ID_HIL_SENSOR,  # a real message the vehicle does not stream
        9999,  # not a message at all
        mavlink.MAVLINK_MSG_ID_HEARTBEAT,  # streamed, but its rate is fixed
        2.5,  # not an id
    ],
)
def test_set_message_interval_unknown_id_denied(rig: Rig, message_id: float) -> None:
    ack = ack_of(rig, command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, message_id, 100_000))
    assert ack.result == DENIED
    assert len(of(run_for(rig, 0.01, 2.0), "HEARTBEAT")) == 2  # the heartbeat is untouched


def test_message_interval_can_be_read_back(rig: Rig) -> None:
    rig.exchange(command_long(mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD, 125_000))
    got = rig.exchange(
        command_long(
            mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_MESSAGE_INTERVAL, mavlink.MAVLINK_MSG_ID_VFR_HUD
        )
    )
    (interval,) = of(got, "MESSAGE_INTERVAL")
    assert (interval.message_id, interval.interval_us) == (mavlink.MAVLINK_MSG_ID_VFR_HUD, 125_000)


def test_telemetry_content() -> None:
    rig = Rig()
    got = rig.service(0.0)
    t = rig.telemetry
    (status,) = of(got, "SYS_STATUS")
    assert status.load == 420
    (local,) = of(got, "LOCAL_POSITION_NED")
    assert (local.x, local.y, local.z) == pytest.approx(t.pos_ned_m)
    assert (local.vx, local.vy, local.vz) == pytest.approx(t.vel_ned_m_s)
    (glob,) = of(got, "GLOBAL_POSITION_INT")
    assert glob.lat == round(28.5001e7) and glob.lon == round(-80.4999e7)
    assert glob.alt == 30_000_000 and glob.relative_alt == 30_000_000
    assert (glob.vx, glob.vy, glob.vz) == (150, -250, 4000)
    assert glob.hdg == 0
    (hud,) = of(got, "VFR_HUD")
    assert hud.throttle == 70 and hud.climb == pytest.approx(-40.0)
    assert hud.groundspeed == pytest.approx(math.hypot(1.5, 2.5))
    (ext,) = of(got, "EXTENDED_SYS_STATE")
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_IN_AIR
    (est,) = of(got, "ESTIMATOR_STATUS")
    assert est.flags == t.estimator_flags and est.hagl_ratio == pytest.approx(0.4)
    assert est.pos_vert_accuracy == pytest.approx(2.5)
    (act,) = of(got, "ACTUATOR_OUTPUT_STATUS")
    assert act.active == 0xFFFF
    assert act.actuator[:16] == pytest.approx(t.actuators) and act.actuator[16:] == [0.0] * 16
    (quat,) = of(got, "ATTITUDE_QUATERNION")
    assert (quat.q1, quat.q2, quat.q3, quat.q4) == (1.0, 0.0, 0.0, 0.0)
    (mode,) = of(got, "CURRENT_MODE")
    assert (mode.standard_mode, mode.custom_mode, mode.intended_custom_mode) == (0, 0, 0)
    rig.telemetry = snapshot(landed=True)
    (ext,) = of(rig.service(1.0), "EXTENDED_SYS_STATE")
    assert ext.landed_state == mavlink.MAV_LANDED_STATE_ON_GROUND


def quaternion_zyx(roll: float, pitch: float, yaw: float) -> tuple[float, float, float, float]:
    cr, sr = math.cos(roll / 2), math.sin(roll / 2)
    cp, sp = math.cos(pitch / 2), math.sin(pitch / 2)
    cy, sy = math.cos(yaw / 2), math.sin(yaw / 2)
    return (
        cr * cp * cy + sr * sp * sy,
        sr * cp * cy - cr * sp * sy,
        cr * sp * cy + sr * cp * sy,
        cr * cp * sy - sr * sp * cy,
    )


def test_attitude_euler_from_quaternion() -> None:
    rig = Rig()
    roll, pitch, yaw = math.radians(10.0), math.radians(20.0), math.radians(-150.0)
    rig.telemetry = snapshot(q_wxyz=quaternion_zyx(roll, pitch, yaw))
    got = rig.service(0.0)
    (att,) = of(got, "ATTITUDE")
    assert (att.roll, att.pitch, att.yaw) == pytest.approx((roll, pitch, yaw), abs=1e-6)
    assert (att.rollspeed, att.pitchspeed, att.yawspeed) == pytest.approx((0.01, 0.02, 0.03))
    assert of(got, "GLOBAL_POSITION_INT")[0].hdg == 21_000
    assert of(got, "VFR_HUD")[0].heading == 210


def test_attitude_vertical_booster_is_finite() -> None:
    # Nose straight up (gimbal lock), from a quaternion that is not quite unit: pitch is 90 deg, no NaN.
    rig = Rig()
    h = math.sqrt(0.5) * (1.0 + 1e-9)
    rig.telemetry = snapshot(q_wxyz=(h, 0.0, h, 0.0))
    (att,) = of(rig.service(0.0), "ATTITUDE")
    assert att.pitch == pytest.approx(math.pi / 2)
    assert math.isfinite(att.roll) and math.isfinite(att.yaw)


def test_global_position_speeds_clamped_to_int16() -> None:
    rig = Rig()
    rig.telemetry = snapshot(vel_ned_m_s=(2000.0, -2000.0, math.inf))
    (glob,) = of(rig.service(0.0), "GLOBAL_POSITION_INT")
    assert (glob.vx, glob.vy, glob.vz) == (32_767, -32_768, 32_767)


def test_diverged_estimate_does_not_break_the_link() -> None:
    rig = Rig()
    nan = math.nan
    rig.telemetry = snapshot(
        pos_ned_m=(nan, nan, nan),
        vel_ned_m_s=(nan, nan, nan),
        q_wxyz=(nan, nan, nan, nan),
        lat_deg=nan,
        lon_deg=nan,
        alt_m=nan,
        throttle=nan,
    )
    got = rig.service(0.0)
    (glob,) = of(got, "GLOBAL_POSITION_INT")
    assert glob.hdg == 65_535  # unknown
    assert (glob.lat, glob.vx) == (0, 0)
    assert math.isnan(of(got, "ATTITUDE")[0].pitch)
    assert len(of(got, "HEARTBEAT")) == 1


def test_named_value_name_too_long_is_a_loud_error() -> None:
    rig = Rig()
    rig.telemetry = snapshot(named_values=(("much_too_long", 1.0),))
    with pytest.raises(ValueError, match="much_too_long"):
        rig.service(0.0)


# --- commands --------------------------------------------------------------------------------------------------
EVERY_COMMAND = [
    (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0,)),
    (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.0, 21196.0)),
    (mavlink.MAV_CMD_DO_SET_MODE, (1.0, float(FlightMode.COAST))),
    (mavlink.MAV_CMD_DO_SET_MODE, (1.0, 42.0)),
    (mavlink.MAV_CMD_MISSION_START, ()),
    (mavlink.MAV_CMD_DO_FLIGHTTERMINATION, (1.0,)),
    (mavlink.MAV_CMD_SET_MESSAGE_INTERVAL, (float(mavlink.MAVLINK_MSG_ID_ATTITUDE), 50_000.0)),
    (mavlink.MAV_CMD_REQUEST_MESSAGE, (float(mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES),)),
    (mavlink.MAV_CMD_REQUEST_MESSAGE, (float(mavlink.MAVLINK_MSG_ID_HIL_SENSOR),)),
    (mavlink.MAV_CMD_NAV_TAKEOFF, ()),
    (mavlink.MAV_CMD_PREFLIGHT_REBOOT_SHUTDOWN, (1.0,)),
    (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (math.nan,)),
    (mavlink.MAV_CMD_MISSION_START, (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, math.inf)),
]


@pytest.mark.parametrize("encode", [command_long, command_int], ids=["COMMAND_LONG", "COMMAND_INT"])
@pytest.mark.parametrize(("command", "params"), EVERY_COMMAND)
def test_every_command_answered_exactly_once(rig: Rig, encode: Any, command: int, params: tuple[float, ...]) -> None:
    got = rig.exchange(encode(command, *params))
    acks = of(got, "COMMAND_ACK")
    assert len(acks) == 1
    assert acks[0].command == command
    assert (acks[0].target_system, acks[0].target_component) == (p.SYSID_GCS, p.COMPID_GCS)
    assert rig.link.stats.commands == rig.link.stats.acks == 1


@pytest.mark.parametrize("encode", [command_long, command_int], ids=["COMMAND_LONG", "COMMAND_INT"])
def test_commands_forwarded(rig: Rig, encode: Any) -> None:
    sent = [
        (encode(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1), ("arm", True, False)),
        (encode(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 0), ("arm", False, False)),
        (encode(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, p.ARM_FORCE_MAGIC), ("arm", True, True)),
        (encode(mavlink.MAV_CMD_DO_SET_MODE, 1, int(FlightMode.SAFED)), ("set_mode", FlightMode.SAFED)),
        (encode(mavlink.MAV_CMD_MISSION_START), ("mission_start",)),
        (encode(mavlink.MAV_CMD_DO_FLIGHTTERMINATION, 1), ("safe",)),
    ]
    for message, call in sent:
        ack = ack_of(rig, message)
        assert ack.result == ACCEPTED
        assert rig.commands.calls[-1] == call
    assert len(rig.commands.calls) == len(sent)
    assert rig.link.stats.denied == 0


@pytest.mark.parametrize(
    ("command", "params", "why"),
    [
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (0.5,), "neither"),
        (mavlink.MAV_CMD_DO_SET_MODE, (1.0, 42.0), "no custom mode 42"),
        (mavlink.MAV_CMD_DO_SET_MODE, (1.0, 2.5), "no custom mode"),
        (mavlink.MAV_CMD_DO_SET_MODE, (0.0, float(FlightMode.COAST)), "custom modes"),
        (mavlink.MAV_CMD_DO_FLIGHTTERMINATION, (0.0,), "cannot be undone"),
        (mavlink.MAV_CMD_DO_SET_MODE, (1.0, math.nan), "non-finite"),
        (mavlink.MAV_CMD_COMPONENT_ARM_DISARM, (1.0, math.inf), "non-finite"),
    ],
)
def test_bad_arguments_denied_without_calling_the_application(
    rig: Rig, command: int, params: tuple[float, ...], why: str
) -> None:
    got = rig.exchange(command_long(command, *params))
    (ack,) = of(got, "COMMAND_ACK")
    assert ack.result == DENIED
    assert rig.commands.calls == []
    assert any(why in text for text in texts(got))


def test_unsupported_command(rig: Rig) -> None:
    ack = ack_of(rig, command_long(mavlink.MAV_CMD_NAV_TAKEOFF))
    assert (ack.command, ack.result) == (mavlink.MAV_CMD_NAV_TAKEOFF, UNSUPPORTED)
    assert rig.link.stats.denied == 1


def test_unsupported_command_with_nan_is_unsupported(rig: Rig) -> None:
    assert ack_of(rig, command_long(mavlink.MAV_CMD_NAV_TAKEOFF, math.nan)).result == UNSUPPORTED


def test_application_refusal_forwarded_with_statustext(rig: Rig) -> None:
    rig.commands.results["arm"] = CommandResult(mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "estimator not ready")
    got = rig.exchange(command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1))
    (ack,) = of(got, "COMMAND_ACK")
    assert ack.result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    (text,) = texts(got)
    assert "estimator not ready" in text
    assert {m.severity for m in of(got, "STATUSTEXT")} == {mavlink.MAV_SEVERITY_WARNING}
    assert rig.link.stats.denied == 1


def test_accepted_command_sends_no_statustext(rig: Rig) -> None:
    assert texts(rig.exchange(command_long(mavlink.MAV_CMD_MISSION_START))) == []


@pytest.mark.parametrize("target", [7, p.SYSID_GCS])
def test_messages_for_another_system_ignored(rig: Rig, target: int) -> None:
    got = rig.exchange(command_long(mavlink.MAV_CMD_COMPONENT_ARM_DISARM, 1, target=target))
    assert of(got, "COMMAND_ACK") == []
    assert rig.commands.calls == []


def test_broadcast_target_handled(rig: Rig) -> None:
    assert ack_of(rig, command_long(mavlink.MAV_CMD_MISSION_START, target=0)).result == ACCEPTED


def test_message_for_another_component_ignored(rig: Rig) -> None:
    message = mavlink.MAVLink_command_long_message(
        p.SYSID_VEHICLE, 154, mavlink.MAV_CMD_MISSION_START, 0, 0, 0, 0, 0, 0, 0, 0
    )
    assert of(rig.exchange(message), "COMMAND_ACK") == []


# --- modes ---------------------------------------------------------------------------------------------------
def test_available_modes_lists_every_mode(rig: Rig) -> None:
    got = rig.exchange(command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES, 0))
    assert got[0].get_type() == "COMMAND_ACK" and got[0].result == ACCEPTED  # the ack comes first
    modes = of(got, "AVAILABLE_MODES")
    assert len(modes) == len(FlightMode) == 9
    assert [m.mode_index for m in modes] == list(range(1, 10))
    assert {m.mode_name: m.custom_mode for m in modes} == {mode.name: int(mode) for mode in FlightMode}
    assert all(m.number_modes == 9 and m.standard_mode == 0 and m.properties == 0 for m in modes)


def test_available_modes_by_index(rig: Rig) -> None:
    got = rig.exchange(command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES, 4))
    (mode,) = of(got, "AVAILABLE_MODES")
    assert (mode.mode_index, mode.mode_name) == (4, "ENTRY_BURN")
    ack = ack_of(rig, command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AVAILABLE_MODES, 10))
    assert ack.result == DENIED


@pytest.mark.parametrize("kind", ["CURRENT_MODE", "HEARTBEAT", "GLOBAL_POSITION_INT"])
def test_request_message_sends_it_now(rig: Rig, kind: str) -> None:
    rig.telemetry = snapshot(mode=FlightMode.FLIP)
    got = rig.exchange(command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, getattr(mavlink, f"MAVLINK_MSG_ID_{kind}")))
    assert of(got, "COMMAND_ACK")[0].result == ACCEPTED
    (message,) = of(got, kind)
    if kind != "GLOBAL_POSITION_INT":
        assert message.custom_mode == int(FlightMode.FLIP)


def test_request_message_unsupported_denied(rig: Rig) -> None:
    ack = ack_of(rig, command_long(mavlink.MAV_CMD_REQUEST_MESSAGE, mavlink.MAVLINK_MSG_ID_AUTOPILOT_VERSION))
    assert ack.result == DENIED


def test_announce_mode_sends_current_mode_at_once(rig: Rig) -> None:
    rig.link.announce_mode(FlightMode.ENTRY_BURN, "altitude 61.9 km")
    got = rig.drain()  # no service call: it went out right away
    (mode,) = of(got, "CURRENT_MODE")
    assert (mode.custom_mode, mode.intended_custom_mode) == (int(FlightMode.ENTRY_BURN),) * 2
    (text,) = of(got, "STATUSTEXT")
    assert text.text == "ENTRY_BURN: altitude 61.9 km"
    assert text.severity == mavlink.MAV_SEVERITY_NOTICE
    rig.link.announce_mode(FlightMode.ABORT, "tilt 75 deg")
    assert of(rig.drain(), "STATUSTEXT")[0].severity == mavlink.MAV_SEVERITY_CRITICAL


def test_long_statustext_goes_out_in_chunks(rig: Rig) -> None:
    for length in (50, 51, 100, 130):
        text = "".join(chr(ord("a") + i % 26) for i in range(length))
        rig.link.statustext(text, mavlink.MAV_SEVERITY_INFO)
        chunks = of(rig.drain(), "STATUSTEXT")
        if length <= 50:
            assert [(c.id, c.text) for c in chunks] == [(0, text)]
            continue
        assert len({c.id for c in chunks}) == 1 and chunks[0].id != 0
        assert [c.chunk_seq for c in chunks] == list(range(len(chunks)))
        assert len(chunks[-1].text) < 50  # the receiver knows the text ended
        assert "".join(c.text for c in chunks) == text


# --- parameters -------------------------------------------------------------------------------------------------
def param_set(name: str, value: float) -> MavMessage:
    return mavlink.MAVLink_param_set_message(
        p.SYSID_VEHICLE, p.COMPID_AUTOPILOT, name.encode(), value, mavlink.MAV_PARAM_TYPE_REAL32
    )


def param_read(name: str = "", index: int = -1) -> MavMessage:
    return mavlink.MAVLink_param_request_read_message(p.SYSID_VEHICLE, p.COMPID_AUTOPILOT, name.encode(), index)


def test_param_list_returns_every_parameter(rig: Rig) -> None:
    got = of(rig.exchange(mavlink.MAVLink_param_request_list_message(p.SYSID_VEHICLE, 0)), "PARAM_VALUE")
    names = list(PARAMS)
    assert len(got) == len(names)
    assert sorted(v.param_index for v in got) == list(range(len(names)))
    for value in got:
        assert value.param_count == len(names)
        assert value.param_id == names[value.param_index]
        assert value.param_type == mavlink.MAV_PARAM_TYPE_REAL32
        assert value.param_value == pytest.approx(rig.params[value.param_id], rel=1e-6)


def test_param_read_by_name_and_by_index(rig: Rig) -> None:
    (by_name,) = of(rig.exchange(param_read("ATT_KP")), "PARAM_VALUE")
    assert by_name.param_id == "ATT_KP" and by_name.param_index == list(PARAMS).index("ATT_KP")
    (by_index,) = of(rig.exchange(param_read(index=3)), "PARAM_VALUE")
    assert by_index.param_id == list(PARAMS)[3]


@pytest.mark.parametrize(("name", "index"), [("NO_SUCH_PARAM", -1), ("", len(PARAMS))])
def test_param_read_unknown_gets_a_text_only(rig: Rig, name: str, index: int) -> None:
    got = rig.exchange(param_read(name, index))
    assert of(got, "PARAM_VALUE") == []
    assert len(texts(got)) == 1


def test_param_set_echoes_new_value(rig: Rig) -> None:
    (echo,) = of(rig.exchange(param_set("ATT_KP", 2.5)), "PARAM_VALUE")
    assert (echo.param_id, echo.param_value) == ("ATT_KP", 2.5)
    assert rig.params["ATT_KP"] == 2.5
    assert rig.link.stats.param_sets == 1 and rig.link.stats.param_rejected == 0


@pytest.mark.parametrize("value", [math.nan, math.inf, 21.0, -1.0])
def test_param_set_refused_echoes_old_value(rig: Rig, value: float) -> None:
    old = rig.params["ATT_KP"]
    got = rig.exchange(param_set("ATT_KP", value))
    (echo,) = of(got, "PARAM_VALUE")
    assert echo.param_id == "ATT_KP" and echo.param_value == pytest.approx(old)
    assert rig.params["ATT_KP"] == old
    (text,) = texts(got)
    assert "ATT_KP" in text
    assert rig.link.stats.param_rejected == 1 and rig.link.stats.param_sets == 0


def test_param_set_unknown_name_refused(rig: Rig) -> None:
    got = rig.exchange(param_set("NO_SUCH_PARAM", 1.0))
    assert of(got, "PARAM_VALUE") == []
    assert any("NO_SUCH_PARAM" in text for text in texts(got))
    assert rig.link.stats.param_rejected == 1


# --- mission ---------------------------------------------------------------------------------------------------
def mission_count(count: int, mission_type: int = 0) -> MavMessage:
    return mavlink.MAVLink_mission_count_message(p.SYSID_VEHICLE, p.COMPID_AUTOPILOT, count, mission_type)


def mission_item(
    seq: int,
    command: int = p.MAV_CMD_NAV_LAND,
    lat: float = 28.6,
    lon: float = -80.6,
    alt: float = 5.0,
    frame: int = mavlink.MAV_FRAME_GLOBAL_INT,
) -> MavMessage:
    return mavlink.MAVLink_mission_item_int_message(
        p.SYSID_VEHICLE, p.COMPID_AUTOPILOT, seq, frame, command, 0, 1, 0, 0, 0, 0,
        round(lat * 1e7), round(lon * 1e7), alt, 0,
    )  # fmt: skip


def requests(messages: list[MavMessage]) -> list[int]:
    return [m.seq for m in of(messages, "MISSION_REQUEST_INT")]


def mission_acks(messages: list[MavMessage]) -> list[int]:
    return [m.type for m in of(messages, "MISSION_ACK")]


def upload(rig: Rig, items: list[MavMessage]) -> list[MavMessage]:
    """The GCS side of an upload: answer each request with the item it asks for."""
    got = rig.exchange(mission_count(len(items)))
    everything = list(got)
    while requests(got):
        got = rig.exchange(items[requests(got)[-1]])
        everything.extend(got)
    return everything


def test_mission_upload_sets_the_target(rig: Rig) -> None:
    got = upload(rig, [mission_item(0, lat=28.61, lon=-80.62, alt=4.5)])
    assert requests(got) == [0]
    assert mission_acks(got) == [mavlink.MAV_MISSION_ACCEPTED]
    (call,) = rig.commands.calls
    assert call[0] == "set_target"
    assert call[1:] == pytest.approx((28.61, -80.62, 4.5), abs=1e-7)
    assert rig.link.stats.missions_accepted == 1
    ack = of(got, "MISSION_ACK")[0]
    assert (ack.target_system, ack.target_component) == (p.SYSID_GCS, p.COMPID_GCS)


def test_mission_upload_with_extra_items(rig: Rig) -> None:
    items = [
        mission_item(0, command=mavlink.MAV_CMD_NAV_WAYPOINT),
        mission_item(1, frame=mavlink.MAV_FRAME_GLOBAL_RELATIVE_ALT_INT, alt=7.0),
        mission_item(2, command=mavlink.MAV_CMD_NAV_WAYPOINT),
    ]
    got = upload(rig, items)
    assert requests(got) == [0, 1, 2]
    assert mission_acks(got) == [mavlink.MAV_MISSION_ACCEPTED]
    assert rig.commands.calls[0][3] == pytest.approx(7.0)
    assert any("ignored" in text for text in texts(got))


def test_mission_bad_sequence_abandons_upload(rig: Rig) -> None:
    assert requests(rig.exchange(mission_count(2))) == [0]
    got = rig.exchange(mission_item(1))
    assert mission_acks(got) == [mavlink.MAV_MISSION_INVALID_SEQUENCE]
    got = rig.exchange(mission_item(0))  # too late: the upload is gone
    assert requests(got) == [] and mission_acks(got) == []
    assert of(rig.service(5.0), "MISSION_REQUEST_INT") == []  # and it is not retried
    assert rig.commands.calls == []
    assert rig.link.stats.missions_rejected == 1


def test_mission_duplicate_item_is_harmless(rig: Rig) -> None:
    rig.exchange(mission_count(2))
    assert requests(rig.exchange(mission_item(0, command=mavlink.MAV_CMD_NAV_WAYPOINT))) == [1]
    got = rig.exchange(mission_item(0, command=mavlink.MAV_CMD_NAV_WAYPOINT))  # crossed our request
    assert mission_acks(got) == [] and requests(got) == []
    assert mission_acks(rig.exchange(mission_item(1))) == [mavlink.MAV_MISSION_ACCEPTED]


def test_mission_lost_ack_is_repeated(rig: Rig) -> None:
    upload(rig, [mission_item(0)])
    got = rig.exchange(mission_item(0))  # the GCS did not hear our ACK and resends its last item
    assert mission_acks(got) == [mavlink.MAV_MISSION_ACCEPTED]
    assert len(rig.commands.calls) == 1  # the target was not set twice


@pytest.mark.parametrize(
    ("items", "result"),
    [
        ([mission_item(0, command=mavlink.MAV_CMD_NAV_WAYPOINT)], mavlink.MAV_MISSION_INVALID),
        ([mission_item(0), mission_item(1)], mavlink.MAV_MISSION_INVALID),
        ([mission_item(0, frame=mavlink.MAV_FRAME_LOCAL_NED)], mavlink.MAV_MISSION_UNSUPPORTED_FRAME),
        ([mission_item(0, alt=math.nan)], mavlink.MAV_MISSION_INVALID_PARAM7),
        ([mission_item(0, alt=math.inf)], mavlink.MAV_MISSION_INVALID_PARAM7),
        ([mission_item(0, lat=91.0)], mavlink.MAV_MISSION_INVALID_PARAM5_X),
        ([mission_item(0, lon=-181.0)], mavlink.MAV_MISSION_INVALID_PARAM6_Y),
    ],
    ids=["no-land", "two-lands", "frame", "nan-alt", "inf-alt", "lat", "lon"],
)
def test_mission_without_a_usable_land_item_refused(rig: Rig, items: list[MavMessage], result: int) -> None:
    got = upload(rig, items)
    assert mission_acks(got) == [result]
    assert rig.commands.calls == []
    assert len(texts(got)) == 1
    assert rig.link.stats.missions_rejected == 1


@pytest.mark.parametrize(("count", "result"), [(0, mavlink.MAV_MISSION_INVALID), (17, mavlink.MAV_MISSION_NO_SPACE)])
def test_mission_count_out_of_range(rig: Rig, count: int, result: int) -> None:
    got = rig.exchange(mission_count(count))
    assert mission_acks(got) == [result]
    assert requests(got) == []


def test_mission_count_at_the_limit_accepted(rig: Rig) -> None:
    assert requests(rig.exchange(mission_count(p.MISSION_MAX_ITEMS))) == [0]


@pytest.mark.parametrize(
    "message",
    [
        mission_count(1, mission_type=mavlink.MAV_MISSION_TYPE_FENCE),
        mavlink.MAVLink_mission_request_list_message(p.SYSID_VEHICLE, 0, mavlink.MAV_MISSION_TYPE_RALLY),
    ],
)
def test_fence_and_rally_unsupported(rig: Rig, message: MavMessage) -> None:
    got = rig.exchange(message)
    (ack,) = of(got, "MISSION_ACK")
    assert ack.type == mavlink.MAV_MISSION_UNSUPPORTED
    assert ack.mission_type == message.mission_type
    assert requests(got) == [] and of(got, "MISSION_COUNT") == []


def test_mission_denied_by_the_application(rig: Rig) -> None:
    rig.commands.target_result = (False, "target beyond the glide range")
    got = upload(rig, [mission_item(0)])
    assert mission_acks(got) == [mavlink.MAV_MISSION_DENIED]
    assert any("glide range" in text for text in texts(got))
    assert rig.link.stats.missions_rejected == 1 and rig.link.stats.missions_accepted == 0


def test_mission_item_requested_again_after_silence(rig: Rig) -> None:
    assert requests(rig.exchange(mission_count(1))) == [0]
    assert requests(rig.service(0.4)) == []
    assert requests(rig.service(0.5)) == [0]
    assert requests(rig.service(0.9)) == []
    assert requests(rig.service(1.0)) == [0]
    assert mission_acks(rig.exchange(mission_item(0))) == [mavlink.MAV_MISSION_ACCEPTED]


def test_mission_upload_gives_up_after_five_tries(rig: Rig) -> None:
    rig.exchange(mission_count(1))
    sent = 1
    now = 0.0
    while True:
        now += 0.5
        got = rig.service(now)
        if mission_acks(got):
            break
        sent += len(requests(got))
        assert now < 10.0
    assert sent == p.MISSION_MAX_TRIES
    assert mission_acks(got) == [mavlink.MAV_MISSION_ERROR]
    assert rig.link.stats.missions_rejected == 1
    got = rig.exchange(mission_item(0))
    assert mission_acks(got) == [] and rig.commands.calls == []


def test_mission_download_returns_the_current_target(rig: Rig) -> None:
    upload(rig, [mission_item(0, lat=28.7, lon=-80.7, alt=2.0)])
    (count,) = of(rig.exchange(mavlink.MAVLink_mission_request_list_message(p.SYSID_VEHICLE, 0, 0)), "MISSION_COUNT")
    assert count.count == 1 and (count.target_system, count.target_component) == (p.SYSID_GCS, p.COMPID_GCS)
    got = rig.exchange(mavlink.MAVLink_mission_request_int_message(p.SYSID_VEHICLE, 0, 0, 0))
    (item,) = of(got, "MISSION_ITEM_INT")
    assert (item.seq, item.command, item.frame) == (0, p.MAV_CMD_NAV_LAND, mavlink.MAV_FRAME_GLOBAL_INT)
    assert (item.x, item.y, item.z) == (287_000_000, -807_000_000, pytest.approx(2.0))


def test_mission_download_without_upload_shows_the_initial_target(rig: Rig) -> None:
    got = rig.exchange(mavlink.MAVLink_mission_request_int_message(p.SYSID_VEHICLE, 0, 0, 0))
    (item,) = of(got, "MISSION_ITEM_INT")
    assert (item.x, item.y, item.z) == (285_000_000, -805_000_000, pytest.approx(3.0))


def test_mission_clear_all_accepted_target_kept(rig: Rig) -> None:
    got = rig.exchange(mavlink.MAVLink_mission_clear_all_message(p.SYSID_VEHICLE, 0, 0))
    assert mission_acks(got) == [mavlink.MAV_MISSION_ACCEPTED]
    assert rig.commands.calls == [] and rig.commands.target() == TARGET


# --- link health -------------------------------------------------------------------------------------------------
def test_malformed_datagrams_counted_and_servicing_continues(rig: Rig) -> None:
    good = rig.gcs.pack(command_long(mavlink.MAV_CMD_MISSION_START))
    corrupted = bytearray(good)
    corrupted[-1] ^= 0xFF
    for junk in (b"\x00\x01 not mavlink at all", good[: len(good) // 2], bytes(corrupted)):
        rig.gcs_transport.send(junk)
    got = rig.exchange(command_long(mavlink.MAV_CMD_MISSION_START))
    assert rig.vehicle.counters.malformed_datagrams == 3
    assert len(of(got, "COMMAND_ACK")) == 1 and rig.commands.calls == [("mission_start",)]
    (status,) = of(rig.service(1.0), "SYS_STATUS")
    assert status.errors_comm == 3


def gcs_heartbeat() -> MavMessage:
    return mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, mavlink.MAV_AUTOPILOT_INVALID, 0, 0, 0, 3)


def test_gcs_connected_follows_heartbeats(rig: Rig) -> None:
    assert not rig.link.gcs_connected
    rig.send(gcs_heartbeat())
    assert of(rig.service(1.0), "COMMAND_ACK") == []  # a heartbeat is not answered
    assert rig.link.gcs_connected
    rig.service(1.0 + p.GCS_HEARTBEAT_TIMEOUT_S)
    assert rig.link.gcs_connected
    rig.service(1.1 + p.GCS_HEARTBEAT_TIMEOUT_S)
    assert not rig.link.gcs_connected
    rig.send(gcs_heartbeat())
    rig.service(7.0)
    assert rig.link.gcs_connected
    assert rig.link.stats.gcs_heartbeats == 2


def test_non_gcs_heartbeat_does_not_connect(rig: Rig) -> None:
    rig.send(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_QUADROTOR, 0, 0, 0, 0, 3))
    rig.service(0.0)
    assert not rig.link.gcs_connected


def test_unknown_message_types_ignored(rig: Rig) -> None:
    got = rig.exchange(mavlink.MAVLink_system_time_message(0, 0))
    assert got == [] and rig.link.stats.messages_sent == len(rig.inbox)


def test_max_messages_bounds_one_service_call(rig: Rig) -> None:
    for _ in range(10):
        rig.send(command_long(mavlink.MAV_CMD_MISSION_START))
    assert len(of(rig.service(max_messages=3), "COMMAND_ACK")) == 3
    assert len(of(rig.service(), "COMMAND_ACK")) == 7


def test_messages_sent_counted(rig: Rig) -> None:
    rig.exchange(mavlink.MAVLink_param_request_list_message(p.SYSID_VEHICLE, 0))
    assert rig.link.stats.messages_sent == len(rig.inbox) == rig.vehicle.counters.messages_out
