"""fsw/thesis_pitch.py's pure parts: the pitch profile's shape, the braking curves, the velocity loop's limits,
and which flight software an actuator model gets."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fsw.flight_software import FlightSoftware
from fsw.params import ParamStore
from fsw.thesis_pitch import (
    PitchProfile,
    ThesisPitchSoftware,
    VelocityGains,
    braking_curve,
    build_flight_software,
    pitch_axis_ned,
    velocity_accel_cmd_ned,
)
from tests.conftest import make_mission

RAD = math.radians


def default_profile(theta0_deg: float = 45.0) -> PitchProfile:
    return PitchProfile.from_params(RAD(theta0_deg), ParamStore())


def test_profile_corners_follow_the_rates_and_the_hold() -> None:
    # Defaults: 45 -> 178 at 1 deg/s (133 s), 5 s hold, 178 -> 90 at 1 deg/s (88 s).
    up, hold, down = default_profile().corners_s
    assert up == pytest.approx(133.0)
    assert hold == pytest.approx(138.0)
    assert down == pytest.approx(226.0)


@pytest.mark.parametrize(
    ("t_s", "setpoint_deg", "rate_deg_s"),
    [
        (0.0, 45.0, 0.0),  # at separation: theta0
        (66.5, 111.5, 1.0),  # halfway up
        (135.0, 178.0, 0.0),  # the hold just under 180
        (182.0, 134.0, -1.0),  # halfway down
        (226.0, 90.0, 0.0),  # vertical from here on
        (500.0, 90.0, 0.0),
    ],
)
def test_profile_values(t_s: float, setpoint_deg: float, rate_deg_s: float) -> None:
    setpoint, rate = default_profile().at(t_s)
    assert math.degrees(setpoint) == pytest.approx(setpoint_deg, abs=1e-9)
    assert math.degrees(rate) == pytest.approx(rate_deg_s, abs=1e-12)


def test_profile_is_continuous_never_above_the_peak_and_its_rate_is_its_slope() -> None:
    profile = default_profile()
    t = np.arange(0.0, 300.0, 0.01)
    values = np.array([profile.at(float(s))[0] for s in t])
    rates = np.array([profile.at(float(s))[1] for s in t])
    assert np.max(np.abs(np.diff(values))) <= RAD(1.0) * 0.01 + 1e-12  # no jump anywhere, corners included
    assert np.max(values) <= RAD(178.0) + 1e-12
    slope = np.diff(values) / 0.01
    inside = np.abs(np.diff(rates)) == 0.0  # away from the corners the reported rate is the slope
    assert np.allclose(slope[inside], rates[:-1][inside], atol=1e-9)


def test_profile_from_above_the_peak_skips_the_ramp_up() -> None:
    profile = default_profile(theta0_deg=179.0)
    assert profile.corners_s[0] == 0.0
    assert math.degrees(profile.at(1.0)[0]) == pytest.approx(178.0)


def test_pitch_axis_is_the_thesis_pitch() -> None:
    n, e, d = pitch_axis_ned(RAD(178.0), 0.0)
    assert math.degrees(math.atan2(-d, n)) == pytest.approx(178.0)
    assert e == pytest.approx(0.0)
    assert pitch_axis_ned(RAD(90.0), 1.0)[2] == pytest.approx(-1.0)


def test_braking_curve_stops_on_the_goal_at_its_deceleration() -> None:
    speed, decel = braking_curve(225_000.0, 10.0, 0.2)
    assert speed == pytest.approx(math.sqrt(2.0 * 10.0 * 225_000.0))  # 2121.3 m/s: thesis_pitch's start
    assert decel == 10.0
    near, near_decel = braking_curve(1.0, 10.0, 0.2)  # linear near the goal: 0.2 m/s at 1 m
    assert near == pytest.approx(0.2)
    assert near_decel == pytest.approx(0.04)
    assert braking_curve(0.0, 10.0, 0.2) == (0.0, 0.0)
    assert braking_curve(-5.0, 10.0, 0.2) == (0.0, 0.0)


def test_velocity_loop_never_pushes_down_and_keeps_the_dynamic_pressure() -> None:
    gains = VelocityGains.from_params(ParamStore())
    # Climbing at 707 m/s far above the profile: the descent it wants is fast, but only gravity may give it.
    climbing = velocity_accel_cmd_ned(np.zeros(3), np.array((0.0, 0.0, -707.0)), 80_000.0, 1.8e-5, 9.57, gains)
    assert climbing[2] == pytest.approx(9.57)
    # Sea-level air, 2 kPa: the descent is held to sqrt(2 q / rho) = 57.1 m/s (the curve at 3 km allows 110),
    # so 100 m/s down is braked by the speed loop alone: 0.5 /s x (57.1 - 100) m/s.
    cap = math.sqrt(2.0 * 2000.0 / 1.225)
    fast = velocity_accel_cmd_ned(np.zeros(3), np.array((0.0, 0.0, 100.0)), 3000.0, 1.225, 9.8, gains)
    assert fast[2] == pytest.approx(gains.k_vel_per_s * (cap - 100.0))
    on_cap = velocity_accel_cmd_ned(np.zeros(3), np.array((0.0, 0.0, cap)), 3000.0, 1.225, 9.8, gains)
    assert on_cap[2] == pytest.approx(0.0, abs=1e-9)


def test_velocity_loop_brakes_towards_the_target() -> None:
    gains = VelocityGains.from_params(ParamStore())
    # 225 km short of the target at the curve's own speed: the curve's deceleration, nothing more.
    accel = velocity_accel_cmd_ned(
        np.array((-225_000.0, 0.0, -80_000.0)), np.array((2121.3203, 0.0, 0.0)), 80_000.0, 1.8e-5, 9.57, gains
    )
    assert accel[0] == pytest.approx(-10.0, abs=1e-3)
    assert accel[1] == pytest.approx(0.0)


def test_each_actuator_model_gets_its_flight_software() -> None:
    wrench = make_mission("thesis_pitch")
    assert isinstance(build_flight_software(wrench, ParamStore()), ThesisPitchSoftware)
    full = build_flight_software(make_mission("terminal_descent"), ParamStore())
    assert type(full) is FlightSoftware
    with pytest.raises(ValueError, match="ideal_wrench"):
        FlightSoftware(wrench, ParamStore())
