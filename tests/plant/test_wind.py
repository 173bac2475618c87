"""Tests for plant.wind: steady wind, Dryden turbulence and discrete gusts."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.mission import MissionError
from plant.simulation import Plant
from plant.wind import (
    W20_LIGHT_M_S,
    DiscreteGust,
    DrydenTurbulence,
    SteadyWind,
    WindProfilePoint,
    _first_order_coefficients,
    _second_order_coefficients,
    gust_velocity_ned_m_s,
)
from tests.conftest import make_mission

FT = 0.3048
SQRT3 = math.sqrt(3.0)


def _turb(seed: int = 1, w20: float = W20_LIGHT_M_S, dt: float = 0.01, p: float = 1e-3) -> DrydenTurbulence:
    return DrydenTurbulence(w20_m_s=w20, dt_s=dt, rng=np.random.default_rng(seed), probability_of_exceedance=p)


# ---------------------------------------------------------------------------------------------
# Steady wind
# ---------------------------------------------------------------------------------------------


def test_from_direction_convention() -> None:
    # A north wind blows FROM the north, so the air moves south: -N.
    cases = {
        0.0: (-10.0, 0.0),  # from north -> towards south
        90.0: (0.0, -10.0),  # from east -> towards west
        180.0: (10.0, 0.0),  # from south -> towards north
        270.0: (0.0, 10.0),  # from west -> towards east
    }
    for from_deg, (n, e) in cases.items():
        v = SteadyWind([WindProfilePoint(0.0, 10.0, from_deg)]).velocity_ned_m_s(123.0)
        # 1e-12: only cos/sin rounding of exact quadrant angles.
        assert v == pytest.approx((n, e, 0.0), abs=1e-12)


def test_interpolates_components_and_holds_ends() -> None:
    wind = SteadyWind(
        [
            WindProfilePoint(0.0, 10.0, 0.0),  # (-10, 0)
            WindProfilePoint(100.0, 20.0, 90.0),  # (0, -20)
        ]
    )
    # 25 % of the way: N = -10 + 0.25 * 10 = -7.5, E = 0.25 * -20 = -5 (components, not speed/dir).
    assert wind.velocity_ned_m_s(25.0) == pytest.approx((-7.5, -5.0, 0.0), abs=1e-12)
    assert wind.velocity_ned_m_s(100.0) == pytest.approx((0.0, -20.0, 0.0), abs=1e-12)
    # Ends held.
    assert wind.velocity_ned_m_s(-50.0) == pytest.approx((-10.0, 0.0, 0.0), abs=1e-12)
    assert wind.velocity_ned_m_s(5000.0) == pytest.approx((0.0, -20.0, 0.0), abs=1e-12)


def test_empty_profile_is_calm() -> None:
    assert SteadyWind([]).velocity_ned_m_s(10.0) == (0.0, 0.0, 0.0)


def test_unsorted_profile_and_bad_points_rejected() -> None:
    with pytest.raises(ValueError):
        SteadyWind([WindProfilePoint(100.0, 1.0, 0.0), WindProfilePoint(0.0, 1.0, 0.0)])
    with pytest.raises(ValueError):
        WindProfilePoint(0.0, -1.0, 0.0)
    with pytest.raises(ValueError):
        WindProfilePoint(math.nan, 1.0, 0.0)


@given(
    s0=st.floats(0.0, 50.0),
    s1=st.floats(0.0, 50.0),
    direction=st.floats(0.0, 360.0),
    frac=st.floats(0.0, 1.0),
)
def test_same_direction_speed_is_linear(s0: float, s1: float, direction: float, frac: float) -> None:
    wind = SteadyWind([WindProfilePoint(0.0, s0, direction), WindProfilePoint(1000.0, s1, direction)])
    n, e, d = wind.velocity_ned_m_s(1000.0 * frac)
    assert d == 0.0
    # 1e-9: rounding of a few products of magnitude <= 50.
    assert math.hypot(n, e) == pytest.approx(s0 + frac * (s1 - s0), abs=1e-9)


# ---------------------------------------------------------------------------------------------
# Dryden scale lengths and intensities
# ---------------------------------------------------------------------------------------------

# Hand computations (h in ft, d = 0.177 + 0.000823 h):
#   h = 100 : d = 0.2593, d^1.2 = 0.197953, L_u = 100 / 0.197953 = 505.169 ft = 153.976 m,
#             1 / d^0.4 = 1.715849
#   h = 500 : d = 0.5885, d^1.2 = 0.529293, L_u = 500 / 0.529293 = 944.657 ft = 287.932 m,
#             1 / d^0.4 = 1.236236.  (With the erroneous exponent 0.2: 555.93 ft, 70 % off.)
# W20 = 15 kt = 7.716667 m/s, so sigma_w = 0.771667 m/s.
# Relative tolerance 1e-5: the hand values are rounded to 6-7 significant figures.
REL = 1e-5


def test_scale_lengths_low_altitude() -> None:
    l_u, l_v, l_w = DrydenTurbulence.scale_lengths_m(100.0 * FT)
    assert l_u == pytest.approx(153.976, rel=REL)
    assert l_v == pytest.approx(153.976, rel=REL)
    assert l_w == pytest.approx(30.48, rel=REL)


def test_scale_length_exponent_is_1_2_at_500_ft() -> None:
    l_u, l_v, l_w = DrydenTurbulence.scale_lengths_m(500.0 * FT)
    # 500 / 0.5885^1.2 = 944.657 ft = 287.932 m; the 0.2 typo would give 555.93 ft = 169.45 m.
    assert l_u == pytest.approx(287.932, rel=REL)
    assert l_v == pytest.approx(287.932, rel=REL)
    assert l_w == pytest.approx(152.4, rel=REL)


def test_intensities_low_altitude() -> None:
    turb = _turb()
    # 100 ft: sigma_u = sigma_v = 0.771667 * 1.715849 = 1.324068 m/s.
    assert turb.intensities_m_s(100.0 * FT) == pytest.approx((1.324068, 1.324068, 0.771667), rel=REL)
    # 500 ft: 0.771667 * 1.236236 = 0.953963 m/s (an exponent 1.2 instead of 0.4 gives 1.0665).
    assert turb.intensities_m_s(500.0 * FT) == pytest.approx((0.953963, 0.953963, 0.771667), rel=REL)


def test_ground_clamp_at_10_ft() -> None:
    turb = _turb()
    # Below 10 ft everything equals the 10 ft values, and L_w = 10 ft = 3.048 m, not 0.
    assert DrydenTurbulence.scale_lengths_m(-5.0) == DrydenTurbulence.scale_lengths_m(10.0 * FT)
    assert DrydenTurbulence.scale_lengths_m(0.0)[2] == pytest.approx(3.048, rel=1e-12)
    assert turb.intensities_m_s(0.0) == turb.intensities_m_s(10.0 * FT)


def test_medium_altitude_interpolation_at_1500_ft() -> None:
    # L: halfway between 1000 ft (low model at 1000 ft: all three 1000 ft) and 1750 ft
    #   -> 1375 ft = 419.1 m.
    assert DrydenTurbulence.scale_lengths_m(1500.0 * FT) == pytest.approx((419.1,) * 3, rel=1e-12)
    # sigma: low at 1000 ft = 0.1 W20 = 0.771667 m/s (1 / 1.0^0.4 = 1); high at 2000 ft, p = 1e-3:
    #   9.6 + (2000 - 1750) / (3750 - 1750) * (10.6 - 9.6) = 9.725 ft/s = 2.964180 m/s;
    #   halfway: (0.771667 + 2.964180) / 2 = 1.867923 m/s.
    assert _turb().intensities_m_s(1500.0 * FT) == pytest.approx((1.867923,) * 3, rel=REL)


def test_high_altitude_table_at_10000_ft() -> None:
    assert DrydenTurbulence.scale_lengths_m(10000.0 * FT) == pytest.approx((533.4,) * 3, rel=1e-12)
    # p = 1e-3 row: 10.1 ft/s at 7500 ft, 8.0 at 15000 ft -> 10.1 - 2500/7500 * 2.1 = 9.4 ft/s
    #   = 2.86512 m/s.
    assert _turb(p=1e-3).intensities_m_s(10000.0 * FT) == pytest.approx((2.86512,) * 3, rel=1e-9)
    # Log-probability interpolation: p = 10^-2.5 is halfway between the 1e-2 column
    # (6.7 + 2500/7500 * (4.6 - 6.7) = 6.0 ft/s) and the 1e-3 column (9.4 ft/s)
    #   -> 7.7 ft/s = 2.34696 m/s.
    assert _turb(p=10**-2.5).intensities_m_s(10000.0 * FT) == pytest.approx((2.34696,) * 3, rel=1e-9)
    # Table ends: p = 2e-1 at 3750 ft is 1.5 ft/s; above 80,000 ft sigma is 0.
    assert _turb(p=2e-1).intensities_m_s(3750.0 * FT) == pytest.approx((1.5 * FT,) * 3, rel=1e-9)
    assert _turb(p=1e-4).intensities_m_s(80000.0 * FT) == pytest.approx((2.1 * FT,) * 3, rel=1e-9)
    assert _turb(p=1e-4).intensities_m_s(80001.0 * FT) == (0.0, 0.0, 0.0)


@given(boundary_ft=st.sampled_from([1000.0, 2000.0]), p=st.floats(1e-6, 0.2))
def test_continuous_across_band_edges(boundary_ft: float, p: float) -> None:
    turb = _turb(p=p)
    below, above = (boundary_ft - 1e-6) * FT, (boundary_ft + 1e-6) * FT
    # 1e-6 ft either side: the slopes are at most ~1e-2 m/s per ft, so 1e-6 absolute is loose
    # enough for rounding yet catches any jump.
    assert turb.intensities_m_s(below) == pytest.approx(turb.intensities_m_s(above), abs=1e-6)
    assert DrydenTurbulence.scale_lengths_m(below) == pytest.approx(DrydenTurbulence.scale_lengths_m(above), abs=1e-6)


def test_rejects_bad_arguments() -> None:
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError):
        DrydenTurbulence(w20_m_s=-1.0, dt_s=0.01, rng=rng)
    with pytest.raises(ValueError):
        DrydenTurbulence(w20_m_s=1.0, dt_s=0.0, rng=rng)
    with pytest.raises(ValueError):
        DrydenTurbulence(w20_m_s=1.0, dt_s=0.01, rng=rng, probability_of_exceedance=0.5)
    with pytest.raises(ValueError):
        _turb().step(math.nan, 100.0, 0.0)


# ---------------------------------------------------------------------------------------------
# Discretisation: exact, so the discrete stationary variance is sigma^2 for any step
# ---------------------------------------------------------------------------------------------

STATIONARY_P = np.array([[0.25, 0.25], [0.25, 0.5]])  # normalised v/w filter state covariance
OUTPUT_C = np.array([1.0 - SQRT3, SQRT3])  # normalised output row


def _phi_q(theta: float) -> tuple[np.ndarray, np.ndarray]:
    e, te, l11, l21, l22 = _second_order_coefficients(theta)
    phi = np.array([[e, te], [0.0, e]])
    chol = np.array([[l11, 0.0], [l21, l22]])
    return phi, chol @ chol.T


def test_output_row_has_unit_stationary_variance() -> None:
    # (1-sqrt3)^2/4 + 2 (1-sqrt3) sqrt3 / 4 + 3/2 = 1 exactly: the 8785C gain normalisation.
    variance = float(OUTPUT_C @ STATIONARY_P @ OUTPUT_C)
    assert variance == pytest.approx(1.0, abs=1e-14)


@given(theta=st.floats(1e-7, 20.0))
def test_first_order_discrete_variance_is_one(theta: float) -> None:
    a, b = _first_order_coefficients(theta)
    assert a == pytest.approx(math.exp(-theta), rel=1e-14)
    # Stationary variance of x' = a x + b n is b^2 / (1 - a^2); b^2 + a^2 = 1 makes it 1.
    # 1e-13: a few roundings; a ZOH/Euler gain sqrt(2 theta) fails by O(theta).
    assert a * a + b * b == pytest.approx(1.0, abs=1e-13)


@given(theta=st.floats(1e-7, 20.0))
def test_second_order_discrete_lyapunov(theta: float) -> None:
    phi, q = _phi_q(theta)
    # The continuous stationary covariance must be a fixed point of P = Phi P Phi^T + Qd, so
    # the sampled output variance is exactly sigma^2. 1e-12: rounding on entries <= 0.5.
    p_next = phi @ STATIONARY_P @ phi.T + q
    assert p_next == pytest.approx(STATIONARY_P, abs=1e-12)


@pytest.mark.parametrize("theta", [1e-5, 1e-3, 0.0499, 0.05, 0.0501, 0.3, 2.0])
def test_second_order_matches_van_loan(theta: float) -> None:
    # Independent reference: Van Loan's matrix exponential for Phi and Qd of
    # d xi/ds = A xi + B w, A = [[-1, 1], [0, -1]], B = [0, 1]^T, over s = theta.
    a = np.array([[-1.0, 1.0], [0.0, -1.0]])
    bbt = np.array([[0.0, 0.0], [0.0, 1.0]])
    m = np.block([[-a, bbt], [np.zeros((2, 2)), a.T]]) * theta
    g = scipy.linalg.expm(m)
    phi_ref = g[2:, 2:].T
    q_ref = phi_ref @ g[:2, 2:]
    phi, q = _phi_q(theta)
    # Relative 1e-8 per entry (Qd11 ~ theta^3/3 is tiny for small theta, so compare relatively);
    # expm itself is accurate to ~1e-13 here, the closed forms/series to ~1e-12.
    np.testing.assert_allclose(phi, phi_ref, rtol=1e-10, atol=0.0)
    np.testing.assert_allclose(q, q_ref, rtol=1e-8, atol=0.0)


# ---------------------------------------------------------------------------------------------
# Statistics of the generated sequence
# ---------------------------------------------------------------------------------------------


def _sum_rho_sq(rho: np.ndarray) -> float:
    """sum_{k=-inf..inf} rho_k^2 from rho_0..rho_K (rho_K ~ 0)."""
    return float(2.0 * np.sum(rho**2) - rho[0] ** 2)


def _bartlett_var_r(rho: np.ndarray, lag: int, n: int) -> float:
    """Bartlett's large-sample variance of the sample autocorrelation at ``lag``."""
    k = len(rho) - 1

    def r(i: np.ndarray) -> np.ndarray:
        i = np.abs(i)
        return np.where(i <= k, rho[np.minimum(i, k)], 0.0)

    i = np.arange(-k, k + 1)
    rl = rho[lag]
    terms = r(i) ** 2 + r(i + lag) * r(i - lag) - 4.0 * rl * r(i) * r(i - lag) + 2.0 * r(i) ** 2 * rl**2
    return float(np.sum(terms) / n)


def test_statistics_match_sigma_and_correlation() -> None:
    alt_m, v_m_s, dt_s, heading = 200.0, 100.0, 0.01, 0.7
    n = 1_000_000  # 10,000 s of flight = ~3,400 u correlation times; ~1.5 s of run time
    turb = _turb(seed=2024, dt=dt_s)
    step = turb.step
    out = np.array([step(alt_m, v_m_s, heading) for _ in range(n)])
    # Back into the wind-aligned frame: u along the heading, v to the right.
    c, s = math.cos(heading), math.sin(heading)
    u = c * out[:, 0] + s * out[:, 1]
    v = -s * out[:, 0] + c * out[:, 1]
    w = out[:, 2]
    sig = turb.intensities_m_s(alt_m)
    lens = DrydenTurbulence.scale_lengths_m(alt_m)
    step_m = v_m_s * dt_s

    for x, sigma, length, lateral in (
        (u, sig[0], lens[0], False),
        (v, sig[1], lens[1], True),
        (w, sig[2], lens[2], True),
    ):
        # Known correlation per step: exp(-r) (u) or exp(-r)(1 - r/2) (v, w), r = k V dt / L.
        r = np.arange(0, int(40 * length / step_m)) * step_m / length
        rho = np.exp(-r) * (1.0 - 0.5 * r) if lateral else np.exp(-r)
        # Zero-mean Gaussian: var(s^2) = (2 sigma^4 / N) sum rho_k^2, so the relative standard
        # error of s is sqrt(sum rho^2 / (2 N)) (N / sum rho^2 is the effective sample count;
        # ~1.1 % for u here). 4 standard errors: a correct model fails for ~1 seed in 16,000,
        # while a gain error of sqrt(2) or of the 1/d^0.4 factor is far outside.
        s_hat = math.sqrt(float(np.mean(x * x)))
        rel_se = math.sqrt(_sum_rho_sq(rho) / (2.0 * n))
        assert abs(s_hat / sigma - 1.0) < 4.0 * rel_se, (s_hat, sigma, rel_se)

        # Correlation at lag L/V (rounded to whole steps): exp(-1) for u, exp(-1)/2 for v, w.
        lag = round(length / step_m)
        expected = math.exp(-1.0) * (0.5 if lateral else 1.0)
        rho_hat = float(np.mean(x[:-lag] * x[lag:])) / s_hat**2
        # Bartlett standard error (~0.02 for u), 4 of them, plus the lag rounding (< 3e-4).
        # The 0.2-exponent typo (L_u = 214 m) would give 0.25 for u, outside the band.
        tol = 4.0 * math.sqrt(_bartlett_var_r(rho, lag, n)) + 3e-4
        assert abs(rho_hat - expected) < tol, (rho_hat, expected, tol)


# ---------------------------------------------------------------------------------------------
# Determinism, frames, switch-off
# ---------------------------------------------------------------------------------------------


def _run(turb: DrydenTurbulence, steps: int, heading: float = 0.3) -> list[tuple[float, float, float]]:
    # Varying altitude and speed exercise the coefficient cache; 3000 steps cross noise blocks.
    return [turb.step(500.0 - 0.1 * k, 150.0 - 0.04 * k, heading) for k in range(steps)]


def test_same_seed_same_sequence_different_seed_differs() -> None:
    a = _run(_turb(seed=7), 3000)
    b = _run(_turb(seed=7), 3000)
    c = _run(_turb(seed=8), 3000)
    assert a == b  # bit-identical
    assert all(x != y for x, y in zip(a, c, strict=True))


@given(heading=st.floats(-10.0, 10.0))
@settings(max_examples=25)
def test_heading_rotates_wind_axes_into_ned(heading: float) -> None:
    # Same noise, heading 0 gives (u, v, w) directly in NED; heading psi must rotate (u, v).
    ref = _run(_turb(seed=3), 50, heading=0.0)
    rot = _run(_turb(seed=3), 50, heading=heading)
    c, s = math.cos(heading), math.sin(heading)
    for (u, v, w), (n, e, d) in zip(ref, rot, strict=True):
        # 1e-12: one rounding per product at magnitudes of a few m/s.
        assert n == pytest.approx(c * u - s * v, abs=1e-12)
        assert e == pytest.approx(s * u + c * v, abs=1e-12)
        assert d == w


def test_heading_east_puts_u_east() -> None:
    ref = _run(_turb(seed=5), 5, heading=0.0)
    east = _run(_turb(seed=5), 5, heading=math.pi / 2)
    for (u, v, _), (n, e, _) in zip(ref, east, strict=True):
        # Flying east: u is east, v (to the right) is south.
        assert e == pytest.approx(u, abs=1e-12)
        assert n == pytest.approx(-v, abs=1e-12)


@given(
    inputs=st.lists(
        st.tuples(st.floats(-100.0, 999.0 * FT), st.floats(0.0, 3000.0), st.floats(-7.0, 7.0)),
        min_size=1,
        max_size=40,
    ),
    seed=st.integers(0, 2**32 - 1),
    p=st.floats(1e-6, 0.2),
)
@settings(max_examples=50)
def test_a_calm_surface_has_no_turbulence_below_1000_ft(
    inputs: list[tuple[float, float, float]], seed: int, p: float
) -> None:
    turb = _turb(seed=seed, w20=0.0, p=p)
    for alt, v, hdg in inputs:
        assert turb.step(alt, v, hdg) == (0.0, 0.0, 0.0)


def test_a_calm_surface_keeps_the_table_aloft() -> None:
    # 8785C: the intensity above 2000 ft depends on the probability of exceedance, not on W20.
    calm, light = _turb(w20=0.0), _turb()
    assert calm.intensities_m_s(10000.0 * FT) == light.intensities_m_s(10000.0 * FT)
    assert calm.intensities_m_s(10000.0 * FT)[0] == pytest.approx(2.86512, rel=1e-9)
    # Halfway up the 1000-2000 ft band: half the 2000 ft table value, 2.964180 m/s (see the 1500 ft test).
    assert calm.intensities_m_s(1500.0 * FT) == pytest.approx((0.5 * 2.964180,) * 3, rel=REL)


def test_nonzero_w20_is_not_zero() -> None:
    # Guards the test above against a model that is always zero.
    assert any(x != 0.0 for x in _turb(seed=1).step(100.0, 50.0, 0.0))


# ---------------------------------------------------------------------------------------------
# Discrete gusts
# ---------------------------------------------------------------------------------------------


def test_one_minus_cosine_shape() -> None:
    gust = DiscreteGust(start_time_s=2.0, length_m=120.0, amplitude_ned_m_s=(4.0, -2.0, 6.0))
    v = 60.0  # 120 m takes 2 s
    assert gust_velocity_ned_m_s([gust], 1.999, v) == (0.0, 0.0, 0.0)
    # x = d/2 at t = 3 s: (1 - cos(pi/2)) / 2 = 1/2 of the amplitude. 1e-12: cos rounding.
    assert gust_velocity_ned_m_s([gust], 3.0, v) == pytest.approx((2.0, -1.0, 3.0), abs=1e-12)
    # x = d/4: (1 - cos(pi/4)) / 2 = 0.1464466.
    f = (1.0 - math.cos(math.pi / 4.0)) / 2.0
    assert gust_velocity_ned_m_s([gust], 2.5, v) == pytest.approx((4 * f, -2 * f, 6 * f), abs=1e-12)
    # Full from x = d on, and held.
    assert gust_velocity_ned_m_s([gust], 4.0, v) == pytest.approx((4.0, -2.0, 6.0), abs=1e-12)
    assert gust_velocity_ned_m_s([gust], 100.0, v) == (4.0, -2.0, 6.0)
    # Frozen field: a hovering vehicle never flies into the gust.
    assert gust_velocity_ned_m_s([gust], 10.0, 0.0) == (0.0, 0.0, 0.0)


def test_gusts_superpose() -> None:
    g1 = DiscreteGust(start_time_s=0.0, length_m=100.0, amplitude_ned_m_s=(1.0, 0.0, 0.0))
    g2 = DiscreteGust(start_time_s=1.0, length_m=50.0, amplitude_ned_m_s=(0.0, 3.0, -1.0))
    v = 50.0
    for t in (0.5, 1.0, 1.5, 2.0, 5.0):
        a = gust_velocity_ned_m_s([g1], t, v)
        b = gust_velocity_ned_m_s([g2], t, v)
        both = gust_velocity_ned_m_s([g1, g2], t, v)
        assert both == pytest.approx(tuple(x + y for x, y in zip(a, b, strict=True)), abs=1e-12)
    # At t = 1.5: g1 at x = 75 m of 100 -> (1 - cos(0.75 pi)) / 2 = 0.8535534;
    # g2 at x = 25 m of 50 -> 1/2.
    f1 = (1.0 - math.cos(0.75 * math.pi)) / 2.0
    assert gust_velocity_ned_m_s([g1, g2], 1.5, v) == pytest.approx((f1, 1.5, -0.5), abs=1e-12)
    assert gust_velocity_ned_m_s([], 1.5, v) == (0.0, 0.0, 0.0)


def test_gust_rejects_bad_input() -> None:
    with pytest.raises(ValueError):
        DiscreteGust(start_time_s=0.0, length_m=0.0, amplitude_ned_m_s=(1.0, 0.0, 0.0))
    g = DiscreteGust(start_time_s=0.0, length_m=10.0, amplitude_ned_m_s=(1.0, 0.0, 0.0))
    with pytest.raises(ValueError):
        gust_velocity_ned_m_s([g], 1.0, -5.0)


# ---------------------------------------------------------------------------------------------
# The plant's W20
# ---------------------------------------------------------------------------------------------


def _plant(seed: int = 1, **changes: object) -> Plant:
    return Plant(make_mission("f9_downrange", **changes), seed)


def test_steady_w20_is_the_steady_wind_at_20_ft() -> None:
    # f9_downrange's profile without its dispersion: 4 m/s from 270 deg at 0 m, 8 m/s from 268 deg at 2000 m.
    # At 6.096 m (f = 0.003048) the air moves to north 0.003048 * 8 sin(2 deg) = 0.000851 and east
    # 4 + 0.003048 * (8 cos(2 deg) - 4) = 4.012177 m/s: 4.012177 m/s in all.
    plant = _plant(environment__turbulence__w20_m_s="steady", dispersions__wind_speed_m_s=0.0)
    assert plant.w20_m_s == pytest.approx(4.012177, rel=1e-6)


def test_steady_w20_follows_each_seeds_wind() -> None:
    w20 = {seed: _plant(seed, environment__turbulence__w20_m_s="steady").w20_m_s for seed in (1, 2, 3)}
    for seed, plant_w20 in w20.items():
        wn, we, _ = _plant(seed)._steady_wind.velocity_ned_m_s(20.0 * FT)
        assert plant_w20 == pytest.approx(math.hypot(wn, we), rel=1e-12)
    assert len(set(w20.values())) == 3  # the mission disperses the wind speed by 2 m/s per seed


def test_a_number_is_w20_and_zero_is_no_turbulence() -> None:
    assert _plant(environment__turbulence__w20_m_s=15.4).w20_m_s == 15.4
    assert _plant(environment__turbulence__w20_m_s=0.0)._turbulence is None
    assert _plant(environment__turbulence__w20_m_s="steady")._turbulence is not None


def test_a_w20_that_is_no_number_nor_steady_is_refused_with_its_key() -> None:
    with pytest.raises(MissionError) as info:
        make_mission("f9_downrange", environment__turbulence__w20_m_s="gusty")
    assert "environment.turbulence.w20_m_s" in str(info.value)
