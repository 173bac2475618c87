"""Wind models for the plant: steady layered wind, Dryden turbulence and discrete 1-cosine gusts.

Every vector is an air velocity (the direction the air moves TO) in the local NED frame
(north, east, down), SI units. The three parts add up: total wind = steady + turbulence + gusts.

Pure computation: no I/O, no clocks, no global random state. Turbulence draws its white noise
from a seeded ``numpy.random.Generator`` passed in at construction.

The per-step paths (``SteadyWind.velocity_ned_m_s``, ``DrydenTurbulence.step`` and
``gust_velocity_ned_m_s``) use ``math`` scalars only; they run once per physics step in a
pure-Python loop, where numpy's per-call overhead would dominate.
"""

from __future__ import annotations

import bisect
import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

Vec3 = tuple[float, float, float]

_FT_M = 0.3048  # exact, international foot
_KT_M_S = 1852.0 / 3600.0  # exact, international knot

# MIL-F-8785C: wind speed at 20 ft for light / moderate / severe low-altitude turbulence.
W20_LIGHT_M_S = 15.0 * _KT_M_S
W20_MODERATE_M_S = 30.0 * _KT_M_S
W20_SEVERE_M_S = 45.0 * _KT_M_S
W20_HEIGHT_M = 20.0 * _FT_M  # W20 is the mean wind at this height


# ---------------------------------------------------------------------------------------------
# Steady wind
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class WindProfilePoint:
    """One layer of a steady wind profile.

    ``from_direction_deg`` follows the meteorological convention: the direction the wind blows
    FROM, clockwise from north (a "north wind", 0 deg, moves air towards the south).
    """

    alt_m: float
    speed_m_s: float
    from_direction_deg: float

    def __post_init__(self) -> None:
        if not (math.isfinite(self.alt_m) and math.isfinite(self.speed_m_s) and math.isfinite(self.from_direction_deg)):
            raise ValueError(f"non-finite wind profile point: {self!r}")
        if self.speed_m_s < 0.0:
            raise ValueError(f"wind speed must be >= 0, got {self.speed_m_s}")


class SteadyWind:
    """Horizontal steady wind against altitude, from a sorted profile (empty profile = calm).

    The north and east components (not speed and direction) are interpolated linearly, so a
    veering wind passes smoothly through the shorter way round and never wraps at 360 deg.
    Beyond the first and last points the end values are held.
    """

    __slots__ = ("_alts_m", "_east_m_s", "_north_m_s")

    def __init__(self, profile: Sequence[WindProfilePoint]) -> None:
        alts = [p.alt_m for p in profile]
        if any(b <= a for a, b in itertools.pairwise(alts)):
            raise ValueError("wind profile altitudes must be strictly increasing")
        self._alts_m: list[float] = alts
        # Blowing TO = from + 180 deg, hence the minus signs.
        self._north_m_s: list[float] = [-p.speed_m_s * math.cos(math.radians(p.from_direction_deg)) for p in profile]
        self._east_m_s: list[float] = [-p.speed_m_s * math.sin(math.radians(p.from_direction_deg)) for p in profile]

    def velocity_ned_m_s(self, alt_m: float) -> Vec3:
        """Air velocity in NED at ``alt_m``; the vertical component is always 0."""
        alts = self._alts_m
        if not alts:
            return (0.0, 0.0, 0.0)
        i = bisect.bisect_right(alts, alt_m)
        if i == 0:
            return (self._north_m_s[0], self._east_m_s[0], 0.0)
        if i == len(alts):
            return (self._north_m_s[-1], self._east_m_s[-1], 0.0)
        a0 = alts[i - 1]
        f = (alt_m - a0) / (alts[i] - a0)
        n0 = self._north_m_s[i - 1]
        e0 = self._east_m_s[i - 1]
        return (n0 + f * (self._north_m_s[i] - n0), e0 + f * (self._east_m_s[i] - e0), 0.0)


# ---------------------------------------------------------------------------------------------
# Dryden turbulence (MIL-F-8785C)
# ---------------------------------------------------------------------------------------------

# High-altitude turbulence intensity sigma (ft/s, equal for u, v, w) against altitude (ft) for
# each probability of exceedance. Source: MIL-F-8785C, Figure 7 (also in MIL-HDBK-1797), as
# tabulated by the MATLAB/Simulink "Dryden Wind Turbulence Model" block and JSBSim's FGWinds.
# The standard gives curves, so these are readings of a figure (0.1 ft/s resolution), not
# exact values. Cross-checked against the JSBSim source only, not against a scan of the
# standard. The figure marks light, moderate and severe at about 1e-2, 1e-3 and 1e-5 (from
# memory of the figure, unverified).
_POE_ALT_FT: tuple[float, ...] = (
    500.0, 1750.0, 3750.0, 7500.0, 15000.0, 25000.0, 35000.0, 45000.0, 55000.0, 65000.0, 75000.0, 80000.0,
)  # fmt: skip
_POE_PROBABILITY: tuple[float, ...] = (2e-1, 1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
_POE_SIGMA_FT_S: tuple[tuple[float, ...], ...] = (
    (3.2, 2.2, 1.5, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # 2e-1
    (4.2, 3.6, 3.3, 1.6, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),  # 1e-1
    (6.6, 6.9, 7.4, 6.7, 4.6, 2.7, 0.4, 0.0, 0.0, 0.0, 0.0, 0.0),  # 1e-2
    (8.6, 9.6, 10.6, 10.1, 8.0, 6.6, 5.0, 4.2, 2.7, 0.0, 0.0, 0.0),  # 1e-3
    (11.8, 13.0, 16.0, 15.1, 11.6, 9.7, 8.1, 8.2, 7.9, 4.9, 3.2, 2.1),  # 1e-4
    (15.6, 17.6, 23.0, 23.6, 22.1, 20.0, 16.0, 15.1, 12.1, 7.9, 6.2, 5.1),  # 1e-5
    (18.7, 21.5, 28.4, 30.2, 30.7, 31.0, 25.2, 23.1, 17.5, 10.7, 8.4, 7.2),  # 1e-6
)

_H_MIN_FT = 10.0  # low-altitude L_w = h vanishes at the ground; 8785C practice clamps at 10 ft
_H_LOW_FT = 1000.0  # top of the low-altitude model
_H_HIGH_FT = 2000.0  # bottom of the high-altitude model
_H_TABLE_TOP_FT = 80000.0  # the table ends here; above it sigma is taken as 0
_L_HIGH_FT = 1750.0  # MIL-F-8785C high-altitude scale length
_V_MIN_M_S = 1.0  # the filters' time constants L/V blow up as V -> 0
_CACHE_REL_TOL = 1e-3  # recompute coefficients when altitude or airspeed moves by more than this
_NOISE_PER_STEP = 5  # u: 1, v: 2, w: 2 (the second-order filters have a rank-2 noise covariance)
_NOISE_BLOCK_STEPS = 1024  # normals are drawn 5 * 1024 at a time to amortise numpy's call overhead
_SQRT3 = math.sqrt(3.0)
_SERIES_THETA_MAX = 0.05  # below this, the closed forms of J1, J2 lose digits to cancellation


def _series(k: int) -> tuple[float, ...]:
    # J_k(theta) = theta^(k+1) * sum_n (-2 theta)^n / (n! (n + k + 1)); 8 terms leave a relative
    # truncation error below (2 * 0.05)^8 / 8! ~ 2.5e-13 for theta < _SERIES_THETA_MAX.
    return tuple((-2.0) ** n / (math.factorial(n) * (n + k + 1)) for n in range(8))


_J1_SERIES = _series(1)
_J2_SERIES = _series(2)


def _horner(coefficients: tuple[float, ...], x: float) -> float:
    acc = 0.0
    for c in reversed(coefficients):
        acc = acc * x + c
    return acc


def _first_order_coefficients(theta: float) -> tuple[float, float]:
    """(a, b) for the unit-variance u filter: x' = a x + b n, n ~ N(0, 1), theta = V dt / L.

    Exact sampling of the continuous Gauss-Markov process: autocorrelation exp(-k theta) at lag
    k and stationary variance b^2 / (1 - a^2) = 1 for any step size.
    """
    return math.exp(-theta), math.sqrt(-math.expm1(-2.0 * theta))


def _second_order_coefficients(theta: float) -> tuple[float, float, float, float, float]:
    """Exact discretisation of the unit-variance v/w filter over theta = V dt / L.

    In normalised time s = V t / L the 8785C filter (1 + sqrt(3) s) / (1 + s)^2 is realised as
        d xi1/ds = -xi1 + xi2,   d xi2/ds = -xi2 + white(unit intensity),
        output   = (1 - sqrt(3)) xi1 + sqrt(3) xi2,
    whose stationary covariance [[1/4, 1/4], [1/4, 1/2]] gives an output variance of exactly 1,
    and whose output autocorrelation is the Dryden lateral one, exp(-r)(1 - r/2).
    Over one step: xi <- e^-theta [[1, theta], [0, 1]] xi + chol(Qd) n, with
    Qd = [[J2, J1], [J1, J0]] and J_k = integral_0^theta s^k e^(-2 s) ds (matrix exponential and
    noise covariance in closed form, so the discrete process has the continuous statistics).

    Returns (e, theta e, l11, l21, l22): the transition entries and the Cholesky factor of Qd.
    """
    e = math.exp(-theta)
    j0 = -0.5 * math.expm1(-2.0 * theta)
    if theta < _SERIES_THETA_MAX:
        j1 = theta * theta * _horner(_J1_SERIES, theta)
        j2 = theta * theta * theta * _horner(_J2_SERIES, theta)
    else:
        e2 = e * e
        j1 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * theta))
        j2 = 0.25 * (1.0 - e2 * (1.0 + 2.0 * theta * (1.0 + theta)))
    l11 = math.sqrt(j2)
    l21 = j1 / l11
    # Qd is positive definite for theta > 0; max() only guards the last rounding bit.
    l22 = math.sqrt(max(j0 - l21 * l21, 0.0))
    return e, theta * e, l11, l21, l22


def _interp_table(x: float, xs: tuple[float, ...], ys: Sequence[float]) -> float:
    """Piecewise-linear interpolation, ends held."""
    i = bisect.bisect_right(xs, x)
    if i == 0:
        return ys[0]
    if i == len(xs):
        return ys[-1]
    f = (x - xs[i - 1]) / (xs[i] - xs[i - 1])
    return ys[i - 1] + f * (ys[i] - ys[i - 1])


def _low_altitude_lengths_ft(h_ft: float) -> tuple[float, float, float]:
    # MIL-F-8785C low-altitude model (h in ft). The exponent is 1.2; some published code has 0.2.
    l_uv = h_ft / (0.177 + 0.000823 * h_ft) ** 1.2
    return l_uv, l_uv, h_ft


class DrydenTurbulence:
    """MIL-F-8785C Dryden translational turbulence, discretised exactly (first-order u filter,
    second-order v and w filters) for a fixed step.

    Model (MIL-F-8785C, h in feet internally, converted at the edges):

    * h < 1000 ft: L_w = h, L_u = L_v = h / (0.177 + 0.000823 h)^1.2,
      sigma_w = 0.1 W20, sigma_u = sigma_v = sigma_w / (0.177 + 0.000823 h)^0.4.
      h is clamped to >= 10 ft (L_w = h would vanish at the ground).
    * h > 2000 ft: L_u = L_v = L_w = 1750 ft; sigma_u = sigma_v = sigma_w from the
      probability-of-exceedance table (linear in altitude, linear in log10 probability between
      columns); 0 above 80,000 ft, where the table ends.
    * 1000-2000 ft: sigma and L linear between the 1000 ft low-altitude and 2000 ft
      high-altitude values.

    Transfer functions, the 8785C form (the lengths enter as L, not as the 2 L_v, 2 L_w of the
    MIL-HDBK-1797 form, which uses halved lateral/vertical lengths to the same effect):
        H_u(s) = sigma_u sqrt(2 L_u / (pi V)) / (1 + L_u s / V)
        H_v(s) = sigma_v sqrt(L_v / (pi V)) (1 + sqrt(3) L_v s / V) / (1 + L_v s / V)^2, same for w.
    The filters are kept as unit-variance states and scaled by sigma at the output, so a change
    of sigma with altitude acts at once, and the states are started from their stationary
    distribution (no spin-up transient).

    Axes: u along the horizontal heading of the air-relative velocity, v to its right, w down,
    rotated by the heading into NED.

    ``alt_m`` is height above ground (the low-altitude model is defined in terms of it).
    W20 is the mean wind 20 ft above the ground, and sets only the low-altitude intensity: as in
    8785C, the intensity above 2000 ft depends on the probability of exceedance alone, so a calm
    surface (``w20_m_s == 0``) still has the table's turbulence aloft. No turbulence at all is
    the caller's choice of not stepping one (the plant's, for a mission ``w20_m_s`` of 0).

    The generator is drawn from in blocks of 5 * 1024 normals, so sharing it with other
    consumers interleaves their draws at block granularity, not per step.
    """

    __slots__ = (
        "_a_u",
        "_alt_cache_ft",
        "_b_u",
        "_buf",
        "_c1_v",
        "_c1_w",
        "_c2_v",
        "_c2_w",
        "_dt_s",
        "_i",
        "_rng",
        "_sigma_high_ft_s",
        "_sigma_u",
        "_v1",
        "_v2",
        "_v_cache_m_s",
        "_vc",
        "_w1",
        "_w2",
        "_w20_m_s",
        "_wc",
        "_x_u",
    )

    def __init__(
        self,
        *,
        w20_m_s: float,
        dt_s: float,
        rng: np.random.Generator,
        probability_of_exceedance: float = 1e-3,
    ) -> None:
        if not (math.isfinite(w20_m_s) and w20_m_s >= 0.0):
            raise ValueError(f"w20_m_s must be finite and >= 0, got {w20_m_s}")
        if not (math.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be finite and > 0, got {dt_s}")
        p_lo, p_hi = _POE_PROBABILITY[-1], _POE_PROBABILITY[0]
        if not (p_lo <= probability_of_exceedance <= p_hi):
            raise ValueError(f"probability_of_exceedance must be in [{p_lo}, {p_hi}], got {probability_of_exceedance}")
        self._w20_m_s = w20_m_s
        self._dt_s = dt_s
        self._rng = rng
        self._sigma_high_ft_s = self._table_column(probability_of_exceedance)

        self._buf: list[list[float]] = []
        self._i = 0
        self._refill()
        # Stationary start: u ~ N(0, 1); xi ~ N(0, [[1/4, 1/4], [1/4, 1/2]]), whose Cholesky
        # factor is [[1/2, 0], [1/2, 1/2]].
        n = self._buf[0]
        self._i = 1
        self._x_u = n[0]
        self._v1, self._v2 = 0.5 * n[1], 0.5 * (n[1] + n[2])
        self._w1, self._w2 = 0.5 * n[3], 0.5 * (n[3] + n[4])

        # Coefficients; NaN cache keys force the first step to compute them.
        self._alt_cache_ft = math.nan
        self._v_cache_m_s = math.nan
        self._a_u = self._b_u = self._sigma_u = 0.0
        self._vc: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._wc: tuple[float, float, float, float, float] = (0.0, 0.0, 0.0, 0.0, 0.0)
        self._c1_v = self._c2_v = self._c1_w = self._c2_w = 0.0

    @staticmethod
    def _table_column(probability: float) -> tuple[float, ...]:
        """Sigma (ft/s) at each table altitude for ``probability``, linear in log10(p)."""
        lp = math.log10(probability)
        lps = [math.log10(p) for p in _POE_PROBABILITY]  # decreasing
        j = 0
        while j < len(lps) - 2 and lp < lps[j + 1]:
            j += 1
        f = (lps[j] - lp) / (lps[j] - lps[j + 1])
        lo, hi = _POE_SIGMA_FT_S[j], _POE_SIGMA_FT_S[j + 1]
        return tuple(a + f * (b - a) for a, b in zip(lo, hi, strict=True))

    def _refill(self) -> None:
        block = self._rng.standard_normal((_NOISE_BLOCK_STEPS, _NOISE_PER_STEP))
        self._buf = block.tolist()
        self._i = 0

    @staticmethod
    def scale_lengths_m(alt_m: float) -> tuple[float, float, float]:
        """(L_u, L_v, L_w) in m at height ``alt_m`` (8785C form, see the class docstring)."""
        h = max(alt_m / _FT_M, _H_MIN_FT)
        if h < _H_LOW_FT:
            l_u, l_v, l_w = _low_altitude_lengths_ft(h)
        elif h <= _H_HIGH_FT:
            f = (h - _H_LOW_FT) / (_H_HIGH_FT - _H_LOW_FT)
            lows = _low_altitude_lengths_ft(_H_LOW_FT)
            l_u, l_v, l_w = (lo + f * (_L_HIGH_FT - lo) for lo in lows)
        else:
            l_u = l_v = l_w = _L_HIGH_FT
        return l_u * _FT_M, l_v * _FT_M, l_w * _FT_M

    def intensities_m_s(self, alt_m: float) -> tuple[float, float, float]:
        """(sigma_u, sigma_v, sigma_w) in m/s at height ``alt_m``."""
        h = max(alt_m / _FT_M, _H_MIN_FT)
        if h < _H_LOW_FT:
            sigma_w = 0.1 * self._w20_m_s
            sigma_uv = sigma_w / (0.177 + 0.000823 * h) ** 0.4
            return sigma_uv, sigma_uv, sigma_w
        if h > _H_TABLE_TOP_FT:
            return (0.0, 0.0, 0.0)
        if h <= _H_HIGH_FT:
            # At 1000 ft the low-altitude sigma_u = sigma_v = sigma_w / 1.0^0.4 = sigma_w.
            low = 0.1 * self._w20_m_s / (0.177 + 0.000823 * _H_LOW_FT) ** 0.4
            high = _interp_table(_H_HIGH_FT, _POE_ALT_FT, self._sigma_high_ft_s) * _FT_M
            f = (h - _H_LOW_FT) / (_H_HIGH_FT - _H_LOW_FT)
            s = low + f * (high - low)
            return s, s, s
        s = _interp_table(h, _POE_ALT_FT, self._sigma_high_ft_s) * _FT_M
        return s, s, s

    def _update_coefficients(self, h_ft: float, v_m_s: float) -> None:
        self._alt_cache_ft = h_ft
        self._v_cache_m_s = v_m_s
        alt_m = h_ft * _FT_M
        l_u, l_v, l_w = self.scale_lengths_m(alt_m)
        sigma_u, sigma_v, sigma_w = self.intensities_m_s(alt_m)
        step_m = v_m_s * self._dt_s  # distance flown through the frozen field per step
        self._a_u, self._b_u = _first_order_coefficients(step_m / l_u)
        self._sigma_u = sigma_u
        self._vc = _second_order_coefficients(step_m / l_v)
        self._wc = _second_order_coefficients(step_m / l_w)
        self._c1_v, self._c2_v = sigma_v * (1.0 - _SQRT3), sigma_v * _SQRT3
        self._c1_w, self._c2_w = sigma_w * (1.0 - _SQRT3), sigma_w * _SQRT3

    def step(self, alt_m: float, airspeed_m_s: float, heading_rad: float) -> Vec3:
        """Advance one ``dt_s`` and return the turbulence air velocity in NED (m/s).

        ``airspeed_m_s`` sets the rate at which the frozen field is traversed (clamped to
        >= 1 m/s); ``heading_rad`` is the direction of the horizontal air-relative velocity,
        clockwise from north, and orients the u/v axes.
        """
        if not (math.isfinite(alt_m) and math.isfinite(airspeed_m_s) and math.isfinite(heading_rad)):
            raise ValueError(f"non-finite turbulence input: {alt_m}, {airspeed_m_s}, {heading_rad}")
        h = alt_m / _FT_M
        if h < _H_MIN_FT:
            h = _H_MIN_FT
        v = airspeed_m_s if airspeed_m_s > _V_MIN_M_S else _V_MIN_M_S
        # Coefficients cost a few exp/pow calls: reuse them while h and V stay within 0.1 %.
        # The NaN initial keys make the comparison false, which forces the first computation.
        hc = self._alt_cache_ft
        vc = self._v_cache_m_s
        if not (abs(h - hc) <= _CACHE_REL_TOL * hc and abs(v - vc) <= _CACHE_REL_TOL * vc):
            self._update_coefficients(h, v)

        i = self._i
        if i == _NOISE_BLOCK_STEPS:
            self._refill()
            i = 0
        n0, n1, n2, n3, n4 = self._buf[i]
        self._i = i + 1

        x_u = self._a_u * self._x_u + self._b_u * n0
        self._x_u = x_u

        e, te, l11, l21, l22 = self._vc
        v1 = self._v1
        v2 = self._v2
        v1 = e * v1 + te * v2 + l11 * n1
        v2 = e * v2 + l21 * n1 + l22 * n2
        self._v1 = v1
        self._v2 = v2

        e, te, l11, l21, l22 = self._wc
        w1 = self._w1
        w2 = self._w2
        w1 = e * w1 + te * w2 + l11 * n3
        w2 = e * w2 + l21 * n3 + l22 * n4
        self._w1 = w1
        self._w2 = w2

        u = self._sigma_u * x_u
        lat = self._c1_v * v1 + self._c2_v * v2
        c = math.cos(heading_rad)
        s = math.sin(heading_rad)
        return (c * u - s * lat, s * u + c * lat, self._c1_w * w1 + self._c2_w * w2)


# ---------------------------------------------------------------------------------------------
# Discrete gusts (MIL-F-8785C 1-cosine)
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class DiscreteGust:
    """A 1-cosine gust starting at ``start_time_s`` and ramping to ``amplitude_ned_m_s`` over
    ``length_m`` (d_m of MIL-F-8785C) of distance flown, then held."""

    start_time_s: float
    length_m: float
    amplitude_ned_m_s: Vec3

    def __post_init__(self) -> None:
        if not (math.isfinite(self.length_m) and self.length_m > 0.0):
            raise ValueError(f"gust length_m must be finite and > 0, got {self.length_m}")
        if not (math.isfinite(self.start_time_s) and all(math.isfinite(a) for a in self.amplitude_ned_m_s)):
            raise ValueError(f"non-finite gust: {self!r}")


def gust_velocity_ned_m_s(gusts: Sequence[DiscreteGust], t_s: float, airspeed_m_s: float) -> Vec3:
    """Sum of 1-cosine gusts: v = Vm/2 (1 - cos(pi x / d_m)) for 0 <= x <= d_m, Vm for x > d_m,
    0 before the start.

    x = airspeed * (t - start) is the distance flown into the gust. This is the frozen-field
    approximation with the *current* airspeed standing in for the airspeed history since the
    gust started: exact for constant airspeed, and stateless. As airspeed -> 0 the gust stops
    developing (a hovering vehicle never flies into the gust front).
    """
    if not airspeed_m_s >= 0.0:
        raise ValueError(f"airspeed_m_s must be >= 0, got {airspeed_m_s}")
    n = e = d = 0.0
    for g in gusts:
        elapsed_s = t_s - g.start_time_s
        if elapsed_s < 0.0:
            continue
        x_m = airspeed_m_s * elapsed_s
        f = 1.0 if x_m >= g.length_m else 0.5 * (1.0 - math.cos(math.pi * x_m / g.length_m))
        a = g.amplitude_ned_m_s
        n += f * a[0]
        e += f * a[1]
        d += f * a[2]
    return (n, e, d)
