"""The controller switch: fsw.controller sets ATT_CTRL, the MPC is built from the MPC_* parameters and rebuilt
when they change, and PID drops it; a lockstep flight with the MPC is flown by it and lands."""

from __future__ import annotations

import math

from fsw.flight_software import FlightSoftware
from fsw.params import ParamStore
from tests.conftest import make_mission
from tests.e2e.inprocess import fly_inprocess


def test_controller_mpc_builds_the_mpc_from_its_parameters() -> None:
    params = ParamStore({"MPC_TS_S": 0.03, "MPC_N": 12, "MPC_NC": 3})
    fsw = FlightSoftware(make_mission("terminal_descent", fsw__controller="mpc"), params)
    assert params["ATT_CTRL"] == 1.0
    assert fsw.mpc is not None
    s = fsw.mpc.settings
    # 30 ms is three 100 Hz frames: the sample time is kept a whole number of frames.
    assert math.isclose(s.sample_time_s, 0.03) and s.horizon == 12 and s.control_horizon == 3


def test_sample_time_rounds_to_whole_frames_and_changes_rebuild() -> None:
    params = ParamStore({"ATT_CTRL": 1.0, "MPC_TS_S": 0.025})
    fsw = FlightSoftware(make_mission("terminal_descent"), params)
    assert fsw.mpc is not None
    assert math.isclose(fsw.mpc.settings.sample_time_s, 0.02)  # 2.5 frames -> 2 (round half to even)
    first = fsw.mpc
    params.set("MPC_N", 30.0)
    fsw.params_changed()
    assert fsw.mpc is not first and fsw.mpc.settings.horizon == 30
    same = fsw.mpc
    fsw.params_changed()  # nothing changed: the warm-started solver is kept
    assert fsw.mpc is same
    params.set("ATT_CTRL", 0.0)
    fsw.params_changed()
    assert fsw.mpc is None


def test_control_horizon_never_exceeds_the_prediction_horizon() -> None:
    params = ParamStore({"ATT_CTRL": 1.0, "MPC_N": 3, "MPC_NC": 10})
    fsw = FlightSoftware(make_mission("terminal_descent"), params)
    assert fsw.mpc is not None and fsw.mpc.settings.control_horizon == 3


def test_mpc_flies_terminal_descent_and_lands() -> None:
    """Seed 1 of the landing mission with the MPC (a golden flight: it lands, 7 of 8 seeds do with the PID
    and 6 of 8 with the MPC). The MPC solved throughout the descent and rarely fell back."""
    run = fly_inprocess(make_mission("terminal_descent", fsw__controller="mpc"), 1)
    fsw = run.executive.fsw
    assert fsw.mpc is not None
    assert fsw.mpc.solves > 1000  # ~35 s of descent at 50 Hz
    assert fsw.mpc.fallbacks <= 0.01 * fsw.mpc.solves
    td = run.touchdown
    assert td is not None and td.outcome == "landed", td
    assert td.vertical_speed_m_s <= 2.0 and td.horizontal_speed_m_s <= 1.0 and td.tilt_deg <= 5.0
