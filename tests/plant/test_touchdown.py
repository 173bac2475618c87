"""plant.touchdown: the outcome and its reason from the truth at contact; the lowest point of the stage."""

from __future__ import annotations

import math
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.frames import Quat, quat_from_euler_rad
from booster.mission import TouchdownLimits
from plant.touchdown import Touchdown, classify, lowest_point_alt_m
from tests.conftest import make_mission

MISSION = make_mission("terminal_descent")
LIMITS: TouchdownLimits = MISSION.touchdown_limits  # 2 m/s down, 1 m/s across, 5 deg, 5 deg/s
DECK_RADIUS_M = MISSION.target.deck_radius_m  # 26 m
VERTICAL: Quat = quat_from_euler_rad(0.0, math.pi / 2.0, 0.0)  # nose up, engines on the deck
LENGTH_M = MISSION.vehicle.length_m
FOOT_M = MISSION.vehicle.legs.footprint_radius_m
SKIRT_M = MISSION.vehicle.legs.stowed_radius_m
# lowest_point_alt_m is a few products of unit-quaternion terms with lengths under 50 m: 1e-9 m is ample.
GEOMETRY_TOL_M = 1e-9


def _classify(**changes: Any) -> Touchdown:
    """A nominal soft landing (everything inside the limits) with `changes` applied."""
    args: dict[str, Any] = {
        "time_s": 42.0,
        "vel_ned_m_s": (0.3, -0.4, 1.2),
        "pos_ned_m": (3.0, 4.0, 0.0),
        "q": VERTICAL,
        "omega_b_rad_s": (0.0, 0.0, 0.0),
        "propellant_kg": 1234.5,
        "legs_deployed": True,
        "foot_first": True,
        "limits": LIMITS,
        "deck_radius_m": DECK_RADIUS_M,
    }
    args.update(changes)
    return classify(**args)


def test_limits_are_the_ones_the_cases_assume() -> None:
    assert (LIMITS.max_vertical_speed_m_s, LIMITS.max_horizontal_speed_m_s) == (2.0, 1.0)
    assert (LIMITS.max_tilt_deg, LIMITS.max_angular_rate_deg_s) == (5.0, 5.0)
    assert DECK_RADIUS_M == 26.0


def test_landed_with_its_figures() -> None:
    result = _classify()
    assert result.outcome == "landed"
    assert "within the limits" in result.outcome_reason
    assert result.time_s == 42.0
    assert result.vertical_speed_m_s == 1.2
    # hypot(0.3, 0.4) = 0.5 and hypot(3, 4) = 5, exact up to a rounding of the square root.
    assert math.isclose(result.horizontal_speed_m_s, 0.5, rel_tol=1e-12)
    assert math.isclose(result.miss_distance_m, 5.0, rel_tol=1e-12)
    # acos(1 - 2.2e-16) = 2.1e-8 rad = 1.2e-6 deg: one rounding in the quaternion; 1e-5 deg covers it.
    assert result.tilt_deg == pytest.approx(0.0, abs=1e-5)
    assert result.angular_rate_deg_s == 0.0
    assert result.propellant_remaining_kg == 1234.5
    assert result.as_dict()["outcome"] == "landed"


@pytest.mark.parametrize(
    ("changes", "outcome", "needles"),
    [
        ({"vel_ned_m_s": (0.0, 0.0, 3.25)}, "crashed", ("vertical speed", "3.25", "2.0")),
        ({"vel_ned_m_s": (1.2, -0.9, 1.0)}, "crashed", ("horizontal speed", "1.50", "1.0")),
        ({"legs_deployed": False}, "crashed", ("legs not deployed",)),
        ({"foot_first": False}, "crashed", ("body hit the deck",)),
        ({"pos_ned_m": (30.0, -40.0, 0.0)}, "crashed", ("missed the deck", "50.0", "26.0")),
        ({"q": quat_from_euler_rad(0.0, math.radians(82.0), 0.0)}, "tipped", ("tilt", "8.0", "5.0")),
        ({"q": quat_from_euler_rad(0.0, math.radians(90.0), math.radians(40.0))}, "landed", ()),
        ({"omega_b_rad_s": (0.0, 0.1, 0.0)}, "tipped", ("angular rate", "5.7", "5.0")),
        # |(0.06, 0, 0.07)| = 0.0922 rad/s = 5.28 deg/s: roll and yaw rates count as well as pitch.
        ({"omega_b_rad_s": (0.06, 0.0, 0.07)}, "tipped", ("angular rate", "5.3")),
    ],
    ids=[
        "vertical",
        "horizontal",
        "legs_stowed",
        "body_first",
        "off_deck",
        "tilt",
        "yaw_is_not_tilt",
        "rate",
        "roll_and_yaw_rate",
    ],
)
def test_outcome_and_reason(changes: dict[str, Any], outcome: str, needles: tuple[str, ...]) -> None:
    result = _classify(**changes)
    assert result.outcome == outcome, result.outcome_reason
    for needle in needles:
        assert needle in result.outcome_reason, (needle, result.outcome_reason)


def test_rate_just_inside_the_limit_lands() -> None:
    # 0.087 rad/s = 4.985 deg/s: inside the 5 deg/s limit.
    assert _classify(omega_b_rad_s=(0.0, 0.087, 0.0)).outcome == "landed"


def test_vertical_speed_reported_is_the_down_velocity() -> None:
    result = _classify(vel_ned_m_s=(0.0, 0.0, 7.5))
    assert result.vertical_speed_m_s == 7.5
    assert "7.50 m/s" in result.outcome_reason


@settings(max_examples=60, deadline=None)
@given(
    down=st.floats(0.0, 10.0),
    north=st.floats(-0.7, 0.7),
    east=st.floats(-0.7, 0.7),
)
def test_speed_limits_decide_crashed_or_landed(down: float, north: float, east: float) -> None:
    result = _classify(vel_ned_m_s=(north, east, down))
    too_fast = down > LIMITS.max_vertical_speed_m_s or math.hypot(north, east) > LIMITS.max_horizontal_speed_m_s
    assert result.outcome == ("crashed" if too_fast else "landed"), result.outcome_reason


@settings(max_examples=60, deadline=None)
@given(tilt_deg=st.floats(0.0, 30.0), heading_deg=st.floats(-180.0, 180.0))
def test_tilt_from_the_quaternion(tilt_deg: float, heading_deg: float) -> None:
    q = quat_from_euler_rad(0.0, math.radians(90.0 - tilt_deg), math.radians(heading_deg))
    result = _classify(q=q)
    # acos near 1 loses about half the digits (1.2e-6 deg at zero tilt): 1e-5 deg is above that.
    assert result.tilt_deg == pytest.approx(tilt_deg, abs=1e-5)
    if tilt_deg > LIMITS.max_tilt_deg + 1e-5:
        assert result.outcome == "tipped"
    elif tilt_deg < LIMITS.max_tilt_deg - 1e-5:
        assert result.outcome == "landed"


def test_off_deck_takes_precedence_over_everything() -> None:
    result = _classify(pos_ned_m=(27.0, 0.0, 0.0), legs_deployed=False, vel_ned_m_s=(0.0, 0.0, 30.0))
    assert result.outcome == "crashed"
    assert "missed the deck" in result.outcome_reason


# --- the lowest point ---------------------------------------------------------------------------------------
@settings(max_examples=60, deadline=None)
@given(h=st.floats(0.5, 5000.0), x_cm=st.floats(5.0, 40.0))
def test_vertical_stage_stands_on_its_feet_at_h_minus_x_cm(h: float, x_cm: float) -> None:
    alt, is_foot = lowest_point_alt_m((0.0, 0.0, -h), VERTICAL, x_cm, LENGTH_M, FOOT_M, SKIRT_M)
    assert is_foot
    assert alt == pytest.approx(h - x_cm, abs=GEOMETRY_TOL_M)


@settings(max_examples=60, deadline=None)
@given(h=st.floats(0.5, 5000.0), x_cm=st.floats(5.0, 40.0))
def test_vertical_stage_with_stowed_legs_rests_on_the_skirt(h: float, x_cm: float) -> None:
    alt, is_foot = lowest_point_alt_m((0.0, 0.0, -h), VERTICAL, x_cm, LENGTH_M, 0.0, SKIRT_M)
    assert not is_foot
    assert alt == pytest.approx(h - x_cm, abs=GEOMETRY_TOL_M)


def test_horizontal_position_does_not_change_the_altitude() -> None:
    alt, is_foot = lowest_point_alt_m((120.0, -80.0, -30.0), VERTICAL, 16.0, LENGTH_M, FOOT_M, SKIRT_M)
    assert is_foot
    assert alt == pytest.approx(14.0, abs=GEOMETRY_TOL_M)


def test_horizontal_stage_with_stowed_legs_rests_on_the_skirt() -> None:
    level = quat_from_euler_rad(0.0, 0.0, 0.0)  # body x north, body z down
    alt, is_foot = lowest_point_alt_m((0.0, 0.0, -10.0), level, 16.0, LENGTH_M, 0.0, SKIRT_M)
    assert not is_foot
    # The skirt rim at body +z is one skirt radius below the axis (the axis is at 10 m).
    assert alt == pytest.approx(10.0 - SKIRT_M, abs=GEOMETRY_TOL_M)


def test_horizontal_stage_with_deployed_legs_is_on_a_foot() -> None:
    level = quat_from_euler_rad(0.0, 0.0, 0.0)
    alt, is_foot = lowest_point_alt_m((0.0, 0.0, -10.0), level, 16.0, LENGTH_M, FOOT_M, SKIRT_M)
    assert is_foot
    assert alt == pytest.approx(10.0 - FOOT_M, abs=GEOMETRY_TOL_M)


def test_nose_down_stage_hits_with_the_nose_even_with_legs_out() -> None:
    nose_down = quat_from_euler_rad(0.0, -math.pi / 2.0, 0.0)
    alt, is_foot = lowest_point_alt_m((0.0, 0.0, -100.0), nose_down, 16.0, LENGTH_M, FOOT_M, SKIRT_M)
    assert not is_foot
    assert alt == pytest.approx(100.0 - (LENGTH_M - 16.0), abs=GEOMETRY_TOL_M)


@settings(max_examples=60, deadline=None)
@given(tilt_deg=st.floats(0.5, 60.0), heading_deg=st.floats(-180.0, 180.0))
def test_tilted_stage_the_lowest_foot_drops_by_r_sin_tilt(tilt_deg: float, heading_deg: float) -> None:
    # With zero roll the tilt is about body y, so the foot on body +z (azimuth 90 deg) is straight downhill.
    q = quat_from_euler_rad(0.0, math.radians(90.0 - tilt_deg), math.radians(heading_deg))
    h, x_cm = 50.0, 16.0
    alt, is_foot = lowest_point_alt_m((0.0, 0.0, -h), q, x_cm, LENGTH_M, FOOT_M, SKIRT_M)
    tilt = math.radians(tilt_deg)
    assert is_foot
    assert alt == pytest.approx(h - x_cm * math.cos(tilt) - FOOT_M * math.sin(tilt), abs=GEOMETRY_TOL_M)


@settings(max_examples=200, deadline=None)
@given(
    roll_deg=st.floats(-180.0, 180.0),
    pitch_deg=st.floats(-90.0, 90.0),
    yaw_deg=st.floats(-180.0, 180.0),
    x_cm_share=st.floats(0.0, 1.0),
    legs_out=st.booleans(),
)
def test_no_point_of_the_stage_reaches_below_its_length_plus_leg_span(
    roll_deg: float, pitch_deg: float, yaw_deg: float, x_cm_share: float, legs_out: bool
) -> None:
    """The bound the plant skips the contact test under (Plant._reach_m): with the centre of mass higher than
    the length plus the legs' span, whatever the attitude, the lowest point is above the deck."""
    q = quat_from_euler_rad(math.radians(roll_deg), math.radians(pitch_deg), math.radians(yaw_deg))
    reach = LENGTH_M + max(FOOT_M, SKIRT_M)
    alt, _ = lowest_point_alt_m(
        (0.0, 0.0, -reach), q, x_cm_share * LENGTH_M, LENGTH_M, FOOT_M if legs_out else 0.0, SKIRT_M
    )
    assert alt >= 0.0
