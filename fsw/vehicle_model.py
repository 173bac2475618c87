"""The flight software's own model of the stage and its environment.

Deliberately not the plant's: a coarse standard-atmosphere table (density and speed of sound) whatever
atmosphere the plant flies, small-angle actuator effectiveness, and mass from integrating the commanded thrust. Model
error between this and the plant is part of what the controllers must tolerate.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass

import numpy as np

from booster.mission import Mission

G0_M_S2 = 9.80665
FIN_AXIAL_COEFFICIENT = 0.2  # eq. 28: pressure + interference drag of one fin, the skin friction aside
# Density against altitude (m, kg/m^3): the US Standard Atmosphere 1976, tabulated coarsely and interpolated
# in its logarithm (within 1.6 % of the full model below 86 km). The thesis's exponential (eq. 22) is up to a
# third too thin at 8-16 km, which moved the predicted impact by a kilometre in the aero descent.
_DENSITY_ALT_M = (
    0.0, 1_000.0, 2_000.0, 3_000.0, 4_000.0, 5_000.0, 6_000.0, 8_000.0, 10_000.0, 12_000.0, 14_000.0,
    16_000.0, 18_000.0, 20_000.0, 22_000.0, 25_000.0, 30_000.0, 35_000.0, 40_000.0, 45_000.0, 50_000.0,
    55_000.0, 60_000.0, 65_000.0, 70_000.0, 75_000.0, 80_000.0, 86_000.0,
)  # fmt: skip
_DENSITY_KG_M3 = (
    1.225, 1.112, 1.007, 0.9093, 0.8193, 0.7364, 0.6601, 0.5258, 0.4135, 0.3119, 0.2279, 0.1665, 0.1216,
    0.08891, 0.06451, 0.04008, 0.01841, 0.008463, 0.003996, 0.001966, 0.001027, 0.0005681, 0.0003097,
    0.0001632, 8.283e-05, 3.992e-05, 1.846e-05, 6.958e-06,
)  # fmt: skip
_LOG_DENSITY = tuple(math.log(r) for r in _DENSITY_KG_M3)
_LOG_SLOPE = tuple(
    (_LOG_DENSITY[i + 1] - _LOG_DENSITY[i]) / (_DENSITY_ALT_M[i + 1] - _DENSITY_ALT_M[i])
    for i in range(len(_DENSITY_ALT_M) - 1)
)
# Above the table: the top layers' scale height.
_TOP_SCALE_HEIGHT_M = (_DENSITY_ALT_M[-1] - _DENSITY_ALT_M[-2]) / (_LOG_DENSITY[-2] - _LOG_DENSITY[-1])
# Speed of sound against altitude (m, m/s): the standard atmosphere's shape, coarsely.
_SOUND_ALT_M = (0.0, 11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0, 86_000.0)
_SOUND_M_S = (340.3, 295.1, 295.1, 301.7, 329.8, 329.8, 293.4, 274.1)


def air_density_kg_m3(alt_m: float) -> float:
    if alt_m >= _DENSITY_ALT_M[-1]:
        return _DENSITY_KG_M3[-1] * math.exp(-(alt_m - _DENSITY_ALT_M[-1]) / _TOP_SCALE_HEIGHT_M)
    if alt_m <= 0.0:  # below the deck (a sensor glitch): the lowest layer's slope, bounded
        slope = (_LOG_DENSITY[0] - _LOG_DENSITY[1]) / _DENSITY_ALT_M[1]
        return math.exp(_LOG_DENSITY[0] + slope * min(-alt_m, 500.0))
    i = bisect.bisect_right(_DENSITY_ALT_M, alt_m) - 1
    # np.interp's own formula, so that `air_density_array` gives the same to the bit.
    return math.exp(_LOG_SLOPE[i] * (alt_m - _DENSITY_ALT_M[i]) + _LOG_DENSITY[i])


_DENSITY_ALT_ARRAY = np.array(_DENSITY_ALT_M)
_LOG_DENSITY_ARRAY = np.array(_LOG_DENSITY)


def air_density_array(alt_m: np.ndarray) -> np.ndarray:
    """`air_density_kg_m3` over an array of altitudes at once (the predictor's coasts side by side)."""
    alt = np.asarray(alt_m, dtype=float)
    inside = np.exp(np.interp(alt, _DENSITY_ALT_ARRAY, _LOG_DENSITY_ARRAY))
    above = _DENSITY_KG_M3[-1] * np.exp(-(alt - _DENSITY_ALT_M[-1]) / _TOP_SCALE_HEIGHT_M)
    slope = (_LOG_DENSITY[0] - _LOG_DENSITY[1]) / _DENSITY_ALT_M[1]
    below = np.exp(_LOG_DENSITY[0] + slope * np.minimum(-alt, 500.0))
    return np.where(alt >= _DENSITY_ALT_M[-1], above, np.where(alt <= 0.0, below, inside))


def speed_of_sound_m_s(alt_m: float) -> float:
    if alt_m <= 0.0:
        return _SOUND_M_S[0]
    if alt_m >= _SOUND_ALT_M[-1]:
        return _SOUND_M_S[-1]
    i = bisect.bisect_right(_SOUND_ALT_M, alt_m) - 1
    x0, x1 = _SOUND_ALT_M[i], _SOUND_ALT_M[i + 1]
    y0, y1 = _SOUND_M_S[i], _SOUND_M_S[i + 1]
    return y0 + (y1 - y0) * (alt_m - x0) / (x1 - x0)


@dataclass(frozen=True, slots=True)
class FinGeometry:
    """Per fin: unit tangent (normal-force direction) in body y-z, and radial position."""

    e_n: tuple[float, float]
    e_r: tuple[float, float]


LEG_AZIMUTHS_RAD = tuple(math.radians(a) for a in (0.0, 90.0, 180.0, 270.0))  # about body x, from body y
FIN_AZIMUTHS_RAD = tuple(math.radians(45.0 + 90.0 * i) for i in range(4))
FINS = tuple(FinGeometry(e_n=(-math.sin(a), math.cos(a)), e_r=(math.cos(a), math.sin(a))) for a in FIN_AZIMUTHS_RAD)


class VehicleModel:
    def __init__(self, mission: Mission) -> None:
        v, env = mission.vehicle, mission.environment
        self.dry_mass_kg = v.dry_mass_kg
        self.length_m = v.length_m
        self.radius_m = v.radius_m
        self._x_cm_empty = v.x_cm_empty_m
        self._x_cm_slope = (v.x_cm_full_m - v.x_cm_empty_m) / (v.mass_full_kg - v.dry_mass_kg)
        self.g_surface = env.gravity_surface_m_s2
        self.earth_radius_m = env.earth_radius_m
        eng = v.engines
        self.thrust_per_engine_n = eng.thrust_per_engine_n
        self.min_throttle = eng.min_throttle
        self.floor_thrust_n = eng.min_throttle * eng.thrust_per_engine_n  # one engine at its throttle floor
        self.mdot_per_n = 1.0 / (G0_M_S2 * eng.isp_s)
        self.gimbal_max_rad = eng.gimbal_max_rad
        self.gimbal_rate_rad_s = eng.gimbal_rate_rad_s
        self.ignition_delay_s = eng.ignition_delay_s
        self.throttle_rate_per_s = eng.throttle_rate_per_s
        self.x_engine_m = eng.x_m
        fins = v.grid_fins
        self.fin_x_m = fins.x_m
        self.fin_r_m = fins.radial_arm_m
        self.fin_area_m2 = fins.reference_area_m2
        self.fin_max_rad = fins.delta_max_rad
        self.fin_rate_rad_s = fins.rate_rad_s
        # Small-angle slopes (per radian): supersonic eq. 25 at zero angles, subsonic eq. 26.
        self._fin_slope_super = (fins.cn_delta_per_deg + fins.cn_alpha_per_deg) * 180.0 / math.pi
        self._fin_slope_sub = fins.cn_alpha_per_deg * 180.0 / math.pi
        self._fin_floor = fins.transonic_effectiveness
        gas = v.cold_gas
        self.gas_thrust_n = gas.thrust_max_n
        self.gas_x_m = gas.x_m
        self.gas_r_m = gas.radius_m
        self.axial_drag_area_m2 = v.aero.cd0 * v.aero.reference_area_m2
        self.body_aero = v.aero
        self.legs_footprint_m = v.legs.footprint_radius_m

    # --- environment ---------------------------------------------------------------------------------
    def gravity_m_s2(self, alt_m: float) -> float:
        """Eq. 16-18, as the plant: this is physics the FSW is entitled to know exactly."""
        r = self.earth_radius_m
        h = r * alt_m / (r + alt_m)
        return self.g_surface * (r / (r + h)) ** 2

    def drag_area_m2(self, fins_out: bool) -> float:
        """C_D A of the engines-first stage along its axis: the body's, and the four fins' when they are out."""
        return self.axial_drag_area_m2 + (4.0 * FIN_AXIAL_COEFFICIENT * self.fin_area_m2 if fins_out else 0.0)

    def gravity_array(self, alt_m: np.ndarray) -> np.ndarray:
        """`gravity_m_s2` over an array of altitudes."""
        r = self.earth_radius_m
        h = r * alt_m / (r + alt_m)
        result: np.ndarray = self.g_surface * (r / (r + h)) ** 2
        return result

    # --- mass -------------------------------------------------------------------------------------------
    def x_cm_m(self, mass_kg: float) -> float:
        return self._x_cm_empty + self._x_cm_slope * (mass_kg - self.dry_mass_kg)

    def inertia_kg_m2(self, mass_kg: float) -> tuple[float, float, float]:
        """Eq. 38-39 (errata): (Ixx, Iyy, Izz)."""
        x_cm = self.x_cm_m(mass_kg)
        iyy = mass_kg * ((3.0 * self.radius_m**2 + self.length_m**2) / 12.0 - (0.5 * self.length_m - x_cm) ** 2)
        return 0.5 * mass_kg * self.radius_m**2, iyy, iyy

    # --- effectiveness --------------------------------------------------------------------------------
    def fin_slope_per_rad(self, mach: float) -> float:
        """dC_N/d(delta) near zero angles, with the plant's transonic dip modelled the same way."""
        if mach <= 0.8:
            return self._fin_slope_sub * (1.0 - mach * mach) ** (1.0 / 6.0)
        if mach >= 1.4:
            return self._fin_slope_super
        x = (mach - 0.8) / 0.6
        dip = 1.0 - (1.0 - self._fin_floor) * math.sin(math.pi * x) ** 2
        sub = self._fin_slope_sub * 0.36 ** (1.0 / 6.0)
        return dip * ((1.0 - x) * sub + x * self._fin_slope_super)
