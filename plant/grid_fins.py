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

from booster.jit import kernel
from booster.mission import GridFins

Wrench = tuple[float, float, float, float, float, float]

LAMINAR_RE_LIMIT = 2500.0  # thesis: laminar up to 2500, turbulent above (no transition model)
SUBSONIC_MACH = 0.8
SUPERSONIC_MACH = 1.4
_FIN_AZIMUTHS_RAD = tuple(math.radians(45.0 + 90.0 * i) for i in range(4))
_MIN_SPEED_M_S = 1e-6


_RAD_TO_DEG = 180.0 / math.pi  # math.degrees' own factor (a compiled math.degrees may round differently)
_K1 = math.pi / 6.0
# (x, radial arm, area, chord, C_N_delta per deg, C_N_alpha per deg, C_N_alpha per rad, delta_max deg,
#  alpha_eff_max deg, transonic floor, fixed C_A): one fin set's constants in the kernels' order.
GridFinParams = tuple[float, float, float, float, float, float, float, float, float, float, float]
# Per fin (e_r_y, e_r_z, e_n_y, e_n_z).
_GEOMETRY = tuple((math.cos(phi), math.sin(phi), -math.sin(phi), math.cos(phi)) for phi in _FIN_AZIMUTHS_RAD)


@kernel
def skin_friction_coefficient(reynolds: float) -> float:
    """Eq. 29: laminar 0.664 / sqrt(Re) up to Re = 2500, turbulent 0.027 / Re^(1/7) above."""
    if reynolds <= 0.0:
        return 0.0
    if reynolds <= LAMINAR_RE_LIMIT:
        return 0.664 / math.sqrt(reynolds)
    return 0.027 / reynolds ** (1.0 / 7.0)


@kernel
def cn_supersonic(params: GridFinParams, delta_deg: float, alpha_eff_deg: float) -> float:
    """Eq. 25 in degrees, odd in both angles."""
    cn_delta, cn_alpha, delta_max, alpha_max = params[4], params[5], params[7], params[8]
    d_abs = abs(delta_deg)
    a_abs = abs(alpha_eff_deg)
    f_delta = cn_delta * delta_deg / (1.0 + d_abs / delta_max)
    f_alpha = cn_alpha * alpha_eff_deg / (1.0 + a_abs / alpha_max)
    coupling = 1.0 - cn_delta * d_abs / (1.0 + (delta_deg / delta_max) ** 2)
    return f_delta + f_alpha * coupling


@kernel
def cn_subsonic(params: GridFinParams, alpha_eff_rad: float, mach: float) -> float:
    """Eq. 26 in radians with the Mach correction of eq. 27."""
    cn0 = params[6] * alpha_eff_rad / (1.0 + _K1 * alpha_eff_rad * alpha_eff_rad)
    return cn0 * (1.0 - min(mach, SUBSONIC_MACH) ** 2) ** (1.0 / 6.0)


@kernel
def cn(params: GridFinParams, delta_rad: float, alpha_eff_rad: float, mach: float) -> float:
    if mach <= SUBSONIC_MACH:
        return cn_subsonic(params, alpha_eff_rad, mach)
    supersonic = cn_supersonic(params, delta_rad * _RAD_TO_DEG, alpha_eff_rad * _RAD_TO_DEG)
    if mach >= SUPERSONIC_MACH:
        return supersonic
    x = (mach - SUBSONIC_MACH) / (SUPERSONIC_MACH - SUBSONIC_MACH)
    dip = 1.0 - (1.0 - params[9]) * math.sin(math.pi * x) ** 2
    subsonic = cn_subsonic(params, alpha_eff_rad, SUBSONIC_MACH)
    return dip * ((1.0 - x) * subsonic + x * supersonic)


@kernel
def ca(params: GridFinParams, cn_value: float, delta_rad: float, reynolds: float) -> float:
    """Eq. 28-31: induced + skin friction + pressure + interference drag."""
    return abs(cn_value * math.tan(delta_rad)) + skin_friction_coefficient(reynolds) + params[10]


@kernel
def grid_fin_wrench(
    params: GridFinParams,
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
    q_s = 0.5 * density_kg_m3 * speed_sq * params[2] * deployed
    s = 1.0 if u >= 0.0 else -1.0
    abs_u = abs(u)
    # Eq. 29-30: Reynolds number on the chord, viscosity from Sutherland's law (the atmosphere's).
    reynolds = density_kg_m3 * speed * params[3] / viscosity_pa_s
    d = params[0] - x_cm_m
    r = params[1]
    fx = fy = fz = mx = my = mz = 0.0
    for i in range(4):
        ery, erz, eny, enz = _GEOMETRY[i]
        delta = deflections_rad[i]
        v_n = v * eny + w * enz
        alpha_eff = s * delta - math.atan2(v_n, abs_u)
        cn_i = cn(params, s * delta, alpha_eff, mach)
        normal = q_s * cn_i
        axial = q_s * ca(params, cn_i, delta, reynolds)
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


class GridFinModel:
    def __init__(self, fins: GridFins) -> None:
        # Eq. 28: pressure drag and interference drag do not depend on the flow.
        ca_fixed = fins.wet_area_m2 * fins.thickness_m / (
            2.0 * fins.reference_area_m2 * fins.chord_m
        ) + 2.0 * 0.000547 * (fins.intersections_np + 2.0)
        self.params: GridFinParams = (
            fins.x_m,
            fins.radial_arm_m,
            fins.reference_area_m2,
            fins.chord_m,
            fins.cn_delta_per_deg,
            fins.cn_alpha_per_deg,
            fins.cn_alpha_per_deg * 180.0 / math.pi,
            fins.delta_max_deg,
            fins.alpha_eff_max_deg,
            fins.transonic_effectiveness,
            ca_fixed,
        )

    # --- coefficients ---------------------------------------------------------------------------------------
    def cn_supersonic(self, delta_deg: float, alpha_eff_deg: float) -> float:
        return cn_supersonic(self.params, delta_deg, alpha_eff_deg)

    def cn_subsonic(self, alpha_eff_rad: float, mach: float) -> float:
        return cn_subsonic(self.params, alpha_eff_rad, mach)

    def cn(self, delta_rad: float, alpha_eff_rad: float, mach: float) -> float:
        return cn(self.params, delta_rad, alpha_eff_rad, mach)

    def ca(self, cn_value: float, delta_rad: float, reynolds: float) -> float:
        return ca(self.params, cn_value, delta_rad, reynolds)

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
        return grid_fin_wrench(
            self.params, u, v, w, deflections_rad, deployed, density_kg_m3, viscosity_pa_s, speed_of_sound_m_s, x_cm_m
        )
