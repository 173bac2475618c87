"""The ground-station client against the FSW's real ground link: discovery, parameters, mission, commands,
retries on a lost packet, and every refusal reported in words."""

from __future__ import annotations

import time
from pathlib import Path

import pytest
from pymavlink import mavutil

from booster.link import mavlink
from fsw.ground_link import CommandResult
from fsw.params import PARAMS
from groundstation.client import CommandRefusedError, MissionRejectedError, NoVehicleError, ParamRejectedError
from groundstation.tlog import TlogWriter
from tests.groundstation.vehicle import COMMAND_LONG_ID, FAST, MISSION_COUNT_ID, is_message, vehicle

ARM = mavlink.MAV_CMD_COMPONENT_ARM_DISARM


def test_no_vehicle_is_a_clear_timeout() -> None:
    with vehicle(silent=True) as (gs, _):
        started = time.monotonic()
        with pytest.raises(NoVehicleError, match=r"no HEARTBEAT .* within 0.3 s"):
            gs.wait_vehicle(0.3)
        assert time.monotonic() - started < 2.0  # bounded: it gave up, it did not hang


def test_a_dead_process_ends_the_wait_at_once() -> None:
    with vehicle(silent=True) as (gs, _), pytest.raises(NoVehicleError, match="fsw exited"):
        gs.wait_vehicle(30.0, lambda: "fsw exited (code 1)")


def test_finds_the_vehicle_and_sends_its_own_gcs_heartbeat(tmp_path: Path) -> None:
    with TlogWriter(tmp_path / "t.tlog") as tlog, vehicle(tlog) as (gs, v):
        assert gs.wait_vehicle(2.0) == (1, 1)
        deadline = time.monotonic() + 1.0
        while v.link.stats.gcs_heartbeats == 0 and time.monotonic() < deadline:
            gs.pump(0.01)
        assert v.link.gcs_connected
    log = mavutil.mavlink_connection(str(tmp_path / "t.tlog"), dialect="development")
    ours = log.recv_match(type="HEARTBEAT", condition="HEARTBEAT.type == 6")  # MAV_TYPE_GCS
    assert ours is not None and ours.get_srcSystem() == 255


def test_downloads_every_parameter_even_when_some_are_lost() -> None:
    param_value = mavlink.MAVLINK_MSG_ID_PARAM_REQUEST_LIST
    with vehicle() as (gs, v):
        # The first list request is lost: the client asks again and still gets every parameter.
        v.transport.match, v.transport.drop = is_message(param_value), 1
        gs.wait_vehicle(2.0)
        params = gs.download_params()
    assert len(v.transport.dropped) == 1
    assert set(params) == set(PARAMS)
    assert params["ATT_KP"] == pytest.approx(PARAMS["ATT_KP"].default, rel=1e-6)  # float32 on the wire


def test_set_param_checks_the_echo_and_reports_a_refusal_in_words() -> None:
    with vehicle() as (gs, v):
        gs.wait_vehicle(2.0)
        assert gs.set_param("ATT_KP", 2.5) == 2.5
        assert v.params["ATT_KP"] == 2.5
        with pytest.raises(ParamRejectedError, match=r"ATT_KP=99 refused \(vehicle kept 2.5\).*outside"):
            gs.set_param("ATT_KP", 99.0)
        with pytest.raises(ParamRejectedError, match=r"NO_SUCH_PARAM=1 refused: .*unknown parameter"):
            gs.set_param("NO_SUCH_PARAM", 1.0)
    assert len(gs.negative_answers) == 2


def test_uploads_the_landing_target_with_the_mission_protocol() -> None:
    with vehicle() as (gs, v):
        v.transport.match, v.transport.drop = is_message(MISSION_COUNT_ID), 1  # the first count is lost
        gs.wait_vehicle(2.0)
        gs.upload_landing_target(28.5, -77.5, 0.0)
    (call,) = [c for c in v.commands.calls if c[0] == "set_target"]
    # int32 degE7 on the wire: 1e-7 deg is ~1 cm.
    assert call[1:3] == pytest.approx((28.5, -77.5), abs=1e-7)


def test_a_rejected_mission_is_reported_with_the_result_and_the_vehicle_reason() -> None:
    with vehicle() as (gs, v):
        v.commands.target_result = (False, "target 80 km from the planned one: beyond divert capability")
        gs.wait_vehicle(2.0)
        with pytest.raises(MissionRejectedError, match=r"mission rejected \(DENIED\).*beyond divert capability"):
            gs.upload_landing_target(29.2, -77.5, 0.0)


def test_a_lost_command_is_retried_until_acknowledged() -> None:
    with vehicle() as (gs, v):
        v.transport.match, v.transport.drop = is_message(COMMAND_LONG_ID), 2
        gs.wait_vehicle(2.0)
        gs.arm(0.0)
    assert len(v.transport.dropped) == 2
    assert [c for c in v.commands.calls if c[0] == "arm"] == [("arm", True, False)]  # executed once


def test_no_ack_at_all_is_an_error_after_every_try() -> None:
    with vehicle() as (gs, v):
        v.transport.match, v.transport.drop = is_message(COMMAND_LONG_ID), 100
        gs.wait_vehicle(2.0)
        expected = f"COMPONENT_ARM_DISARM: no COMMAND_ACK after {FAST.command_tries} tries"
        with pytest.raises(CommandRefusedError, match=expected):
            gs.arm(0.0)
    assert len(v.transport.dropped) == FAST.command_tries


def test_a_refused_command_names_the_result_and_the_reason() -> None:
    with vehicle() as (gs, v):
        v.commands.results["arm"] = CommandResult(mavlink.MAV_RESULT_DENIED, "cannot arm in ABORT")
        gs.wait_vehicle(2.0)
        with pytest.raises(CommandRefusedError, match="COMPONENT_ARM_DISARM DENIED: ARM_DISARM DENIED: cannot arm"):
            gs.arm(0.0)
    assert gs.negative_answers == ["COMPONENT_ARM_DISARM DENIED: ARM_DISARM DENIED: cannot arm in ABORT"]


def test_arming_waits_while_the_vehicle_is_temporarily_not_ready() -> None:
    with vehicle() as (gs, v):
        v.commands.results["arm"] = CommandResult(mavlink.MAV_RESULT_TEMPORARILY_REJECTED, "no GPS fix yet")
        gs.wait_vehicle(2.0)
        with pytest.raises(CommandRefusedError, match=r"TEMPORARILY_REJECTED: .*no GPS fix yet"):
            gs.arm(0.5)
        tries = len([c for c in v.commands.calls if c[0] == "arm"])
        assert tries >= 2  # asked again while it waited, then gave up with the reason
        v.commands.results.pop("arm")
        gs.arm(0.5)
        gs.mission_start()
    assert v.commands.calls[-1] == ("mission_start",)
