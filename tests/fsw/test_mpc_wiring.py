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
    # Every sample but the first of each stretch the MPC flies (and one in a frame that changes mode) is solved
    # in the frame before, off the critical path; none is solved twice but those.
    assert fsw.mpc_samples_ahead >= fsw.mpc_samples - 5
    assert fsw.mpc_samples - fsw.mpc_samples_ahead >= 1  # the first sample: nothing was solved ahead for it
    assert fsw.mpc.solves <= fsw.mpc_samples + 5
    td = run.touchdown
    assert td is not None and td.outcome == "landed", td
    assert td.vertical_speed_m_s <= 2.0 and td.horizontal_speed_m_s <= 1.0 and td.tilt_deg <= 5.0


def test_without_the_look_ahead_each_sample_is_solved_in_its_own_frame() -> None:
    """MPC_AHEAD 0: every sample solved in the control phase of its frame, from that frame's estimate, and the
    same mission still lands (not the same flight: the samples plan from the measured state, not a predicted
    one)."""
    mission = make_mission("terminal_descent", fsw__controller="mpc", fsw__parameters__MPC_AHEAD=0.0)
    run = fly_inprocess(mission, 1)
    fsw = run.executive.fsw
    assert fsw.mpc is not None
    assert fsw.mpc_samples > 1000 and fsw.mpc_samples_ahead == 0
    assert fsw.mpc.solves == fsw.mpc_samples
    td = run.touchdown
    assert td is not None and td.outcome == "landed", td
