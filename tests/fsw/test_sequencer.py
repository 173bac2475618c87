"""Sequencer guards at their thresholds, and the command handling of the mode state machine."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
import pytest

from booster.frames import quat_from_euler_rad
from booster.protocol import FlightMode
from fsw.guidance import NavState
from fsw.params import ParamStore
from fsw.sequencer import (
    FLIGHT_MODES,
    MAV_RESULT_ACCEPTED,
    MAV_RESULT_DENIED,
    MAV_RESULT_TEMPORARILY_REJECTED,
    ModeRecord,
    Sequencer,
    aero_descent_direct,
    climbing_away,
    entry_burn_done,
    entry_burn_due,
    landing_burn_due,
    legs_due,
    separation_clear,
    stopped_above_deck,
    tilt_abort_due,
    touched_down,
)

P = ParamStore()
X_CM = 15.0  # m from the base: feet height = altitude - 15 (exact in binary)


def nav(alt_m: float = 3000.0, vel: tuple[float, float, float] = (0.0, 0.0, 100.0), x_cm_m: float = X_CM) -> NavState:
    return NavState(
        t_s=12.0,
        pos_ned_m=np.array([10.0, -20.0, -alt_m]),
        vel_ned_m_s=np.array(vel, dtype=float),
        q_wxyz=(1.0, 0.0, 0.0, 0.0),
        omega_b_rad_s=np.zeros(3),
        mass_kg=31_000.0,
        x_cm_m=x_cm_m,
        specific_force_ned_m_s2=np.array([0.0, 0.0, -9.8]),
    )


def tilted(tilt_deg: float, base: NavState) -> NavState:
    """`base` with its axis tilted `tilt_deg` from the vertical (a pitch of 90 deg is upright)."""
    q = quat_from_euler_rad(0.0, math.radians(90.0 - tilt_deg), 0.0)
    return dataclasses.replace(base, q_wxyz=q)


def above(x: float) -> float:
    return math.nextafter(x, math.inf)


def below(x: float) -> float:
    return math.nextafter(x, -math.inf)


# ======================================== guards ===========================================================
def test_separation_clear_at_the_coast_time() -> None:
    t = P["SEQ_COAST_S"]
    assert separation_clear(t, P)  # >=: the threshold itself counts
    assert not separation_clear(below(t), P)
    assert separation_clear(above(t), P)
    # The parameter, not a constant: a longer coast moves the threshold.
    longer = ParamStore({"SEQ_COAST_S": 10.0})
    assert not separation_clear(9.99, longer)
    assert separation_clear(10.0, longer)


def test_entry_burn_due_at_each_of_its_thresholds() -> None:
    alt = P["SEQ_ENTRY_ALT_M"]
    tol = math.radians(P["SEQ_FLIP_TOL_DEG"])
    assert entry_burn_due(nav(alt), tol, P)  # all three at the threshold: due
    assert not entry_burn_due(nav(above(alt)), tol, P)  # above the entry altitude
    assert not entry_burn_due(nav(alt), above(tol), P)  # not yet pointed
    assert not entry_burn_due(nav(alt, vel=(500.0, 0.0, 0.0)), 0.0, P)  # level: not descending
    assert not entry_burn_due(nav(alt, vel=(0.0, 0.0, -10.0)), 0.0, P)  # climbing
    assert entry_burn_due(nav(alt, vel=(0.0, 0.0, 5e-324)), 0.0, P)  # any descent rate counts


def test_aero_descent_direct_at_each_of_its_thresholds() -> None:
    vmin = P["SEQ_ENTRY_VMIN"]
    tol = math.radians(P["SEQ_FLIP_TOL_DEG"])
    assert aero_descent_direct(nav(vel=(0.0, 0.0, vmin)), tol, P)  # |v| = vmin exactly
    assert not aero_descent_direct(nav(vel=(0.0, 0.0, above(vmin))), tol, P)
    assert not aero_descent_direct(nav(vel=(0.0, 0.0, vmin)), above(tol), P)
    assert not aero_descent_direct(nav(vel=(100.0, 0.0, 0.0)), tol, P)  # slow but not descending
    # The speed, not the descent rate: 3-4-5 triangle, |v| = 1000 > 800 with a descent rate of 600.
    assert not aero_descent_direct(nav(vel=(800.0, 0.0, 600.0)), 0.0, P)


def test_entry_burn_done_on_any_one_of_its_three_conditions() -> None:
    aim = P["GDN_ENTRY_AIM_M"]
    vmin = P["SEQ_ENTRY_VMIN"]
    fast = nav(vel=(0.0, 0.0, 2.0 * vmin))
    overshoot = below(aim) - 1000.0
    assert not entry_burn_done(fast, overshoot, 5000.0, 4000.0, P)  # none holds
    assert entry_burn_done(fast, aim, 5000.0, 4000.0, P)  # impact reached the aim point (>=)
    assert not entry_burn_done(fast, below(aim), 5000.0, 4000.0, P)
    assert entry_burn_done(nav(vel=(0.0, 0.0, vmin)), overshoot, 5000.0, 4000.0, P)  # speed floor (<=)
    assert not entry_burn_done(nav(vel=(0.0, 0.0, above(vmin))), overshoot, 5000.0, 4000.0, P)
    assert entry_burn_done(fast, overshoot, 4000.0, 4000.0, P)  # only the reserve left (<=)
    assert not entry_burn_done(fast, overshoot, above(4000.0), 4000.0, P)


def test_landing_burn_due_needs_ignition_and_falling() -> None:
    assert landing_burn_due(True, nav(1000.0), P)
    assert not landing_burn_due(False, nav(1000.0), P)
    assert not landing_burn_due(True, nav(1000.0, vel=(0.0, 0.0, 0.0)), P)  # hovering: > 0 is strict
    assert not landing_burn_due(True, nav(1000.0, vel=(0.0, 0.0, -1.0)), P)
    assert landing_burn_due(True, nav(1000.0, vel=(0.0, 0.0, 5e-324)), P)


def test_landing_burn_due_not_above_the_ceiling() -> None:
    ceiling = P["SEQ_LAND_MAX_ALT"]
    assert landing_burn_due(True, nav(ceiling + X_CM), P)  # feet exactly at the ceiling
    assert not landing_burn_due(True, nav(above(ceiling + X_CM)), P)


def test_stopped_above_deck_at_its_thresholds() -> None:
    drop_h, stop_vz = P["SEQ_DROP_H_M"], P["SEQ_DROP_VZ"]
    at_drop = drop_h + X_CM
    assert stopped_above_deck(nav(at_drop, vel=(0.0, 0.0, stop_vz)), P)  # both thresholds count (<=)
    assert not stopped_above_deck(nav(above(at_drop), vel=(0.0, 0.0, stop_vz)), P)  # too high to drop
    assert not stopped_above_deck(nav(at_drop, vel=(0.0, 0.0, above(stop_vz))), P)  # still descending
    assert stopped_above_deck(nav(X_CM + 0.3, vel=(0.0, 0.0, -0.8)), P)  # climbing away: dropped too
    # A normal touchdown, at 1.2-1.9 m/s (20 seeds of f9_downrange), never looks stopped on the way down.
    assert not stopped_above_deck(nav(X_CM + 0.05, vel=(0.0, 0.0, 1.0)), P)


def test_climbing_away_at_its_threshold() -> None:
    climb = P["SEQ_CLIMB_VZ"]
    assert climbing_away(nav(40.0, vel=(0.0, 0.0, -climb)), P)  # the threshold counts (>=)
    assert not climbing_away(nav(40.0, vel=(0.0, 0.0, -below(climb))), P)
    assert not climbing_away(nav(40.0, vel=(0.0, 0.0, 0.0)), P)  # stopped: not yet climbing
    assert not climbing_away(nav(500.0, vel=(0.0, 0.0, 80.0)), P)  # a landing burn braking a fall


def test_tilt_abort_past_its_threshold() -> None:
    limit = P["SEQ_ABORT_TILT"]
    assert tilt_abort_due(tilted(limit + 0.01, nav()), P)
    assert not tilt_abort_due(tilted(limit - 0.01, nav()), P)
    assert not tilt_abort_due(tilted(5.0, nav()), P)  # a landing burn's lean
    assert tilt_abort_due(tilted(180.0, nav()), P)  # nose down


def test_touched_down_at_its_thresholds() -> None:
    td_alt, td_vz = P["SEQ_TD_ALT_M"], P["SEQ_TD_VZ"]
    at_deck = td_alt + X_CM  # altitude of the vehicle origin with the feet at the threshold
    assert touched_down(nav(at_deck, vel=(0.0, 0.0, td_vz)), P, False)
    assert not touched_down(nav(above(at_deck), vel=(0.0, 0.0, td_vz)), P, False)  # feet still above
    assert not touched_down(nav(at_deck, vel=(0.0, 0.0, above(td_vz))), P, False)  # too fast: a crash
    assert touched_down(nav(at_deck, vel=(0.0, 0.0, -0.5)), P, False)  # bouncing up still counts
    # The legs' contact switch decides on its own, whatever the estimate says.
    assert touched_down(nav(500.0, vel=(0.0, 0.0, 50.0)), P, True)
    # The centre of mass height is what is subtracted: a different x_cm moves the threshold.
    assert touched_down(nav(20.0, vel=(0.0, 0.0, 1.0), x_cm_m=20.0), P, False)
    assert not touched_down(nav(20.0, vel=(0.0, 0.0, 1.0), x_cm_m=19.0), P, False)


def test_legs_due_at_the_threshold() -> None:
    legs = P["SEQ_LEGS_ALT_M"]
    assert legs_due(nav(legs + X_CM), P)
    assert not legs_due(nav(above(legs + X_CM)), P)
    assert legs_due(nav(0.0), P)


# ======================================== Sequencer commands ==============================================
def in_mode(mode: FlightMode, armed: bool = True) -> Sequencer:
    """A sequencer put into `mode` the way the FSW does it (enter), from an armed STANDBY."""
    seq = Sequencer()
    seq.armed = armed
    seq.enter(mode, 5.0, "test set-up")
    seq.pending.clear()
    return seq


def snapshot(seq: Sequencer) -> tuple[Any, ...]:
    return seq.mode, seq.armed, seq.mode_since_s, list(seq.history), list(seq.pending)


def test_starts_disarmed_in_standby_with_one_history_record() -> None:
    seq = Sequencer()
    assert seq.mode == FlightMode.STANDBY and not seq.armed and not seq.in_flight
    assert seq.history == [ModeRecord(FlightMode.STANDBY, 0.0, "start")]
    assert seq.pending == []


def test_arm_refused_before_nav_is_ready_unless_forced() -> None:
    seq = Sequencer()
    before = snapshot(seq)
    decision = seq.arm(True, force=False, nav_ready=False)
    assert decision.result == MAV_RESULT_TEMPORARILY_REJECTED == 1
    assert "navigation" in decision.text
    assert snapshot(seq) == before
    assert seq.arm(True, force=True, nav_ready=False).result == MAV_RESULT_ACCEPTED
    assert seq.armed


def test_arm_accepted_with_nav_ready_and_idempotent() -> None:
    seq = Sequencer()
    assert seq.arm(True, force=False, nav_ready=True) == (MAV_RESULT_ACCEPTED, "armed")
    assert seq.arm(True, force=False, nav_ready=False).result == MAV_RESULT_ACCEPTED  # already armed
    assert seq.armed
    assert seq.history == [ModeRecord(FlightMode.STANDBY, 0.0, "start")]  # arming is not a mode change


@pytest.mark.parametrize("mode", [m for m in FlightMode if m != FlightMode.STANDBY])
def test_arm_only_in_standby(mode: FlightMode) -> None:
    seq = in_mode(mode, armed=False)
    before = snapshot(seq)
    for force in (False, True):
        decision = seq.arm(True, force=force, nav_ready=True)
        assert decision.result == MAV_RESULT_DENIED == 2
        assert mode.name in decision.text
    assert snapshot(seq) == before


def test_mission_start_needs_arm() -> None:
    seq = Sequencer()
    before = snapshot(seq)
    assert seq.mission_start(1.0).result == MAV_RESULT_TEMPORARILY_REJECTED
    assert snapshot(seq) == before
    seq.arm(True, force=False, nav_ready=True)
    assert seq.mission_start(2.5).result == MAV_RESULT_ACCEPTED
    assert seq.mode == FlightMode.COAST and seq.in_flight
    assert seq.mode_since_s == 2.5
    assert seq.time_in_mode(4.0) == 1.5
    assert seq.history[-1] == ModeRecord(FlightMode.COAST, 2.5, "mission start: separation")
    assert seq.pending == [seq.history[-1]]


@pytest.mark.parametrize("mode", [m for m in FlightMode if m != FlightMode.STANDBY])
def test_mission_start_denied_when_already_running(mode: FlightMode) -> None:
    seq = in_mode(mode, armed=True)
    before = snapshot(seq)
    decision = seq.mission_start(9.0)
    assert decision.result == MAV_RESULT_DENIED
    assert snapshot(seq) == before


@pytest.mark.parametrize("mode", sorted(FLIGHT_MODES))
def test_disarm_refused_in_flight_but_allowed_forced(mode: FlightMode) -> None:
    seq = in_mode(mode, armed=True)
    before = snapshot(seq)
    decision = seq.arm(False, force=False, nav_ready=True)
    assert decision.result == MAV_RESULT_DENIED
    assert "flight termination" in decision.text
    assert snapshot(seq) == before
    assert seq.arm(False, force=True, nav_ready=True).result == MAV_RESULT_ACCEPTED
    assert not seq.armed
    assert seq.mode == mode  # disarming is not a mode change


@pytest.mark.parametrize("mode", [FlightMode.STANDBY, FlightMode.LANDED, FlightMode.SAFED])
def test_disarm_allowed_on_the_ground(mode: FlightMode) -> None:
    seq = in_mode(mode, armed=True)
    assert seq.arm(False, force=False, nav_ready=True).result == MAV_RESULT_ACCEPTED
    assert not seq.armed


def test_flight_modes_are_the_airborne_ones() -> None:
    assert FlightMode.COAST in FLIGHT_MODES and FlightMode.LANDING_BURN in FLIGHT_MODES
    assert FlightMode.STANDBY not in FLIGHT_MODES and FlightMode.LANDED not in FLIGHT_MODES
    assert FlightMode.SAFED not in FLIGHT_MODES


@pytest.mark.parametrize("mode", list(FlightMode))
def test_abort_only_in_flight(mode: FlightMode) -> None:
    seq = in_mode(mode, armed=True)
    before = snapshot(seq)
    decision = seq.request_mode(FlightMode.ABORT, 20.0)
    if mode == FlightMode.ABORT:
        assert decision.result == MAV_RESULT_ACCEPTED and "already" in decision.text
        assert snapshot(seq) == before
    elif mode in FLIGHT_MODES:
        assert decision.result == MAV_RESULT_ACCEPTED
        assert seq.mode == FlightMode.ABORT
        assert seq.history[-1] == ModeRecord(FlightMode.ABORT, 20.0, "abort commanded")
        assert seq.pending == [seq.history[-1]]
        assert seq.armed  # an abort keeps the engines' authority
    else:
        assert decision.result == MAV_RESULT_DENIED
        assert snapshot(seq) == before


@pytest.mark.parametrize("via_request", [False, True])
@pytest.mark.parametrize("mode", [m for m in FlightMode if m != FlightMode.SAFED])
def test_safed_from_anywhere_disarms(mode: FlightMode, via_request: bool) -> None:
    seq = in_mode(mode, armed=True)
    n = len(seq.history)
    decision = seq.request_mode(FlightMode.SAFED, 30.0) if via_request else seq.safe(30.0)
    assert decision.result == MAV_RESULT_ACCEPTED
    assert seq.mode == FlightMode.SAFED
    assert not seq.armed
    assert len(seq.history) == n + 1
    assert seq.history[-1] == ModeRecord(FlightMode.SAFED, 30.0, "safed by command")
    assert seq.pending == [seq.history[-1]]
    assert seq.mode_since_s == 30.0


def test_safed_again_is_accepted_without_a_new_record() -> None:
    seq = in_mode(FlightMode.SAFED, armed=False)
    before = snapshot(seq)
    assert seq.safe(40.0).result == MAV_RESULT_ACCEPTED
    assert seq.request_mode(FlightMode.SAFED, 41.0).result == MAV_RESULT_ACCEPTED
    assert snapshot(seq) == before


@pytest.mark.parametrize("current", [FlightMode.STANDBY, FlightMode.COAST, FlightMode.AERO_DESCENT])
@pytest.mark.parametrize(
    "requested", [m for m in FlightMode if m not in (FlightMode.ABORT, FlightMode.SAFED)], ids=lambda m: m.name
)
def test_other_modes_denied_by_command(current: FlightMode, requested: FlightMode) -> None:
    seq = in_mode(current, armed=True)
    before = snapshot(seq)
    decision = seq.request_mode(requested, 50.0)
    if requested == current:
        assert decision.result == MAV_RESULT_ACCEPTED and "already" in decision.text
    else:
        assert decision.result == MAV_RESULT_DENIED
        assert requested.name in decision.text
    assert snapshot(seq) == before


def test_a_whole_flight_is_recorded_in_order() -> None:
    seq = Sequencer()
    assert seq.arm(True, force=False, nav_ready=True).result == MAV_RESULT_ACCEPTED
    assert seq.mission_start(1.0).result == MAV_RESULT_ACCEPTED
    steps = [
        (FlightMode.FLIP, 4.0, "separation clear"),
        (FlightMode.ENTRY_BURN, 60.0, "entry burn"),
        (FlightMode.AERO_DESCENT, 80.0, "entry burn cut-off"),
        (FlightMode.LANDING_BURN, 150.0, "landing burn"),
        (FlightMode.LANDED, 180.0, "touchdown"),
    ]
    for mode, t, reason in steps:
        seq.enter(mode, t, reason)
        seq.enter(mode, t + 0.01, "again")  # re-entering the current mode is no transition
    assert seq.arm(False, force=False, nav_ready=True).result == MAV_RESULT_ACCEPTED  # landed: on the ground
    assert seq.safe(200.0).result == MAV_RESULT_ACCEPTED
    expected = [
        ModeRecord(FlightMode.STANDBY, 0.0, "start"),
        ModeRecord(FlightMode.COAST, 1.0, "mission start: separation"),
        *(ModeRecord(m, t, r) for m, t, r in steps),
        ModeRecord(FlightMode.SAFED, 200.0, "safed by command"),
    ]
    assert seq.history == expected
    assert seq.pending == expected[1:]  # all but the start record, none announced yet
    # The pending list and the history hold the same records; draining one leaves the other.
    seq.pending.clear()
    assert seq.history == expected


# ======================================== wiring ===========================================================
def _in_landing_burn() -> Any:
    from fsw.flight_software import FlightSoftware
    from tests.conftest import make_mission

    fsw = FlightSoftware(make_mission("terminal_descent"), ParamStore())
    fsw.sequencer.enter(FlightMode.LANDING_BURN, 30.0, "test")
    return fsw


def test_a_stage_stopped_above_the_deck_has_its_engine_cut() -> None:
    fsw = _in_landing_burn()
    upright = tilted(0.0, nav(X_CM + 0.6, vel=(0.0, 0.0, 0.0)))
    fsw._sequence_touchdown(upright)
    assert fsw.sequencer.mode == FlightMode.LANDED
    assert "stopped 0.60 m above the deck" in fsw.sequencer.history[-1].reason
    fsw._nav = upright
    fsw.task_guide()
    assert fsw.engines == 0 and fsw.thrust_cmd_n == 0.0


def test_a_stage_still_descending_above_the_deck_keeps_burning() -> None:
    fsw = _in_landing_burn()
    fsw._sequence_touchdown(tilted(0.0, nav(X_CM + 0.6, vel=(0.0, 0.0, 1.2))))
    assert fsw.sequencer.mode == FlightMode.LANDING_BURN


def test_a_stage_climbing_away_in_the_landing_burn_aborts_with_its_engine_cut() -> None:
    fsw = _in_landing_burn()
    rising = tilted(0.0, nav(X_CM + 23.4, vel=(0.0, 0.0, -1.2)))
    fsw._sequence_touchdown(rising)
    assert fsw.sequencer.mode == FlightMode.ABORT
    assert "climbing away 23.4 m above the deck (1.2 m/s up)" in fsw.sequencer.history[-1].reason
    fsw._nav = rising
    fsw.task_guide()
    assert fsw.engines == 0 and fsw.thrust_cmd_n == 0.0


def test_a_stage_stopped_within_the_drop_height_is_dropped_not_aborted() -> None:
    """The drop is checked first: a stage 0.3 m up and starting to climb lands on its legs."""
    fsw = _in_landing_burn()
    fsw._sequence_touchdown(tilted(0.0, nav(X_CM + 0.3, vel=(0.0, 0.0, -1.5))))
    assert fsw.sequencer.mode == FlightMode.LANDED


def test_a_stage_tilted_past_the_limit_in_the_landing_burn_aborts() -> None:
    fsw = _in_landing_burn()
    fsw._sequence_touchdown(tilted(P["SEQ_ABORT_TILT"] + 1.0, nav(500.0)))
    assert fsw.sequencer.mode == FlightMode.ABORT
    assert "tilt 61 deg in the landing burn" in fsw.sequencer.history[-1].reason


def test_only_a_stage_that_cannot_hover_is_dropped_or_cut_climbing() -> None:
    """One engine's floor (40 % of 854 kN, 342 kN) outweighs 31 t (304 kN), not 40 t (392 kN): the heavy stage
    can stop and stay stopped, so it is neither dropped from 0.6 m nor cut while it climbs."""
    fsw = _in_landing_burn()
    floor_n = fsw.model.floor_thrust_n
    assert 31_000.0 * 9.81 < floor_n < 40_000.0 * 9.80
    light = tilted(0.0, nav(X_CM + 0.6, vel=(0.0, 0.0, 0.0)))
    heavy = dataclasses.replace(light, mass_kg=40_000.0)
    assert not fsw.can_hover(light) and fsw.can_hover(heavy)
    fsw._sequence_touchdown(heavy)
    fsw._sequence_touchdown(dataclasses.replace(heavy, vel_ned_m_s=np.array([0.0, 0.0, -1.2])))
    assert fsw.sequencer.mode == FlightMode.LANDING_BURN


def test_the_thesis_set_up_sinks_onto_the_deck_instead_of_being_dropped() -> None:
    """Its ideal forces brake to a standstill: 0.42 m up at 0.05 m/s it goes on braking (dropped, it hit the
    deck at 2.9 m/s, over the thesis's 2 m/s limit)."""
    from fsw.thesis_pitch import ThesisPitchSoftware
    from tests.conftest import make_mission

    fsw = ThesisPitchSoftware(make_mission("thesis_pitch"), ParamStore())
    fsw.sequencer.enter(FlightMode.LANDING_BURN, 30.0, "test")
    fsw._sequence_touchdown(tilted(0.0, nav(X_CM + 0.42, vel=(0.0, 0.0, 0.05))))
    assert fsw.sequencer.mode == FlightMode.LANDING_BURN
