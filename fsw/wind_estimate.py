"""The horizontal wind, from what the accelerometers feel across the stage's axis.

An engines-first stage falling near the vertical feels the air's crossflow as a normal force: per unit mass,
f_perp = -k_n v_air_perp with k_n = rho |v_air| S_N / (2 m), where S_N is the body's normal-force area per
radian of angle of attack (the lift ramp's slope plus CD0, the vehicle file's coefficients) and v_air_perp the
air-relative velocity across the axis. So the crossflow the air has is -f_perp / k_n, and the wind across the
axis is what the inertial velocity has beyond it. With the wind taken as horizontal, its two components follow
by least squares (well posed while the axis is near the vertical). The thrust's own share of the specific force
is taken out first (its direction includes the gimbal). The grid fins' lift is left out: the attitude loop
trims them to the moment it needs, and the force that comes with it is small.

The landing burn needs this before it lights: the air's push across a descent at 150 m/s is what carries a
stage 40 m downwind while its lean is weakest, and a plan that knows it from its first solve (and knows that
it fades as the burn slows) leans against it while the lean still works.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

MIN_GAIN_PER_S = 0.02  # below this crossflow gain (thin air, slow fall) the accelerometers' noise dominates
# Under thrust, a degree of error in the axis or the gimbal puts ~1.7 % of the thrust's specific force across the
# axis: the crossflow gain must stand well above it.
THRUST_ERROR_SHARE = 0.015
MAX_AXIS_TILT_RAD = math.radians(40.0)  # beyond this the plane across the axis is far from horizontal
MAX_WIND_M_S = 60.0  # an estimate beyond this is a model failure, not weather


@dataclass(frozen=True, slots=True)
class CrossflowSample:
    wind_ne_m_s: np.ndarray  # horizontal wind, north and east (where the air moves to)
    gain_per_s: float  # k_n: normal specific force per m/s of crossflow


def crossflow_gain_per_s(density_kg_m3: float, air_speed_m_s: float, normal_area_m2: float, mass_kg: float) -> float:
    """k_n of the module docstring."""
    return 0.5 * density_kg_m3 * air_speed_m_s * normal_area_m2 / mass_kg


def crossflow_wind(
    aero_specific_force_ned_m_s2: np.ndarray,
    vel_ned_m_s: np.ndarray,
    axis_ned: np.ndarray,
    gain_per_s: float,
    thrust_accel_m_s2: float = 0.0,
) -> CrossflowSample | None:
    """One sample of the horizontal wind from the aerodynamic specific force (the thrust's, of size
    `thrust_accel_m_s2`, removed), or None where it cannot be told (too little air against the thrust's
    uncertainty, the axis far from the vertical, or a result no weather gives)."""
    if not gain_per_s >= MIN_GAIN_PER_S + THRUST_ERROR_SHARE * thrust_accel_m_s2:
        return None
    x = axis_ned / float(np.linalg.norm(axis_ned))
    if abs(float(x[2])) < math.cos(MAX_AXIS_TILT_RAD):
        return None
    across = np.eye(3) - np.outer(x, x)
    f_perp = across @ aero_specific_force_ned_m_s2
    air_perp = -f_perp / gain_per_s
    wind_perp = across @ vel_ned_m_s - air_perp
    wind_ne, *_ = np.linalg.lstsq(across[:, :2], wind_perp, rcond=None)
    if not (np.all(np.isfinite(wind_ne)) and float(np.linalg.norm(wind_ne)) <= MAX_WIND_M_S):
        return None
    return CrossflowSample(wind_ne, gain_per_s)


class WindEstimator:
    """Low-passed crossflow samples; holds its last value where no sample can be taken."""

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self.wind_ne_m_s = np.zeros(2)
        self.samples = 0

    def update(self, sample: CrossflowSample | None, dt_s: float) -> None:
        if sample is None:
            return
        # A running mean until the filter's time constant is reached: one started at zero would read calm air for
        # its first seconds, and a first sample taken whole would keep its noise as long.
        blend = max(1.0 / (self.samples + 1), min(1.0, dt_s / self.tau_s))
        self.wind_ne_m_s = self.wind_ne_m_s + blend * (sample.wind_ne_m_s - self.wind_ne_m_s)
        self.samples += 1

    def reset(self) -> None:
        self.wind_ne_m_s = np.zeros(2)
        self.samples = 0
