"""FlightState and the plotted series, from real MAVLink messages; the tlog format; the report's assembly."""

from __future__ import annotations

import json
import struct
from pathlib import Path
from typing import Any

import pytest
from pymavlink import mavutil

from booster import protocol as p
from booster.link import MavEndpoint, MavMessage, MemoryTransport, mavlink
from booster.protocol import FlightMode
from groundstation.report import RunInputs, build_report, json_safe, modes_section, write_report
from groundstation.telemetry import NAMED_SERIES, FlightState, ModeChange, Text, Tracking, series_of
from groundstation.tlog import TlogWriter, tlog_record

_PACKER = mavlink.MAVLink(None, srcSystem=1, srcComponent=1)


def wire(message: MavMessage) -> MavMessage:
    """Through real bytes, as the ground station gets it."""
    vehicle, gcs = MemoryTransport.pair()
    MavEndpoint(vehicle, 1, 1).send(message)
    (decoded,) = MavEndpoint(gcs, 255, 190).recv(0.1)
    return decoded


def heartbeat(mode: FlightMode, armed: bool = False) -> MavMessage:
    base = 1 | (mavlink.MAV_MODE_FLAG_SAFETY_ARMED if armed else 0)
    return wire(mavlink.MAVLink_heartbeat_message(p.MAV_TYPE_ROCKET, 0, base, int(mode), 4, 3))


def named(t_ms: int, name: str, value: float) -> MavMessage:
    return wire(mavlink.MAVLink_named_value_float_message(t_ms, name.encode(), value))


def attitude(t_ms: int) -> MavMessage:
    return wire(mavlink.MAVLink_attitude_message(t_ms, 0.0, 0.1, 0.2, 0.0, 0.0, 0.0))


def test_modes_are_timed_by_the_vehicle_clock_and_announced_once() -> None:
    state = FlightState()
    assert state.handle(heartbeat(FlightMode.STANDBY)) == [ModeChange(0.0, FlightMode.STANDBY, None)]
    state.handle(attitude(2500))
    assert state.handle(heartbeat(FlightMode.STANDBY)) == []  # no change, no event
    events = state.handle(wire(mavlink.MAVLink_current_mode_message(0, int(FlightMode.COAST), 1)))
    assert events == [ModeChange(2.5, FlightMode.COAST, FlightMode.STANDBY)]
    state.handle(heartbeat(FlightMode.COAST, armed=True))
    assert state.armed and state.in_flight and state.separation_t_s == 2.5
    state.handle(attitude(9000))
    state.handle(heartbeat(FlightMode.SAFED))
    assert state.mode_intervals(10.0) == [
        (FlightMode.STANDBY, 0.0, 2.5),
        (FlightMode.COAST, 2.5, 9.0),
        (FlightMode.SAFED, 9.0, 10.0),
    ]
    # Report times count from separation: the pad time is negative.
    assert modes_section(state, 7.0)[0] == {"mode": "STANDBY", "t_start_s": -2.5, "t_end_s": 0.0}


def test_a_gcs_heartbeat_is_not_the_vehicle() -> None:
    state = FlightState()
    state.handle(wire(mavlink.MAVLink_heartbeat_message(mavlink.MAV_TYPE_GCS, 8, 0, 5, 4, 3)))
    assert state.mode is None and state.modes == []


def test_chunked_statustext_is_joined() -> None:
    text = "ARM_DISARM TEMPORARILY_REJECTED: navigation not ready (no GPS fix yet)"
    first, second = text[:50].encode(), text[50:].encode()
    state = FlightState()
    assert state.handle(wire(mavlink.MAVLink_statustext_message(4, first, 7, 0))) == []
    events = state.handle(wire(mavlink.MAVLink_statustext_message(4, second, 7, 1)))
    assert events == [Text(0.0, 4, text)]
    assert state.handle(wire(mavlink.MAVLink_statustext_message(6, b"whole", 0, 0))) == [Text(0.0, 6, "whole")]


def test_pitch_tracking_pairs_pitch_and_setpoint_of_the_same_cycle_in_flight_only() -> None:
    state = FlightState()
    state.handle(heartbeat(FlightMode.STANDBY))
    state.handle(named(100, "pitch_deg", 90.0))
    state.handle(named(100, "pitch_sp", 80.0))  # on the pad: not tracking
    state.handle(heartbeat(FlightMode.FLIP))
    for t_ms, pitch, setpoint in ((200, 95.0, 92.0), (400, 100.0, 104.5)):
        state.handle(named(t_ms, "pitch_deg", pitch))
        state.handle(named(t_ms, "pitch_sp", setpoint))
    state.handle(named(600, "pitch_deg", 1.0))  # its setpoint never came
    state.handle(named(800, "pitch_sp", 50.0))
    assert state.tracking.errors_deg == pytest.approx([3.0, 4.5])


def test_series_cover_every_named_value_and_the_actuator_channels() -> None:
    assert set(NAMED_SERIES) == set(p.NAMED_VALUES)
    assert series_of(named(100, "qbar_pa", 1234.5)) == [("qbar/estimated_pa", 1234.5)]
    assert series_of(named(100, "new_thing", 1.0)) == [("other/new_thing", 1.0)]  # shown, not lost
    controls = [float(i) / 20.0 for i in range(16)] + [0.0] * 16
    values = dict(series_of(wire(mavlink.MAVLink_actuator_output_status_message(5, (1 << 16) - 1, controls))))
    assert values["throttle/command"] == pytest.approx(controls[p.Channel.THROTTLE])
    assert values["gimbal/yaw"] == pytest.approx(controls[p.Channel.GIMBAL_YAW])
    assert values["fins/fin_4"] == pytest.approx(controls[p.Channel.FIN_4])
    assert values["cold_gas/2_y"] == pytest.approx(controls[p.Channel.COLD_GAS_2_Y])
    position = dict(series_of(wire(mavlink.MAVLink_local_position_ned_message(1, 3.0, 4.0, -500.0, 3.0, 4.0, 12.0))))
    assert position == pytest.approx(
        {"altitude/estimated_m": 500.0, "speed/descent_m_s": 12.0, "speed/horizontal_m_s": 5.0, "speed/total_m_s": 13.0}
    )


def test_tlog_records_are_timestamped_packets_pymavlink_reads(tmp_path: Path) -> None:
    packet = mavlink.MAVLink_heartbeat_message(6, 8, 0, 0, 4, 3).pack(_PACKER)
    assert tlog_record(packet, 0x0102030405060708)[:8] == bytes(range(1, 9))  # 64-bit big endian
    stamps = iter((1_700_000_000_000_000, 1_700_000_000_500_000))
    with TlogWriter(tmp_path / "x.tlog", clock_us=lambda: next(stamps)) as tlog:
        tlog.write(packet)
        tlog.write(mavlink.MAVLink_statustext_message(6, b"hello", 0, 0).pack(_PACKER))
    assert struct.unpack(">Q", (tmp_path / "x.tlog").read_bytes()[:8])[0] == 1_700_000_000_000_000
    log = mavutil.mavlink_connection(str(tmp_path / "x.tlog"))
    first, second = log.recv_match(), log.recv_match()
    assert first.get_type() == "HEARTBEAT" and first._timestamp == pytest.approx(1_700_000_000.0)
    assert second.text == "hello" and second._timestamp == pytest.approx(1_700_000_000.5)
    assert log.recv_match() is None


def _inputs(**changes: Any) -> RunInputs:
    base: dict[str, Any] = {"mission": "m", "seed": 3, "controller": "pid", "outcome": None, "outcome_reason": ""}
    return RunInputs(**{**base, **changes})


def test_the_plant_verdict_decides_unless_the_ground_station_stopped_a_flight_without_touchdown() -> None:
    touchdown = {"time_s": 30.0, "vertical_speed_m_s": 1.0}
    crashed = {"outcome": "crashed", "outcome_reason": "too fast", "touchdown": touchdown, "mission_time_s": 30.0}
    assert build_report(_inputs(verdict=crashed))["outcome"] == "crashed"
    # Ctrl-C after the touchdown: the touchdown stands.
    assert build_report(_inputs(verdict=crashed, outcome="aborted", outcome_reason="Ctrl-C"))["outcome"] == "crashed"
    lost = {"outcome": "error", "outcome_reason": "FSW silent for 5 s", "touchdown": None}
    report = build_report(_inputs(verdict=lost, outcome="error", outcome_reason="the FSW process died"))
    assert (report["outcome"], report["outcome_reason"]) == ("error", "the FSW process died")
    timeout = {"outcome": "timeout", "outcome_reason": "time limit", "touchdown": None, "mission_time_s": 3.0}
    report = build_report(_inputs(verdict=timeout, flight_wall_s=1.5))
    assert report["outcome"] == "timeout" and report["realtime_factor"] == pytest.approx(2.0)
    assert report["touchdown"]["time_s"] is None  # null figures, every key present
    nothing = build_report(_inputs(outcome="error", outcome_reason="no vehicle"))
    assert nothing["outcome"] == "error" and nothing["flight"]["modes"] == [] and nothing["loop"]["cycles"] is None


def test_the_report_is_valid_json_even_with_non_finite_figures(tmp_path: Path) -> None:
    assert json_safe({"a": [float("nan"), 1.0], "b": float("inf")}) == {"a": [None, 1.0], "b": None}
    path = tmp_path / "report.json"
    write_report(path, {"x": float("nan")})
    assert json.loads(path.read_text()) == {"x": None}
    assert not path.with_suffix(".json.tmp").exists()


def test_pitch_error_is_taken_across_the_wrap() -> None:
    """Pitch and setpoint each lie in (-180, 180]: a retrograde stage at 179.8 deg against a setpoint of
    -179.9 deg is 0.3 deg off, not 359.7."""
    tracking = Tracking()
    for t_s, pitch, setpoint in ((1.0, 179.8, -179.9), (2.0, -179.5, 179.9), (3.0, 90.0, 88.0)):
        tracking.add("pitch_deg", t_s, pitch, True)
        tracking.add("pitch_sp", t_s, setpoint, True)
    assert tracking.errors_deg == pytest.approx([0.3, 0.6, 2.0], abs=1e-9)
