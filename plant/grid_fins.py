"""Grid fins, thesis eq. 25-33 with the errata.

Geometry: four fins at 45 deg between the body axes, numbered 1 to 4 in the positive-x spin direction starting
from +y (fin i at azimuth 45 + 90 (i - 1) deg from +y towards +z), x_m from the base and radial_arm_m from the
axis. Each fin's span is radial; its normal force N acts along the tangential direction e_n (perpendicular
to the span in the y-z plane), its axial force A along body x against the axial airflow (eq. 33 as corrected).

Local angle of attack (errata): each fin sees the crossflow along its own e_n plus its deflection,
alpha_eff = s delta - atan(v_n / |u|), s = sign(u). The deflection's effect reverses with the flow direction,
as a flat plate's does. Units, once: eq. 25 is evaluated in DEGREES with the per-degree slopes C_N_delta
and C_N_alpha of the vehicle file; eq. 26 in RADIANS with C_N_alpha converted to per radian and
K1 = pi / 6. Both are made odd in their angles so mirrored flows give mirrored forces.

Regimes: subsonic M <= 0.8 (eq. 26-27), supersonic M >= 1.4 (eq. 25; also used above M = 5), and between
them a smooth blend whose effectiveness dips to `transonic_effectiveness` at M = 1.1 ("nearly no effect")
with zero slope at both ends, so a controller sees no step.
"""

from __future__ import annotations

import math

from booster.mission import GridFins

Wrench = tuple[float, float, float, float, float, float]

LAMINAR_RE_LIMIT = 2500.0  # thesis: laminar up to 2500, turbulent above (no transition model)
SUBSONIC_MACH = 0.8
SUPERSONIC_MACH = 1.4
_FIN_AZIMUTHS_RAD = tuple(math.radians(45.0 + 90.0 * i) for i in range(4))
_MIN_SPEED_M_S = 1e-6


def skin_friction_coefficient(reynolds: float) -> float:
    """Eq. 29: laminar 0.664 / sqrt(Re) up to Re = 2500, turbulent 0.027 / Re^(1/7) above."""
    if reynolds <= 0.0:
        return 0.0
    if reynolds <= LAMINAR_RE_LIMIT:
        return 0.664 / math.sqrt(reynolds)
    return 0.027 / reynolds ** (1.0 / 7.0)


class GridFinModel:
    def __init__(self, fins: GridFins) -> None:
        self._fins = fins
        self._x_m = fins.x_m
        self._r_m = fins.radial_arm_m
        self._area_m2 = fins.reference_area_m2
        self._chord_m = fins.chord_m
        self._cn_delta_deg = fins.cn_delta_per_deg
        self._cn_alpha_deg = fins.cn_alpha_per_deg
        self._cn_alpha_rad = fins.cn_alpha_per_deg * 180.0 / math.pi
        self._delta_max_deg = fins.delta_max_deg
        self._alpha_max_deg = fins.alpha_eff_max_deg
        self._k1 = math.pi / 6.0
        self._floor = fins.transonic_effectiveness
        # Eq. 28: pressure drag and interference drag do not depend on the flow.
        self._ca_fixed = fins.wet_area_m2 * fins.thickness_m / (
            2.0 * fins.reference_area_m2 * fins.chord_m
        ) + 2.0 * 0.000547 * (fins.intersections_np + 2.0)
        self._geometry = tuple(
            (math.cos(phi), math.sin(phi), -math.sin(phi), math.cos(phi)) for phi in _FIN_AZIMUTHS_RAD
        )  # (e_r_y, e_r_z, e_n_y, e_n_z)

    # --- coefficients ---------------------------------------------------------------------------------------
    def cn_supersonic(self, delta_deg: float, alpha_eff_deg: float) -> float:
        """Eq. 25 in degrees, odd in both angles."""
        d_abs = abs(delta_deg)
        a_abs = abs(alpha_eff_deg)
        f_delta = self._cn_delta_deg * delta_deg / (1.0 + d_abs / self._delta_max_deg)
        f_alpha = self._cn_alpha_deg * alpha_eff_deg / (1.0 + a_abs / self._alpha_max_deg)
        coupling = 1.0 - self._cn_delta_deg * d_abs / (1.0 + (delta_deg / self._delta_max_deg) ** 2)
        return f_delta + f_alpha * coupling

    def cn_subsonic(self, alpha_eff_rad: float, mach: float) -> float:
        """Eq. 26 in radians with the Mach correction of eq. 27."""
        cn0 = self._cn_alpha_rad * alpha_eff_rad / (1.0 + self._k1 * alpha_eff_rad * alpha_eff_rad)
        return cn0 * (1.0 - min(mach, SUBSONIC_MACH) ** 2) ** (1.0 / 6.0)

    def cn(self, delta_rad: float, alpha_eff_rad: float, mach: float) -> float:
        if mach <= SUBSONIC_MACH:
            return self.cn_subsonic(alpha_eff_rad, mach)
        supersonic = self.cn_supersonic(math.degrees(delta_rad), math.degrees(alpha_eff_rad))
        if mach >= SUPERSONIC_MACH:
            return supersonic
        x = (mach - SUBSONIC_MACH) / (SUPERSONIC_MACH - SUBSONIC_MACH)
        dip = 1.0 - (1.0 - self._floor) * math.sin(math.pi * x) ** 2
        subsonic = self.cn_subsonic(alpha_eff_rad, SUBSONIC_MACH)
        return dip * ((1.0 - x) * subsonic + x * supersonic)

    def ca(self, cn: float, delta_rad: float, reynolds: float) -> float:
        """Eq. 28-31: induced + skin friction + pressure + interference drag."""
        return abs(cn * math.tan(delta_rad)) + skin_friction_coefficient(reynolds) + self._ca_fixed

    # --- wrench ---------------------------------------------------------------------------------------------
    def wrench(
        self,
        u: float,
        v: float,
        w: float,
        deflections_rad: tuple[float, float, float, float],
        deployed: float,
        density_kg_m3: float,
        viscosity_pa_s: float,
        speed_of_sound_m_s: float,
        x_cm_m: float,
    ) -> Wrench:
        """Force and moment about the centre of mass; `deployed` (0..1) scales the fins' exposure."""
        if deployed <= 0.0:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        speed_sq = u * u + v * v + w * w
        speed = math.sqrt(speed_sq)
        if speed < _MIN_SPEED_M_S:
            return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
        mach = speed / speed_of_sound_m_s
        q_s = 0.5 * density_kg_m3 * speed_sq * self._area_m2 * deployed
        s = 1.0 if u >= 0.0 else -1.0
        abs_u = abs(u)
        # Eq. 29-30: Reynolds number on the chord, viscosity from Sutherland's law (the atmosphere's).
        reynolds = density_kg_m3 * speed * self._chord_m / viscosity_pa_s
        d = self._x_m - x_cm_m
        r = self._r_m
        fx = fy = fz = mx = my = mz = 0.0
        for (ery, erz, eny, enz), delta in zip(self._geometry, deflections_rad, strict=True):
            v_n = v * eny + w * enz
            alpha_eff = s * delta - math.atan2(v_n, abs_u)
            cn = self.cn(s * delta, alpha_eff, mach)
            normal = q_s * cn
            axial = q_s * self.ca(cn, delta, reynolds)
            f_x = -s * axial
            f_y = normal * eny
            f_z = normal * enz
            ry, rz = r * ery, r * erz
            fx += f_x
            fy += f_y
            fz += f_z
            mx += ry * f_z - rz * f_y
            my += rz * f_x - d * f_z
            mz += d * f_y - ry * f_x
        return fx, fy, fz, mx, my, mz
