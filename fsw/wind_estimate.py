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
    # In floats: numpy's per-call cost on 3-vectors (lstsq above all) was a tenth of a flight-software cycle.
    size = math.sqrt(float(axis_ned[0]) ** 2 + float(axis_ned[1]) ** 2 + float(axis_ned[2]) ** 2)
    xn, xe, xd = float(axis_ned[0]) / size, float(axis_ned[1]) / size, float(axis_ned[2]) / size
    if abs(xd) < math.cos(MAX_AXIS_TILT_RAD):
        return None
    f, v = aero_specific_force_ned_m_s2, vel_ned_m_s
    fn, fe, fd = float(f[0]), float(f[1]), float(f[2])
    vn, ve, vd = float(v[0]), float(v[1]), float(v[2])
    # Across the axis (I - x x^T): the force's part is the crossflow's, the velocity's less it the wind's.
    f_along, v_along = xn * fn + xe * fe + xd * fd, xn * vn + xe * ve + xd * vd
    bn = vn - xn * v_along + (fn - xn * f_along) / gain_per_s
    be = ve - xe * v_along + (fe - xe * f_along) / gain_per_s
    # The horizontal wind whose part across the axis is b, by least squares. b lies across the axis, so the
    # normal equations reduce to the projector's horizontal 2 x 2 block, whose determinant is xd^2.
    det = xd * xd
    wind_n = ((1.0 - xe * xe) * bn + xn * xe * be) / det
    wind_e = (xn * xe * bn + (1.0 - xn * xn) * be) / det
    if not (math.isfinite(wind_n) and math.isfinite(wind_e) and math.hypot(wind_n, wind_e) <= MAX_WIND_M_S):
        return None
    wind_ne = np.array((wind_n, wind_e))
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
