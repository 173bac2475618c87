"""Leg contact with the deck and its classification (landed, crashed, tipped) from the truth at contact."""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Literal

from booster.frames import Quat, rotation_matrix, tilt_rad
from booster.mission import TouchdownLimits

Outcome = Literal["landed", "crashed", "tipped", "timeout", "aborted", "error"]
_LEG_AZIMUTHS_RAD = tuple(math.radians(a) for a in (0.0, 90.0, 180.0, 270.0))


@dataclass(frozen=True, slots=True)
class Touchdown:
    """The touchdown figures of DESIGN.md's report, plus the outcome they imply."""

    outcome: Outcome
    outcome_reason: str
    time_s: float
    vertical_speed_m_s: float
    horizontal_speed_m_s: float
    tilt_deg: float
    angular_rate_deg_s: float
    miss_distance_m: float
    propellant_remaining_kg: float

    def as_dict(self) -> dict[str, object]:
        return asdict(self)


def lowest_point_alt_m(
    pos_ned_m: tuple[float, float, float],
    q: Quat,
    x_cm_m: float,
    length_m: float,
    foot_radius_m: float,
    skirt_radius_m: float,
) -> tuple[float, bool]:
    """Altitude of the lowest point of the stage, and whether it is a foot.

    Candidates: the four feet (foot_radius_m = 0 when the legs are stowed), the engine-skirt rim and the
    nose. The stage lands only if a foot touches first.
    """
    r20, r21, r22 = rotation_matrix(q)[2]
    x_base = -x_cm_m  # the base, in body x from the centre of mass
    down_cm = pos_ned_m[2]
    lowest_foot = math.inf
    lowest_other = -(down_cm + r20 * (length_m - x_cm_m))  # the nose
    for azimuth in _LEG_AZIMUTHS_RAD:
        c, s = math.cos(azimuth), math.sin(azimuth)
        skirt = -(down_cm + r20 * x_base + r21 * skirt_radius_m * c + r22 * skirt_radius_m * s)
        lowest_other = min(lowest_other, skirt)
        if foot_radius_m > 0.0:
            foot = -(down_cm + r20 * x_base + r21 * foot_radius_m * c + r22 * foot_radius_m * s)
            lowest_foot = min(lowest_foot, foot)
    # A foot reaches below the skirt only when deployed; ties go to the foot (it is what stands on the deck).
    if lowest_foot <= lowest_other:
        return lowest_foot, True
    return lowest_other, False


def classify(
    *,
    time_s: float,
    vel_ned_m_s: tuple[float, float, float],
    pos_ned_m: tuple[float, float, float],
    q: Quat,
    omega_b_rad_s: tuple[float, float, float],
    propellant_kg: float,
    legs_deployed: bool,
    foot_first: bool,
    limits: TouchdownLimits,
    deck_radius_m: float,
) -> Touchdown:
    vertical = vel_ned_m_s[2]
    horizontal = math.hypot(vel_ned_m_s[0], vel_ned_m_s[1])
    tilt = math.degrees(tilt_rad(q))
    rate = math.degrees(math.sqrt(sum(w * w for w in omega_b_rad_s)))
    miss = math.hypot(pos_ned_m[0], pos_ned_m[1])
    outcome: Outcome
    if miss > deck_radius_m:
        outcome, reason = (
            "crashed",
            f"missed the deck: {miss:.1f} m from the target, deck radius {deck_radius_m} m",
        )
    elif not legs_deployed:
        outcome, reason = "crashed", "touched down with the legs not deployed"
    elif not foot_first:
        outcome, reason = "crashed", "the stage body hit the deck before a foot"
    elif vertical > limits.max_vertical_speed_m_s:
        outcome = "crashed"
        reason = f"vertical speed {vertical:.2f} m/s over the {limits.max_vertical_speed_m_s} m/s limit"
    elif horizontal > limits.max_horizontal_speed_m_s:
        outcome = "crashed"
        reason = f"horizontal speed {horizontal:.2f} m/s over the {limits.max_horizontal_speed_m_s} m/s limit"
    elif tilt > limits.max_tilt_deg:
        outcome, reason = "tipped", f"tilt {tilt:.1f} deg over the {limits.max_tilt_deg} deg limit"
    elif rate > limits.max_angular_rate_deg_s:
        outcome = "tipped"
        reason = f"angular rate {rate:.1f} deg/s over the {limits.max_angular_rate_deg_s} deg/s limit"
    else:
        outcome, reason = "landed", "all touchdown figures within the limits"
    return Touchdown(
        outcome=outcome,
        outcome_reason=reason,
        time_s=time_s,
        vertical_speed_m_s=vertical,
        horizontal_speed_m_s=horizontal,
        tilt_deg=tilt,
        angular_rate_deg_s=rate,
        miss_distance_m=miss,
        propellant_remaining_kg=propellant_kg,
    )
