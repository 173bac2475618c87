"""Tests for plant.atmosphere against the published US Standard Atmosphere 1976 (NOAA-S/T 76-1562) tables.

Reference values are the standard's Table I at GEOMETRIC altitude. Tolerances are relative and each one says
why it is what it is; none is looser than the accuracy the model is documented to have.
"""

from __future__ import annotations

import dataclasses
import math

import pytest
from hypothesis import given
from hypothesis import strategies as st

from plant.atmosphere import (
    AirState,
    atmosphere_model,
    exponential,
    sutherland_viscosity_pa_s,
    us76,
)

# Constants of the standard, restated here so the tests do not lean on the module's own copies.
R_STAR = 8314.32  # J/(kmol K)
M0 = 28.9644  # kg/kmol
G0 = 9.80665  # m/s^2
R0 = 6_356_766.0  # m
GAMMA = 1.4


def geometric(h_geopotential_m: float) -> float:
    """Geometric altitude of a geopotential altitude (inverse of H = r0 Z / (r0 + Z))."""
    return R0 * h_geopotential_m / (R0 - h_geopotential_m)


def gravity(z_m: float) -> float:
    return G0 * (R0 / (R0 + z_m)) ** 2


def rel(a: float, b: float) -> float:
    return abs(a / b - 1.0)


# --- published values ---------------------------------------------------------------------------------------

# (geometric altitude m, T K, p Pa, rho kg/m^3), US76 Table I: inside the layers, and at 0 and 86 km.
TABLE_BELOW_86 = [
    (0.0, 288.150, 101_325.0, 1.2250),
    (5_000.0, 255.676, 54_048.0, 0.73643),
    (11_000.0, 216.774, 22_700.0, 0.36480),  # 11 km geometric is 10.981 km' geopotential: still layer 0
    (20_000.0, 216.650, 5_529.3, 0.088910),
    (30_000.0, 226.509, 1_197.0, 0.018410),
    (50_000.0, 270.650, 79.779, 1.0269e-3),
    (70_000.0, 219.585, 5.2209, 8.2829e-5),
    (80_000.0, 198.639, 1.0524, 1.8458e-5),
    (86_000.0, 186.87, 0.37338, 6.958e-6),  # kinetic T: molecular-scale 186.946 K times M/M0 = 0.999579
]

TABLE_ABOVE_86 = [
    (90_000.0, 186.87, 0.18359, 3.416e-6),
    (95_000.0, 188.42, 7.5966e-2, 1.393e-6),
    (100_000.0, 195.08, 3.2011e-2, 5.604e-7),
    (105_000.0, 208.84, 1.4477e-2, 2.325e-7),
    (110_000.0, 240.00, 7.1042e-3, 9.708e-8),
    (115_000.0, 300.00, 4.0096e-3, 4.289e-8),
    (120_000.0, 360.00, 2.5382e-3, 2.222e-8),
    (130_000.0, 469.27, 1.2505e-3, 8.152e-9),
    (140_000.0, 559.63, 7.2028e-4, 3.831e-9),
    (150_000.0, 634.39, 4.5422e-4, 2.076e-9),
]


# Geometric altitudes (km) of the Table I rows the model interpolates between, 86-150 km.
TABLE_I_NODES_KM = (
    86, 87, 88, 89, 90, 91, 93, 95, 97, 99, 100, 101, 103, 105, 107, 109, 110, 111, 112, 113, 114, 115, 116,
    117, 118, 119, 120, 125, 130, 135, 140, 145, 150,
)  # fmt: skip


@pytest.mark.parametrize(("z", "t", "p", "rho"), TABLE_BELOW_86)
def test_us76_matches_published_table_below_86_km(z: float, t: float, p: float, rho: float) -> None:
    state = us76(z)
    # The closed forms reproduce the table to its printed precision: 5-6 significant digits, i.e. a
    # rounding error of at most 5e-5 relative (1.0524 Pa at 80 km); 1e-4 leaves room for that only. The
    # 86 km temperature is printed with 5 digits (186.87), rounding 3e-5.
    assert rel(state.temperature_k, t) < 5e-5
    assert rel(state.pressure_pa, p) < 1e-4
    assert rel(state.density_kg_m3, rho) < 1e-4


@pytest.mark.parametrize(("z", "t", "p", "rho"), TABLE_ABOVE_86)
def test_us76_matches_published_table_above_86_km(z: float, t: float, p: float, rho: float) -> None:
    state = us76(z)
    # Temperature is the standard's closed-form profile, printed to 5 digits: rounding <= 2.4e-5 (208.84 K).
    assert rel(state.temperature_k, t) < 5e-5
    # These altitudes are rows of the table the model interpolates, so pressure is the published value
    # (to rounding; 1e-5 because the 86 km row comes from the closed form, 1.2e-6 off the printed value).
    assert rel(state.pressure_pa, p) < 1e-5
    # Density is derived as p M / (R* T) with M printed to 4 digits (+-0.005 kg/kmol, 2e-4), independently
    # of the published density, itself printed to 4 digits. 1e-3 covers both roundings with margin and is
    # ten times tighter than the 1 % the model is asked for above 86 km.
    assert rel(state.density_kg_m3, rho) < 1e-3


def test_required_density_points() -> None:
    # The reference points named in the requirements, at their stated tolerances (0.1 % up to 80 km, 1 %
    # above 86 km where the standard itself is tabulated rather than closed-form).
    assert rel(us76(0.0).density_kg_m3, 1.2250) < 1e-3
    assert rel(us76(11_000.0).density_kg_m3, 0.36480) < 1e-3
    assert rel(us76(20_000.0).density_kg_m3, 0.088910) < 1e-3
    assert rel(us76(80_000.0).density_kg_m3, 1.8458e-5) < 1e-3
    assert rel(us76(100_000.0).density_kg_m3, 5.604e-7) < 1e-2
    assert rel(us76(150_000.0).density_kg_m3, 2.076e-9) < 1e-2


def test_sea_level_speed_of_sound_and_viscosity() -> None:
    sl = us76(0.0)
    # Published 340.29 m/s and 1.7894e-5 Pa s (5 digits); 0.1 % is the requirement. The thesis's Sutherland
    # constants differ from the standard's beta = 1.458e-6 by 3e-5 relative, well inside it.
    assert rel(sl.speed_of_sound_m_s, 340.29) < 1e-3
    assert rel(sl.dynamic_viscosity_pa_s, 1.7894e-5) < 1e-3
    assert rel(sutherland_viscosity_pa_s(288.15), 1.7894e-5) < 1e-3


@pytest.mark.parametrize(("z", "a"), [(20_000.0, 295.07), (50_000.0, 329.80), (86_000.0, 274.10)])
def test_speed_of_sound_published(z: float, a: float) -> None:
    # Published to 5 digits (rounding <= 2e-5); 1e-4 so that a wrong temperature or M (e.g. the kinetic
    # instead of the molecular-scale temperature at 86 km, a 2e-4 error in a) fails.
    assert rel(us76(z).speed_of_sound_m_s, a) < 1e-4


def test_sutherland_uses_thesis_constants() -> None:
    # At T0 the law returns mu0 exactly; 1e-12 allows only floating-point rounding.
    assert rel(sutherland_viscosity_pa_s(273.15), 1.716e-5) < 1e-12
    # The standard tabulates 1.4216e-5 Pa s at 20 km (216.65 K); same 0.1 % as at sea level.
    assert rel(sutherland_viscosity_pa_s(216.65), 1.4216e-5) < 1e-3
    # The shape mu0 (T/T0)^1.5 (T0 + Cs)/(T + Cs) with Cs = 110.4 K, to rounding.
    t = 634.39
    expected = 1.716e-5 * (t / 273.15) ** 1.5 * (273.15 + 110.4) / (t + 110.4)
    assert rel(sutherland_viscosity_pa_s(t), expected) < 1e-12


@given(st.floats(min_value=-1000.0, max_value=300_000.0))
def test_viscosity_is_sutherland_of_temperature_everywhere(z: float) -> None:
    state = us76(z)
    # Same formula on the same temperature: only rounding may differ.
    assert rel(state.dynamic_viscosity_pa_s, sutherland_viscosity_pa_s(state.temperature_k)) < 1e-12


# --- structure of the closed-form region --------------------------------------------------------------------

LAYER_BASES_KM = (0.0, 11.0, 20.0, 32.0, 47.0, 51.0, 71.0)
LAPSE_K_PER_KM = (-6.5, 0.0, 1.0, 2.8, 0.0, -2.8, -2.0)


@pytest.mark.parametrize(("h_base_km", "lapse"), list(zip(LAYER_BASES_KM, LAPSE_K_PER_KM, strict=True)))
def test_temperature_gradient_in_each_layer(h_base_km: float, lapse: float) -> None:
    # Two geopotential altitudes inside the layer (and below 80 km, where kinetic = molecular temperature).
    h1 = h_base_km * 1000.0 + 500.0
    h2 = min(h1 + 3000.0, 79_000.0)
    dt_dh = (us76(geometric(h2)).temperature_k - us76(geometric(h1)).temperature_k) / (h2 - h1)
    # Linear in geopotential altitude by definition: any error is rounding (1e-9 K/m).
    assert dt_dh == pytest.approx(lapse / 1000.0, abs=1e-9)


def boundaries() -> list[float]:
    """Geometric altitudes of the joins up to 86 km: the 6 inner layer bases, Table 8's rows and 86 km."""
    layer = [geometric(h * 1000.0) for h in LAYER_BASES_KM[1:]]
    table8 = [80_000.0 + 500.0 * k for k in range(1, 12)]
    return [*layer, *table8, 86_000.0]


# Table I rows above 86 km and the 91 km temperature-profile join (110 and 120 km are rows too).
ABOVE_86_JOINS = sorted({91_000.0, *(1000.0 * k for k in TABLE_I_NODES_KM[1:])})


def jumps(z: float) -> list[float]:
    below, above = us76(z - 1e-6), us76(z + 1e-6)
    return [rel(getattr(above, f.name), getattr(below, f.name)) for f in dataclasses.fields(AirState)]


@pytest.mark.parametrize("z", boundaries())
def test_continuity_at_closed_form_boundaries(z: float) -> None:
    # Over 2 micrometres the true change is ~3e-10 relative; a wrong base value or a layer off by one would
    # jump by 1e-3 or more. 1e-6 also holds at 86 km, where the standard's rounded T7 = 186.8673 K meets the
    # closed form's 186.8672 K (5e-7).
    assert max(jumps(z)) < 1e-6


@pytest.mark.parametrize("z", ABOVE_86_JOINS)
def test_continuity_above_86_km(z: float) -> None:
    # The standard's rounded temperature constants leave a 1.1e-6 step at 110 km (the ellipse ends at
    # 240.0003 K, the linear segment starts at 240 K); 1e-5 allows that and nothing bigger.
    assert max(jumps(z)) < 1e-5


@given(
    st.floats(min_value=-1000.0, max_value=300_000.0),
    st.floats(min_value=0.01, max_value=301_000.0),
)
def test_density_and_pressure_decrease_with_altitude(z: float, dz: float) -> None:
    # Gaps of 1 cm and more change density by >= 4e-7 relative even at 300 km, far above rounding, so the
    # strict inequality is meaningful.
    lo, hi = us76(z), us76(z + dz)
    assert hi.density_kg_m3 < lo.density_kg_m3
    assert hi.pressure_pa < lo.pressure_pa


def test_density_and_pressure_decrease_on_a_dense_grid() -> None:
    # Every 25 m from -1 km to 200 km, so no interval of the upper table is skipped by chance.
    prev = us76(-1000.0)
    for i in range(1, 8041):
        cur = us76(-1000.0 + 25.0 * i)
        assert cur.density_kg_m3 < prev.density_kg_m3
        assert cur.pressure_pa < prev.pressure_pa
        prev = cur


def dlnp_dz_over_hydrostatic(z: float) -> float:
    """Numerical d ln p / dZ divided by the hydrostatic -g rho / p at the same altitude, minus 1."""
    a, b, mid = us76(z - 0.5), us76(z + 0.5), us76(z)
    dlnp = math.log(b.pressure_pa) - math.log(a.pressure_pa)
    return dlnp / (-gravity(z) * mid.density_kg_m3 / mid.pressure_pa) - 1.0


@given(st.floats(min_value=-999.0, max_value=85_999.0))
def test_closed_form_region_is_hydrostatic(z: float) -> None:
    # dp/dZ = -rho g exactly in the closed forms; the 1 m central difference is accurate to ~1e-10.
    assert abs(dlnp_dz_over_hydrostatic(z)) < 1e-6


@given(st.floats(min_value=110_001.0, max_value=149_999.0))
def test_upper_table_is_nearly_hydrostatic_above_110_km(z: float) -> None:
    # The published pressures follow -g M / (R* T) to 0.3 % here (species diffusion makes the rest); an
    # interpolation error (wrong slope or coefficient) would show as a several-percent deviation.
    assert abs(dlnp_dz_over_hydrostatic(z)) < 5e-3


@given(st.floats(min_value=86_001.0, max_value=109_999.0))
def test_upper_table_is_roughly_hydrostatic_86_to_110_km(z: float) -> None:
    # Below 100 km the standard integrates N2 with the sea-level M0 rather than the local M, so the
    # published slope of ln p differs from the local-M hydrostatic one by up to 1.8 % (at the 100 km break).
    # 2.5 % still catches a broken interpolant, whose slope would be off by tens of percent.
    assert abs(dlnp_dz_over_hydrostatic(z)) < 2.5e-2


def ln_p(z: float) -> float:
    return math.log(us76(z).pressure_pa)


@pytest.mark.parametrize("i", range(1, len(TABLE_I_NODES_KM) - 1))
def test_interpolant_slope_at_nodes_lies_between_published_secants(i: int) -> None:
    # ln p is smooth and convex between the tabulated rows, so its slope at a row lies between the slopes
    # of the chords to its neighbours; slopes imposed from outside the data (e.g. hydrostatic with the
    # local M below 100 km, off by up to 1.8 %) leave that interval. Numerical slopes over 1 m are exact
    # to ~1e-9 relative, far inside the gaps between chords (>= 7e-4 relative).
    z0, z1, z2 = (1000.0 * TABLE_I_NODES_KM[j] for j in (i - 1, i, i + 1))
    chord_lo, chord_hi = sorted(((ln_p(z1) - ln_p(z0)) / (z1 - z0), (ln_p(z2) - ln_p(z1)) / (z2 - z1)))
    for slope in (ln_p(z1) - ln_p(z1 - 1.0), ln_p(z1 + 1.0) - ln_p(z1)):
        assert chord_lo <= slope <= chord_hi


def test_slope_break_at_100_km() -> None:
    # The published pressures bend sharply at 100 km (chords 99-100 and 100-101 km differ by 4 %): the
    # standard switches N2 from the mixed M0 to its own weight there. One-sided slopes at 100 km must each
    # stay near their own side's chord; a smooth interpolant would put both near the middle (0.5).
    s_below = (ln_p(100_000.0) - ln_p(99_000.0)) / 1000.0
    s_above = (ln_p(101_000.0) - ln_p(100_000.0)) / 1000.0
    left = ln_p(100_000.0) - ln_p(99_999.0)
    right = ln_p(100_001.0) - ln_p(100_000.0)
    gap = abs(s_above - s_below)
    assert abs(left - s_below) < 0.25 * gap
    assert abs(right - s_above) < 0.25 * gap


@given(st.floats(min_value=150_001.0, max_value=1_000_000.0))
def test_continuation_above_150_km_is_isothermal_and_hydrostatic(z: float) -> None:
    top, state = us76(150_000.0), us76(z)
    assert state.temperature_k == top.temperature_k
    assert state.speed_of_sound_m_s == top.speed_of_sound_m_s
    # p / rho = R* T / M stays put when T and M do (rounding only).
    assert rel(state.pressure_pa / state.density_kg_m3, top.pressure_pa / top.density_kg_m3) < 1e-12
    # Exactly hydrostatic in a 1/r^2 field: the central difference is the only error.
    assert abs(dlnp_dz_over_hydrostatic(z)) < 1e-6


def test_extrapolation_at_200_km_is_close_to_published() -> None:
    # Published 2.541e-10 kg/m^3 at 200 km. The isothermal continuation is documented as ~2 % low there
    # (the real thermosphere keeps warming); 5 % bounds that and fails if the continuation is mis-scaled.
    assert rel(us76(200_000.0).density_kg_m3, 2.541e-10) < 0.05


@given(st.floats(min_value=-1000.0, max_value=300_000.0))
def test_state_is_ideal_gas_with_plausible_molecular_weight(z: float) -> None:
    state = us76(z)
    m = state.density_kg_m3 * R_STAR * state.temperature_k / state.pressure_pa
    if z < 80_000.0:
        # Fully mixed below 80 km: M = M0 to rounding.
        assert rel(m, M0) < 1e-12
    else:
        # Table 8 takes M down to 0.999579 M0 at 86 km; Table I to 24.10 kg/kmol at 150 km.
        assert 24.09 < m <= M0 * (1.0 + 1e-12)
    # a^2 = gamma R* T / M with the same M: rounding only.
    assert rel(state.speed_of_sound_m_s**2, GAMMA * R_STAR * state.temperature_k / m) < 1e-12


# US76 Table 8: M/M0 at geometric 80.0, 80.5, ..., 86.0 km.
TABLE_8 = (
    1.000000, 0.999996, 0.999989, 0.999971, 0.999941, 0.999909, 0.999870,
    0.999829, 0.999786, 0.999741, 0.999694, 0.999641, 0.999579,
)  # fmt: skip


@pytest.mark.parametrize(("k", "ratio"), list(enumerate(TABLE_8)))
def test_molecular_weight_ratio_80_to_86_km(k: int, ratio: float) -> None:
    # Kinetic temperature is the molecular-scale one (layer 71-84.852 km', -2.0 K/km') times M/M0.
    z = 80_000.0 + 500.0 * k - (1e-6 if k == 12 else 0.0)  # 86 km itself is where the table takes over
    h = R0 * z / (R0 + z)
    t_molecular = 214.65 - 2.0e-3 * (h - 71_000.0)
    # Rounding only (1e-9): a wrong or missing ratio is off by at least 1e-6, the table's last digit.
    assert rel(us76(z).temperature_k, t_molecular * ratio) < 1e-9


def test_below_ground_uses_first_layer() -> None:
    state = us76(-500.0)
    h = R0 * -500.0 / (R0 - 500.0)
    t = 288.15 - 6.5e-3 * h
    # Same closed form as above ground: rounding only.
    assert rel(state.temperature_k, t) < 1e-12
    assert rel(state.pressure_pa, 101_325.0 * (288.15 / t) ** (G0 * M0 / (R_STAR * -6.5e-3))) < 1e-12
    assert us76(-1000.0).density_kg_m3 > state.density_kg_m3 > us76(0.0).density_kg_m3


@pytest.mark.parametrize("z", [-1000.001, -5000.0, -math.inf, math.nan, math.inf])
def test_rejects_altitudes_outside_the_model(z: float) -> None:
    with pytest.raises(ValueError):
        us76(z)
    with pytest.raises(ValueError):
        exponential(z)


# --- exponential model --------------------------------------------------------------------------------------

RHO0 = 1.225426
H_SCALE = 7254.24


def test_exponential_density() -> None:
    # Closed form exp(-z/H): rounding only.
    assert rel(exponential(0.0).density_kg_m3, RHO0) < 1e-12
    assert rel(exponential(H_SCALE).density_kg_m3, RHO0 / math.e) < 1e-12
    assert rel(exponential(3.0 * H_SCALE).density_kg_m3, RHO0 / math.e**3) < 1e-12


@given(st.floats(min_value=-1000.0, max_value=300_000.0))
def test_exponential_takes_the_rest_from_us76_consistently(z: float) -> None:
    e, u = exponential(z), us76(z)
    assert e.temperature_k == u.temperature_k
    assert e.speed_of_sound_m_s == u.speed_of_sound_m_s
    assert e.dynamic_viscosity_pa_s == u.dynamic_viscosity_pa_s
    # Pressure is rho R* T / M with US76's T and M: the gas constant of the state matches US76's.
    assert (
        rel(
            e.pressure_pa / (e.density_kg_m3 * e.temperature_k),
            u.pressure_pa / (u.density_kg_m3 * u.temperature_k),
        )
        < 1e-12
    )


def test_exponential_sea_level_pressure() -> None:
    # rho0 = 1.225426 is 0.035 % above US76's 1.2250, so pressure at 0 m is p0 scaled by that ratio.
    assert rel(exponential(0.0).pressure_pa, 101_325.0 * RHO0 / us76(0.0).density_kg_m3) < 1e-12


# --- API ----------------------------------------------------------------------------------------------------


def test_atmosphere_model_selects_by_name() -> None:
    assert atmosphere_model("us76") is us76
    assert atmosphere_model("exponential") is exponential
    with pytest.raises(ValueError):
        atmosphere_model("isa")  # type: ignore[arg-type]


def test_air_state_is_frozen_and_slotted() -> None:
    state = us76(1000.0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        state.pressure_pa = 0.0  # type: ignore[misc]
    assert not hasattr(state, "__dict__")
    assert [f.name for f in dataclasses.fields(AirState)] == [
        "temperature_k",
        "pressure_pa",
        "density_kg_m3",
        "speed_of_sound_m_s",
        "dynamic_viscosity_pa_s",
    ]
