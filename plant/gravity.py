"""Gravity, thesis eq. 16-18: g = g0 (R / (R + h))^2 with the geopotential altitude h = R z / (R + z).

Written with the surface value g0 (= G M / R^2) so that g(0) is exactly the mission's surface gravity;
the errata's check values are 9.807 m/s^2 at the surface and 9.568 m/s^2 at 80 km.
"""

from __future__ import annotations

import math

from booster.jit import kernel


@kernel
def geopotential_altitude_m(alt_m: float, earth_radius_m: float) -> float:
    """Eq. 18."""
    return earth_radius_m * alt_m / (earth_radius_m + alt_m)


@kernel
def gravity_m_s2(alt_m: float, g_surface_m_s2: float, earth_radius_m: float) -> float:
    """Eq. 16-17 evaluated at the geopotential altitude of eq. 18."""
    ratio = earth_radius_m / (earth_radius_m + geopotential_altitude_m(alt_m, earth_radius_m))
    return g_surface_m_s2 * ratio * ratio


def gravity_potential_j_kg(alt_m: float, g_surface_m_s2: float, earth_radius_m: float) -> float:
    """Potential energy per unit mass of the eq. 16-18 field, zero at the surface.

    With s = R + 2z the field is g0 (s + R)^2 / (4 s^2) and dz = ds / 2, so the integral is
    g0 / 8 [s + 2 R ln s - R^2 / s] from R to R + 2z. Used to check energy conservation.
    """
    R = earth_radius_m

    def primitive(s: float) -> float:
        return s + 2.0 * R * math.log(s) - R * R / s

    return g_surface_m_s2 / 8.0 * (primitive(R + 2.0 * alt_m) - primitive(R))
