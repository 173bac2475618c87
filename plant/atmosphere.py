"""Air properties by geometric altitude: the US Standard Atmosphere 1976 and the thesis's exponential model.

Sources
-------
* U.S. Standard Atmosphere, 1976. NOAA-S/T 76-1562 (also NASA-TM-X-74335), U.S. Government Printing
  Office, Washington D.C., October 1976. Referred to below as "US76".

  - Below 86 km: the seven linear-temperature layers in geopotential altitude H = r0 Z / (r0 + Z),
    r0 = 6356.766 km (bases 0, 11, 20, 32, 47, 51, 71 km', molecular-scale temperature gradients -6.5, 0,
    +1.0, +2.8, 0, -2.8, -2.0 K/km'), integrated hydrostatically in closed form.
  - Table 8: the ratio M/M0 of mean molecular weight to its sea-level value between 80 and 86 km
    (geometric, 0.5 km steps, interpolated linearly). It turns molecular-scale temperature into kinetic
    temperature; it does not change pressure or density.
  - Above 86 km: the defining kinetic-temperature profile (isothermal to 91 km,
    elliptical to 110 km, +12 K/km to 120 km, exponential towards T_inf = 1000 K above, lambda = 0.01875/km).
  - Table I (geometric-altitude tables): pressure and mean molecular weight from 86 to 150 km. Above
    86 km the standard has no closed form (it integrates species diffusion equations), so this module keeps
    the published values and interpolates between them. The table values were cross-checked against two
    independent transcriptions of Table I (agreement better than 0.04 %).
* The thesis this simulator follows: eq. 22 (exponential density, with the errata's rho0 and H) and eq. 30
  (Sutherland's law with mu0 = 1.716e-5 kg/(m s), T0 = 273.15 K, Cs = 110.4 K).

Conventions and choices
-----------------------
* Every function takes the geometric altitude above the surface in metres. Altitudes from -1000 m up are
  accepted: below 0 m the first layer's formula is used, because an integrator step can dip slightly below
  the pad at touchdown. Anything lower, NaN or infinite is a bug upstream and raises ValueError.
* 86-150 km: ln(p) is a cubic Hermite interpolant through the Table I nodes (1-2 km apart up to 120 km,
  5 km above); M is linear between nodes; T is the standard's closed-form profile; density follows from
  the ideal-gas law rho = p M / (R* T), which is how US76 defines it. Node slopes are fitted to the table
  below 110 km (with a break at 100 km, where the standard's slope of ln p has one) and hydrostatic,
  -g M / (R* T), from 110 km up, where the table follows them. Offline comparison against independent
  polynomial fits to Table I: within 0.05 % for pressure and 0.1 % for density from 86 to 150 km.
* Above 150 km (the top of the table) the atmosphere is continued isothermally: T and M keep their 150 km
  values and pressure and density both fall exponentially in geopotential altitude with the 150 km scale
  height R* T / (M g0), i.e. hydrostatically, with the slope of ln p continuous at 150 km. The real
  thermosphere keeps warming and M keeps falling, so this underestimates density (about 2 % low at
  200 km, 5x low at 300 km); the drag there is negligible for a booster.
* Speed of sound is sqrt(gamma R* T / M) with gamma = 1.4. Below 86 km this equals the standard's
  sqrt(gamma R* T_M / M0). Above 86 km the standard does not define it (the mean free path is no longer
  small); the same formula with the local M is used so the Mach number stays defined and continuous.
* Dynamic viscosity uses the thesis's Sutherland constants at every altitude (the standard's
  beta = 1.458e-6, S = 110.4 K give the same values to 0.01 %; the standard stops tabulating it at 86 km).
"""

from __future__ import annotations

import math
from bisect import bisect_right
from collections.abc import Callable
from dataclasses import dataclass
from typing import Final, Literal

from booster.jit import kernel, python_function

__all__ = [
    "AirState",
    "AtmosphereModel",
    "atmosphere_model",
    "exponential",
    "sutherland_viscosity_pa_s",
    "us76",
]


@dataclass(frozen=True, slots=True)
class AirState:
    """Ambient air at one altitude (SI units)."""

    temperature_k: float  # kinetic temperature
    pressure_pa: float
    density_kg_m3: float
    speed_of_sound_m_s: float
    dynamic_viscosity_pa_s: float  # Sutherland's law, thesis eq. 30


AtmosphereModel = Callable[[float], AirState]

# --- US76 constants ------------------------------------------------------------------------------------
_R_STAR: Final = 8314.32  # J/(kmol K): molecular weights below are in kg/kmol
_M0: Final = 28.9644  # kg/kmol, sea-level mean molecular weight
_G0: Final = 9.80665  # m/s^2
_R0: Final = 6_356_766.0  # m, effective Earth radius for the geopotential conversion
_GAMMA: Final = 1.4
_T0: Final = 288.15  # K
_P0: Final = 101_325.0  # Pa

_Z_MIN: Final = -1000.0  # m, lowest accepted geometric altitude
_Z_86: Final = 86_000.0  # m, top of the closed-form layers
_Z_TOP: Final = 150_000.0  # m, top of the published table used here

# --- thesis constants --------------------------------------------------------------------------------------
_RHO0_EXP: Final = 1.225426  # kg/m^3, thesis eq. 22 (errata)
_H_EXP: Final = 7254.24  # m, thesis eq. 22 (errata)
_MU0: Final = 1.716e-5  # kg/(m s), thesis eq. 30
_T_MU0: Final = 273.15  # K
_C_SUTH: Final = 110.4  # K
# mu = mu0 (T/T0)^1.5 (T0 + Cs)/(T + Cs) folded into one constant so the hot path is T*sqrt(T)/(T + Cs).
_SUTH_K: Final = _MU0 * (_T_MU0 + _C_SUTH) / _T_MU0**1.5

# g0 M0 / R*: the hydrostatic constant of the geopotential formulation, K/m'
_HYDRO: Final = _G0 * _M0 / _R_STAR
_M0_OVER_R: Final = _M0 / _R_STAR
_GAMMA_R: Final = _GAMMA * _R_STAR


def _layers() -> tuple[tuple[float, ...], tuple[tuple[float, float, float, float, float], ...]]:
    """Chain the seven US76 layers from sea level so base pressures are exact to double precision.

    Returns the layer tops (geopotential, m') for bisect and, per layer, (H_b, T_Mb, L_Mb, p_b, exponent):
    the exponent is -g0 M0/(R* L) for gradient layers and -g0 M0/(R* T_b) per metre for isothermal ones.
    """
    bases = (0.0, 11_000.0, 20_000.0, 32_000.0, 47_000.0, 51_000.0, 71_000.0, _R0 * _Z_86 / (_R0 + _Z_86))
    lapses = (-6.5e-3, 0.0, 1.0e-3, 2.8e-3, 0.0, -2.8e-3, -2.0e-3)
    rows: list[tuple[float, float, float, float, float]] = []
    t_b, p_b = _T0, _P0
    for i, lapse in enumerate(lapses):
        h_b, dh = bases[i], bases[i + 1] - bases[i]
        if lapse == 0.0:
            expo = -_HYDRO / t_b
            rows.append((h_b, t_b, lapse, p_b, expo))
            p_b *= math.exp(expo * dh)
        else:
            expo = -_HYDRO / lapse
            rows.append((h_b, t_b, lapse, p_b, expo))
            t_top = t_b + lapse * dh
            p_b *= (t_top / t_b) ** expo
            t_b = t_top
    return bases[1:-1], tuple(rows)


_H_TOPS, _LAYER_ROWS = _layers()

# US76 Table 8: M/M0 at geometric 80.0, 80.5, ..., 86.0 km.
_M_RATIO: Final = (
    1.000000, 0.999996, 0.999989, 0.999971, 0.999941, 0.999909, 0.999870,
    0.999829, 0.999786, 0.999741, 0.999694, 0.999641, 0.999579,
)  # fmt: skip
_Z_RATIO_BASE: Final = 80_000.0
_INV_RATIO_STEP: Final = 1.0 / 500.0
# (value, slope per step) so the lookup is one index and one multiply-add.
_M_RATIO_STEPS: Final = tuple((_M_RATIO[i], _M_RATIO[i + 1] - _M_RATIO[i]) for i in range(len(_M_RATIO) - 1))


def _closed_form(z: float) -> tuple[float, float, float, float]:
    """Below 86 km: (kinetic T, p, rho, M) by the US76 closed forms; builds the 86 km row of the table."""
    h = _R0 * z / (_R0 + z)
    h_b, t_b, lapse, p_b, expo = _LAYER_ROWS[bisect_right(_H_TOPS, h)]
    if lapse == 0.0:
        t_m, p = t_b, p_b * math.exp(expo * (h - h_b))
    else:
        t_m = t_b + lapse * (h - h_b)
        p = p_b * (t_m / t_b) ** expo
    ratio = _m_ratio(z)
    return t_m * ratio, p, p * _M0_OVER_R / t_m, _M0 * ratio


def _m_ratio(z: float) -> float:
    if z <= _Z_RATIO_BASE:
        return 1.0
    x = (z - _Z_RATIO_BASE) * _INV_RATIO_STEP
    k = min(int(x), len(_M_RATIO_STEPS) - 1)
    r0, dr = _M_RATIO_STEPS[k]
    return r0 + dr * (x - k)


# --- above 86 km -------------------------------------------------------------------------------------------
# US76 Table I at geometric altitude: (Z km, pressure Pa, mean molecular weight kg/kmol), as published (5 and
# 4 significant digits). The 86 km row is replaced by the closed-form values at import so the two regimes
# meet exactly (they differ from the published row by 1e-6 in pressure and 1e-4 in M, i.e. by rounding).
_TABLE_I: Final = (
    (86, 3.7338e-1, 28.95), (87, 3.1259e-1, 28.95), (88, 2.6173e-1, 28.94), (89, 2.1919e-1, 28.93),
    (90, 1.8359e-1, 28.91), (91, 1.5381e-1, 28.89), (93, 1.0801e-1, 28.82), (95, 7.5966e-2, 28.73),
    (97, 5.3571e-2, 28.62), (99, 3.7948e-2, 28.48), (100, 3.2011e-2, 28.40), (101, 2.7192e-2, 28.30),
    (103, 1.9742e-2, 28.10), (105, 1.4477e-2, 27.88), (107, 1.0751e-2, 27.64), (109, 8.1142e-3, 27.39),
    (110, 7.1042e-3, 27.27), (111, 6.2614e-3, 27.14), (112, 5.5547e-3, 27.02), (113, 4.9570e-3, 26.90),
    (114, 4.4473e-3, 26.79), (115, 4.0096e-3, 26.68), (116, 3.6312e-3, 26.58), (117, 3.3022e-3, 26.48),
    (118, 3.0144e-3, 26.38), (119, 2.7615e-3, 26.29), (120, 2.5382e-3, 26.20), (125, 1.7354e-3, 25.80),
    (130, 1.2505e-3, 25.44), (135, 9.3568e-4, 25.09), (140, 7.2028e-4, 24.75), (145, 5.6691e-4, 24.42),
    (150, 4.5422e-4, 24.10),
)  # fmt: skip

# US76 defining temperature profile above 86 km.
_T7: Final = 186.8673  # K, isothermal 86-91 km
_Z8: Final = 91_000.0
_TC: Final = 263.1905  # K
_A_ELL: Final = -76.3232  # K
_INV_A_ELL_Z: Final = 1.0 / -19_942.9  # 1/m
_Z9: Final = 110_000.0
_T9: Final = 240.0  # K
_LK9: Final = 12.0e-3  # K/m
_Z10: Final = 120_000.0
_T10: Final = 360.0  # K
_T_INF: Final = 1000.0  # K
_LAMBDA: Final = 0.01875e-3  # 1/m
_R0_Z10: Final = _R0 + _Z10


@kernel
def _upper_temperature(z: float) -> float:
    """US76 kinetic temperature above 86 km; the profile is defined up to 1000 km."""
    if z <= _Z8:
        return _T7
    if z <= _Z9:
        u = (z - _Z8) * _INV_A_ELL_Z
        return _TC + _A_ELL * math.sqrt(1.0 - u * u)
    if z <= _Z10:
        return _T9 + _LK9 * (z - _Z9)
    xi = (z - _Z10) * _R0_Z10 / (_R0 + z)
    return _T_INF - (_T_INF - _T10) * math.exp(-_LAMBDA * xi)


def _hydrostatic_slope(z: float, t: float, m: float) -> float:
    """d ln p / dZ of a hydrostatic ideal gas, 1/m."""
    g = _G0 * (_R0 / (_R0 + z)) ** 2
    return -g * m / (_R_STAR * t)


def _parabola_slope(xs: tuple[float, float, float], ys: tuple[float, float, float], x: float) -> float:
    """Derivative at x of the parabola through three points."""
    (x0, x1, x2), (y0, y1, y2) = xs, ys
    return (
        y0 * (2.0 * x - x1 - x2) / ((x0 - x1) * (x0 - x2))
        + y1 * (2.0 * x - x0 - x2) / ((x1 - x0) * (x1 - x2))
        + y2 * (2.0 * x - x0 - x1) / ((x2 - x0) * (x2 - x1))
    )


# Below 100 km US76 integrates N2 with the mixed-gas M0, above it with N2's own weight, so the
# published ln p has a 4 % slope break there that a smooth interpolant would round off; the interpolant
# takes separate one-sided slopes at this node.
_Z_KINK: Final = 100_000.0
# From here up Table I's d ln p / dZ equals the hydrostatic -g M / (R* T) to 0.3 %, and using it beats
# slopes fitted to the 5 km spaced nodes; below, diffusion and the kink make fitted slopes the better choice.
_Z_HYDRO: Final = 110_000.0


def _upper_table() -> tuple[tuple[float, ...], tuple[tuple[float, float, float, float, float, float, float], ...]]:
    """Per table interval (Z_0, c0..c3 of ln p in s = Z - Z_0, M_0, dM/dZ) for the 86-150 km interpolant.

    ln p is cubic Hermite between nodes. Slopes at nodes below 110 km are those of the parabola through the
    node and its neighbours on the same side of the 100 km kink; from 110 km up they are hydrostatic.
    """
    zs = [row[0] * 1000.0 for row in _TABLE_I]
    ps = [row[1] for row in _TABLE_I]
    ms = [row[2] for row in _TABLE_I]
    _, ps[0], _, ms[0] = _closed_form(_Z_86)
    lnp = [math.log(p) for p in ps]
    n = len(zs)
    kink = zs.index(_Z_KINK)
    right: list[float] = []  # slope used by the interval starting at node i
    left: list[float] = []  # slope used by the interval ending at node i
    for i, z in enumerate(zs):
        if z >= _Z_HYDRO:
            s = _hydrostatic_slope(z, python_function(_upper_temperature)(z), ms[i])
            right.append(s)
            left.append(s)
            continue
        lo, hi = (0, kink) if i < kink else (kink, n - 1)
        # one-sided stencils at the ends of each smooth stretch, centred ones inside
        j_left = min(max(i - 1, lo), hi - 2) if i != kink else kink - 2
        j_right = min(max(i - 1, lo), hi - 2) if i != kink else kink
        for j, out in ((j_left, left), (j_right, right)):
            out.append(_parabola_slope((zs[j], zs[j + 1], zs[j + 2]), (lnp[j], lnp[j + 1], lnp[j + 2]), z))
    rows = []
    for i in range(n - 1):
        h = zs[i + 1] - zs[i]
        secant = (lnp[i + 1] - lnp[i]) / h
        m0, m1 = right[i], left[i + 1]
        c2 = (3.0 * secant - 2.0 * m0 - m1) / h
        c3 = (m0 + m1 - 2.0 * secant) / (h * h)
        rows.append((zs[i], lnp[i], m0, c2, c3, ms[i], (ms[i + 1] - ms[i]) / h))
    return tuple(zs[1:-1]), tuple(rows)


_Z_NODE_TOPS, _UPPER_ROWS = _upper_table()


def _isothermal_top() -> tuple[float, float, float, float, float]:
    """(T, M, p, rho, -1/scale height in geopotential metres) at 150 km, for the continuation above it."""
    z0, c0, c1, c2, c3, m0, dm = _UPPER_ROWS[-1]
    s = _Z_TOP - z0
    p = math.exp(c0 + s * (c1 + s * (c2 + s * c3)))
    m = m0 + dm * s
    t = python_function(_upper_temperature)(_Z_TOP)  # at import: no compiling yet
    return t, m, p, p * m / (_R_STAR * t), -_G0 * m / (_R_STAR * t)


_T_TOP, _M_TOP, _P_TOP, _RHO_TOP, _K_TOP = _isothermal_top()
_H_TOP: Final = _R0 * _Z_TOP / (_R0 + _Z_TOP)
_A_TOP: Final = math.sqrt(_GAMMA_R * _T_TOP / _M_TOP)
_MU_TOP: Final = _SUTH_K * _T_TOP * math.sqrt(_T_TOP) / (_T_TOP + _C_SUTH)


def sutherland_viscosity_pa_s(temperature_k: float) -> float:
    """Dynamic viscosity of air by Sutherland's law with the thesis's constants (eq. 30), Pa s."""
    return _SUTH_K * temperature_k * math.sqrt(temperature_k) / (temperature_k + _C_SUTH)


@kernel
def _bisect_right(tops: tuple[float, ...], x: float) -> int:
    """bisect.bisect_right for the short tuples of layer tops (compiled, where bisect is not available)."""
    lo, hi = 0, len(tops)
    while lo < hi:
        mid = (lo + hi) // 2
        if x < tops[mid]:
            hi = mid
        else:
            lo = mid + 1
    return lo


# Air as the kernels pass it: (temperature K, pressure Pa, density kg/m^3, speed of sound m/s, viscosity Pa s).
AirTuple = tuple[float, float, float, float, float]


@kernel
def us76_air(alt_geometric_m: float) -> AirTuple:
    """US Standard Atmosphere 1976 at a geometric altitude in metres (-1000 m and up), as a tuple."""
    z = alt_geometric_m
    if z < _Z_86:
        if z < _Z_MIN:
            raise ValueError("altitude below the -1000 m floor of the atmosphere model")
        h = _R0 * z / (_R0 + z)
        h_b, t_b, lapse, p_b, expo = _LAYER_ROWS[_bisect_right(_H_TOPS, h)]
        if lapse == 0.0:
            t_m = t_b
            p = p_b * math.exp(expo * (h - h_b))
        else:
            t_m = t_b + lapse * (h - h_b)
            p = p_b * (t_m / t_b) ** expo
        # Density and speed of sound depend on T_M/M only, so M/M0 cancels out of them.
        rho = p * _M0_OVER_R / t_m
        a = math.sqrt(_GAMMA_R * t_m / _M0)
        if z > _Z_RATIO_BASE:
            x = (z - _Z_RATIO_BASE) * _INV_RATIO_STEP
            k = int(x)
            r0, dr = _M_RATIO_STEPS[k]
            t = t_m * (r0 + dr * (x - k))
        else:
            t = t_m
        mu = _SUTH_K * t * math.sqrt(t) / (t + _C_SUTH)
        return t, p, rho, a, mu
    if z <= _Z_TOP:
        z0, c0, c1, c2, c3, m0, dm = _UPPER_ROWS[_bisect_right(_Z_NODE_TOPS, z)]
        s = z - z0
        p = math.exp(c0 + s * (c1 + s * (c2 + s * c3)))
        m = m0 + dm * s
        t = _upper_temperature(z)
        rho = p * m / (_R_STAR * t)
        a = math.sqrt(_GAMMA_R * t / m)
        mu = _SUTH_K * t * math.sqrt(t) / (t + _C_SUTH)
        return t, p, rho, a, mu
    if not z < math.inf:
        raise ValueError("altitude is not a finite number")
    # Isothermal and hydrostatic: exponential in geopotential altitude, so g's fall with height is kept.
    decay = math.exp(_K_TOP * (_R0 * z / (_R0 + z) - _H_TOP))
    return _T_TOP, _P_TOP * decay, _RHO_TOP * decay, _A_TOP, _MU_TOP


@kernel
def exponential_air(alt_geometric_m: float) -> AirTuple:
    """The thesis's exponential density (eq. 22) with the US76 rest (see `exponential`), as a tuple."""
    t, p_ref, rho_ref, a, mu = us76_air(alt_geometric_m)
    rho = _RHO0_EXP * math.exp(-alt_geometric_m / _H_EXP)
    # Far above the table both densities underflow to 0; the pressure then is 0 as well.
    p = p_ref * (rho / rho_ref) if rho_ref > 0.0 else 0.0
    return t, p, rho, a, mu


def _checked(alt_geometric_m: float) -> float:
    if alt_geometric_m < _Z_MIN:
        raise ValueError(f"altitude {alt_geometric_m!r} m is below the {_Z_MIN} m floor of the atmosphere model")
    if not alt_geometric_m < math.inf:
        raise ValueError(f"altitude {alt_geometric_m!r} m is not a finite number")
    return alt_geometric_m


def us76(alt_geometric_m: float) -> AirState:
    """US Standard Atmosphere 1976 at a geometric altitude in metres (-1000 m and up)."""
    return AirState(*us76_air(_checked(alt_geometric_m)))


def exponential(alt_geometric_m: float) -> AirState:
    """The thesis's exponential atmosphere (eq. 22, errata constants) for density; the rest from US76.

    rho = rho0 exp(-Z/H). The thesis models only density, so temperature, speed of sound and viscosity are
    the US76 values at the same altitude, and pressure is rho R* T / M with the US76 T and M there (that is,
    US76 pressure scaled by the density ratio) so the state obeys the ideal-gas law.
    """
    return AirState(*exponential_air(_checked(alt_geometric_m)))


# The kernels' codes for the atmosphere models (a compiled derivative cannot call a Python function).
ATMOSPHERE_CODES: Final = {"us76": 0, "exponential": 1}


@kernel(signature="UniTuple(f8, 5)(i8, f8)")
def air_by_code(code: int, alt_geometric_m: float) -> AirTuple:
    return exponential_air(alt_geometric_m) if code == 1 else us76_air(alt_geometric_m)


def atmosphere_model(name: Literal["us76", "exponential"]) -> AtmosphereModel:
    """The atmosphere function for a configuration name."""
    if name == "us76":
        return us76
    if name == "exponential":
        return exponential
    raise ValueError(f"unknown atmosphere model {name!r}: expected 'us76' or 'exponential'")
