"""Guidance pieces against closed forms: the steering coasts' response, the ignition found on the way down,
the FSW's density table against the plant's standard atmosphere, the lowest foot of a tilted stage, the
measured drag scale and the terminal hold's capped creep."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from booster.frames import quat_from_euler_rad
from fsw import guidance
from fsw.guidance import (
    IMPACT_SLICE_STEPS,
    STEER_MAX_STEPS,
    STEER_SLICE_STEPS,
    Guidance,
    NavState,
    Prediction,
    Steering,
    impact_coast,
    run_to_end,
    steering_coasts,
)
from fsw.params import ParamStore
from fsw.vehicle_model import VehicleModel, air_density_array, air_density_kg_m3
from plant.atmosphere import us76
from plant.body_aero import BodyAeroModel
from tests.conftest import make_mission

MODEL = VehicleModel(make_mission("f9_downrange"))


def predict(*args: Any, **kwargs: Any) -> Prediction:
    return run_to_end(impact_coast(*args, **kwargs))


def steering(*args: Any, **kwargs: Any) -> Steering:
    return run_to_end(steering_coasts(*args, **kwargs))


UPRIGHT = quat_from_euler_rad(0.0, math.pi / 2.0, 0.0)  # body x (the nose) straight up


def nav(
    alt_m: float,
    vel: tuple[float, float, float] = (0.0, 0.0, 0.0),
    q: tuple[float, float, float, float] = UPRIGHT,
    specific_force: tuple[float, float, float] = (0.0, 0.0, 0.0),
    pos_ne_m: tuple[float, float] = (0.0, 0.0),
) -> NavState:
    return NavState(
        t_s=0.0,
        pos_ned_m=np.array([pos_ne_m[0], pos_ne_m[1], -alt_m]),
        vel_ned_m_s=np.array(vel, dtype=float),
        q_wxyz=q,
        omega_b_rad_s=np.zeros(3),
        mass_kg=30_000.0,
        x_cm_m=15.0,
        specific_force_ned_m_s2=np.array(specific_force, dtype=float),
    )


def test_steering_response_without_drag_is_the_double_integrators() -> None:
    """With the drag scaled to nothing the coasts are a double integrator: a constant 1 m/s^2 for T moves
    T^2 / 2 and adds T; a ramp from 0 to 1 m/s^2 moves T^2 / 6 and adds T / 2. Heun's method is exact for the
    constant push and within 1 % (dt 0.5 s over 20 s) for the ramp's position."""
    horizon = 20.0
    s = steering(MODEL, nav(50_000.0, (0.0, 0.0, 100.0)), True, horizon, drag_scale=0.0)
    np.testing.assert_allclose(s.response[:, 0], [horizon**2 / 2.0, horizon], rtol=1e-9)
    np.testing.assert_allclose(s.response[:, 1], [horizon**2 / 6.0, horizon / 2.0], rtol=1e-2)


def test_drag_damps_the_steering() -> None:
    """In the air the push's effect on the sideways speed decays: less than the vacuum's T at the ignition."""
    horizon = 20.0
    s = steering(MODEL, nav(3000.0, (0.0, 0.0, 160.0)), True, horizon)
    assert 0.3 * horizon < s.response[1, 0] < 0.95 * horizon


def test_ignition_is_found_where_the_margin_turns_positive() -> None:
    """A drag-free fall from rest at 1000 m with the burn due below 500 m: it is found at t = sqrt(2 * 500 / g)
    and 500 m, to the interpolation of a 0.5 s step (a few tenths of a percent)."""
    start = nav(1000.0)
    g = MODEL.gravity_m_s2(750.0)
    prediction = predict(MODEL, start, True, drag_scale=0.0, ignition_margin=lambda p_down, _: 500.0 + p_down)
    assert prediction.ignition is not None
    assert math.isclose(prediction.ignition.time_to_go_s, math.sqrt(2.0 * 500.0 / g), rel_tol=5e-3)
    assert math.isclose(-float(prediction.ignition.pos_ned_m[2]), 500.0, abs_tol=2.0)
    assert math.isclose(prediction.impact.time_to_go_s, math.sqrt(2.0 * 1000.0 / g), rel_tol=5e-3)


def test_no_ignition_when_the_margin_never_turns() -> None:
    prediction = predict(MODEL, nav(1000.0), True, ignition_margin=lambda p, v: -1.0)
    assert prediction.ignition is None


def test_the_prediction_sliced_over_frames_is_the_prediction_at_once() -> None:
    """The executive advances the predictor a slice a frame: the answers it publishes at the end are the ones a
    single call gives, bit for bit, and none before the end. A 60 s coast of 0.5 s steps is 120 steps: two
    impact slices; the steering's 40 steps are four more, with one slice between them and the curve."""
    start = nav(9000.0, (40.0, -5.0, 250.0), pos_ne_m=(-1500.0, 30.0))
    whole = Guidance(MODEL, ParamStore())
    whole.update_impact(start, fins_out=True)
    sliced = Guidance(MODEL, ParamStore())
    job = sliced.impact_job(start, fins_out=True)
    slices = 0
    for _ in job:
        slices += 1
        assert sliced.impact_ned_m is None and sliced.steering is None
    assert whole.impact_ned_m is not None and whole.steering is not None and sliced.steering is not None
    np.testing.assert_array_equal(sliced.impact_ned_m, whole.impact_ned_m)
    np.testing.assert_array_equal(sliced.steering.response, whole.steering.response)
    np.testing.assert_array_equal(sliced.steering.pos_ned_m, whole.steering.pos_ned_m)
    impact_steps = math.ceil(predict(MODEL, start, True).impact.time_to_go_s / 0.5)
    expected = math.ceil(impact_steps / IMPACT_SLICE_STEPS) + math.ceil(STEER_MAX_STEPS / STEER_SLICE_STEPS)
    assert slices + 1 == expected  # the last slice ends the job instead of yielding


@settings(max_examples=200, deadline=None)
@given(alt_m=st.floats(0.0, 86_000.0))
def test_density_table_follows_the_standard_atmosphere(alt_m: float) -> None:
    """Log-linear between the table's heights: within 1.6 % of the plant's US76 everywhere below 86 km."""
    assert abs(air_density_kg_m3(alt_m) / us76(alt_m).density_kg_m3 - 1.0) < 0.016


@settings(max_examples=200, deadline=None)
@given(alt_m=st.floats(-1_000.0, 150_000.0))
def test_the_density_of_one_altitude_is_the_arrays_to_the_bit(alt_m: float) -> None:
    """The predictor's coasts take the scalar density, the landing burn's nodes the array one: the same
    interpolation, so they cannot disagree by a rounding (below the deck, in the table, above it)."""
    assert air_density_kg_m3(alt_m) == float(air_density_array(np.array([alt_m]))[0])


@settings(max_examples=100, deadline=None)
@given(tilt_deg=st.floats(0.0, 30.0), roll_deg=st.floats(-180.0, 180.0), yaw_deg=st.floats(-180.0, 180.0))
def test_lowest_foot_of_a_tilted_stage(tilt_deg: float, roll_deg: float, yaw_deg: float) -> None:
    """The base sits x_cm cos(tilt) below the centre of mass; with four legs 90 deg apart the lowest foot hangs
    r sin(tilt) cos(d) below it, d the tilt's azimuth from the nearest leg (at most 45 deg). The roll about
    the stage's axis turns the legs against the tilt; the heading does not matter."""
    tilt = math.radians(tilt_deg)
    q = quat_from_euler_rad(math.radians(roll_deg), math.pi / 2.0 - tilt, math.radians(yaw_deg))
    n = nav(100.0, q=q)
    nearest = math.radians(abs((roll_deg + 45.0) % 90.0 - 45.0))
    expected = 100.0 - 15.0 * math.cos(tilt) - 9.0 * math.sin(tilt) * math.cos(nearest)
    assert math.isclose(n.lowest_foot_height_m(9.0), expected, abs_tol=1e-9)
    assert math.isclose(n.lowest_foot_height_m(0.0), 100.0 - 15.0 * math.cos(tilt), abs_tol=1e-9)


def test_measured_drag_scale_converges_and_is_bounded() -> None:
    """Accelerometers feeling 1.2 times the modelled drag bring the scale to 1.2; 5 times is held at the
    largest ratio believed (1.5)."""
    for felt_ratio, expected in ((1.2, 1.2), (5.0, 1.5)):
        g = Guidance(MODEL, ParamStore())
        probe = nav(5000.0, (0.0, 0.0, 200.0))
        drag = g.drag_n(probe, scaled=False) / probe.mass_kg
        felt = nav(5000.0, (0.0, 0.0, 200.0), specific_force=(0.0, 0.0, -felt_ratio * drag))
        for _ in range(3000):  # 30 s at 100 Hz, fifteen time constants
            g.observe_drag(felt, 0.01)
        assert math.isclose(g.drag_scale, expected, rel_tol=1e-3)


def test_terminal_hold_creeps_back_no_faster_than_its_cap() -> None:
    """A stage 23 m off, at rest, in still air: it is sent back at the capped creep, so the sideways speed it is
    steered to (where the commanded push vanishes) is GDN_TERM_VMAX, not the 1.9 m/s of a plain position gain."""
    params = ParamStore()
    g = Guidance(MODEL, params)
    vmax = params["GDN_TERM_VMAX"]
    off = nav(30.0, pos_ne_m=(0.0, -23.0))
    lean = g._terminal_hold(off, 9.8, 15.0)
    assert lean[1] > 0.0 and abs(lean[0]) < 1e-12  # towards the target (east)
    moving = nav(30.0, vel=(0.0, vmax, 0.0), pos_ne_m=(0.0, -23.0))
    np.testing.assert_allclose(g._terminal_hold(moving, 9.8, 15.0), 0.0, atol=1e-12)


def test_terminal_hold_leans_into_a_crosswind_early_while_it_may() -> None:
    """A push east stronger than the lean the deck allows: the hold leans west beyond the push while the
    tilt limit is wide, banking the speed it will lose near the deck (landing_burn clips it to the limit)."""
    params = ParamStore()
    g = Guidance(MODEL, params)
    vertical = 12.0
    deck_reach = math.tan(g.tilt_limit_rad(0.0)) * vertical
    g._lateral_disturbance = np.array([0.0, 1.2 * deck_reach])
    over = nav(55.0)
    height = 40.0
    lean = g._terminal_hold(over, vertical, height) * vertical
    reach = math.tan(g.tilt_limit_rad(height)) * vertical
    assert lean[1] < -1.2 * deck_reach  # more than the push: upwind speed banked
    # The speed change asked over the time left is what the push takes away and no more.
    time_to_go, total, _ = g._terminal_reach(height, over.mass_kg, vertical)
    assert math.isclose(-lean[1], reach * 1.2 * deck_reach * time_to_go / total, rel_tol=1e-9)


def test_the_lean_limit_is_down_to_its_last_degrees_before_the_deck() -> None:
    """The limit shrinks from GDN_MAX_TILT to GDN_FINAL_TILT over GDN_TILT_H_M, and has done so
    GDN_UPRIGHT_H_M above the deck: the attitude loop gets those metres to catch up before touchdown."""
    params = ParamStore()
    g = Guidance(MODEL, params)
    final, top = math.radians(params["GDN_FINAL_TILT"]), math.radians(params["GDN_MAX_TILT"])
    upright, span = params["GDN_UPRIGHT_H_M"], params["GDN_TILT_H_M"]
    assert upright > 0.0
    for height in (0.0, 0.5 * upright, upright):
        assert g.tilt_limit_rad(height) == final
    # Linear in between (1e-12: round-off of the share), and the widest from there up.
    assert math.isclose(g.tilt_limit_rad(upright + 0.5 * span), 0.5 * (final + top), rel_tol=1e-12)
    assert math.isclose(g.tilt_limit_rad(upright + span), top, rel_tol=1e-12)
    assert g.tilt_limit_rad(upright + 10.0 * span) == top


@settings(max_examples=60, deadline=None)
@given(
    fall_m_s=st.floats(0.0, 200.0),
    wind_n=st.floats(-15.0, 15.0),
    wind_e=st.floats(-15.0, 15.0),
    alt_m=st.floats(0.0, 3000.0),
)
def test_the_wind_push_is_the_plants_body_force_on_an_upright_stage(
    fall_m_s: float, wind_n: float, wind_e: float, alt_m: float
) -> None:
    """The FSW's model of the push and the plant's eq. 20 read the same vehicle file: on an upright stage with
    no horizontal speed they must agree (to round-off), at every flow angle the landing burn meets."""
    mission = make_mission("f9_downrange")
    g = Guidance(MODEL, ParamStore())
    g.wind.wind_ne_m_s = np.array([wind_n, wind_e])
    mass = 30_000.0
    push = g.wind_push_m_s2(np.array([alt_m]), np.array([fall_m_s]), np.array([mass]))[0]
    # Upright: body x is up, y east, z north; the stage's velocity relative to the air is (0, 0, fall) - wind.
    density = float(air_density_array(np.array([alt_m]))[0])
    _fx, fy, fz, *_ = BodyAeroModel(mission.vehicle.aero).wrench(-fall_m_s, -wind_e, -wind_n, density, 15.0)
    np.testing.assert_allclose(push, [fz / mass, fy / mass], rtol=1e-9, atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    fall_m_s=st.one_of(st.floats(-5.0, 300.0), st.just(0.0), st.just(-0.0)),
    wind_n=st.one_of(st.floats(-25.0, 25.0), st.just(0.0)),
    wind_e=st.one_of(st.floats(-25.0, 25.0), st.just(0.0)),
    alt_m=st.floats(-100.0, 80_000.0),
    mass=st.floats(20_000.0, 450_000.0),
)
def test_the_push_of_one_row_in_floats_is_the_arrays_to_the_bit(
    fall_m_s: float, wind_n: float, wind_e: float, alt_m: float, mass: float
) -> None:
    """`_crossflow_push_at` restates `_crossflow` for one row: every flow angle (lift ramp, fit, broadside),
    calm air, and a stage rising (no fall), must give the array version's bits."""
    g = Guidance(MODEL, ParamStore())
    g.wind.wind_ne_m_s = np.array([wind_n, wind_e])
    rows = g.wind_push_m_s2(np.array([alt_m]), np.array([fall_m_s]), np.array([mass]))[0]
    one = np.array(g._crossflow_push_at(alt_m, fall_m_s, mass))
    assert one.tobytes() == rows.tobytes()


def test_the_gate_asks_for_upwind_speed_only_beyond_what_the_hold_can_do() -> None:
    g = Guidance(MODEL, ParamStore())
    mass = 30_000.0
    # In still air and with no residual the hold needs nothing of the gate.
    for v in g.gate_handover(np.zeros(2), mass):
        np.testing.assert_array_equal(v, 0.0)
    gate = g.params["GDN_GATE_H_M"]
    speed = g.speed_profile_m_s(gate + g.params["GDN_DECK_MARGIN"], mass)
    vertical = g.vertical_specific_force_m_s2(gate, speed, mass)
    dt, reach, _ = g._terminal_profile(gate, mass, vertical, np.zeros(2))
    allowed = g.params["GDN_TERM_SHARE"] * float((reach * dt).sum()) / float(dt.sum())  # as a steady push
    # A steady push east just inside the hold's share: nothing; beyond it, the excess as speed west, and
    # the stage starts east of the target by as far as the hold carries it back.
    inside = g.gate_handover(np.array([0.0, 0.99 * allowed]), mass)
    np.testing.assert_array_equal(inside[1], 0.0)
    end_pos, end_vel = g.gate_handover(np.array([0.0, 1.5 * allowed]), mass)
    excess = 0.5 * allowed * float(dt.sum())
    np.testing.assert_allclose(end_vel, [0.0, -excess], rtol=1e-9, atol=1e-12)
    assert end_pos[0] == 0.0 and end_pos[1] > 0.0
    # The hold's speed goes from the excess westwards to zero: it carries the stage west all the way, and
    # not as far as the excess would over the whole hold.
    assert 0.0 < end_pos[1] < excess * float(dt.sum())


@settings(max_examples=60, deadline=None)
@given(fall_m_s=st.floats(1.0, 150.0), wind_m_s=st.floats(0.5, 15.0), alt_m=st.floats(0.0, 2000.0))
def test_the_leans_own_push_is_the_plants_slope_into_the_wind(fall_m_s: float, wind_m_s: float, alt_m: float) -> None:
    """`wind_push_slope_m_s2` against the plant's eq. 20: lean the body into the wind by a small angle either
    way and difference its push downwind."""
    mission = make_mission("f9_downrange")
    g = Guidance(MODEL, ParamStore())
    g.wind.wind_ne_m_s = np.array([0.0, wind_m_s])  # the air moves east: upwind is west
    body = BodyAeroModel(mission.vehicle.aero)
    density = float(air_density_array(np.array([alt_m]))[0])

    def push_east(lean_rad: float) -> float:
        s, c = math.sin(lean_rad), math.cos(lean_rad)
        # Body x (nose) tilted west by the lean, y across it in the east-down plane, z north.
        x_b, y_b = np.array([0.0, -s, -c]), np.array([0.0, c, -s])
        air = np.array([0.0, -wind_m_s, fall_m_s])  # the stage's velocity relative to the air, NED
        fx, fy, _fz, *_ = body.wrench(float(x_b @ air), float(y_b @ air), 0.0, density, 15.0)
        return float(fx * x_b[1] + fy * y_b[1]) / 30_000.0

    angle = math.atan2(wind_m_s, fall_m_s)
    step = 1e-5
    # Away from the lift ramps' kinks at 15 and 75 deg, where the slope has no single value.
    assume(abs(angle - math.radians(15.0)) > 10 * step and abs(angle - math.radians(75.0)) > 10 * step)
    slope = (push_east(step) - push_east(-step)) / (2.0 * step)
    mine = float(g.wind_push_slope_m_s2(np.array([alt_m]), np.array([fall_m_s]), np.array([30_000.0]))[0])
    # 1e-6 relative: the central difference's error over 1e-5 rad; the two models are otherwise the same.
    assert mine == pytest.approx(slope, rel=1e-6, abs=1e-9)


@given(
    st.lists(st.floats(allow_nan=True, allow_infinity=True, width=64), min_size=2, max_size=3),
)
def test_the_guidance_norm_is_numpys_to_the_bit(values: list[float]) -> None:
    """`vector_norm` stands in for np.linalg.norm in the cycle: the same double for every vector, overflow included."""
    v = np.array(values)
    with np.errstate(all="ignore"):
        expected = float(np.linalg.norm(v))
    got = guidance.vector_norm(v)
    assert got == expected or (math.isnan(got) and math.isnan(expected))
