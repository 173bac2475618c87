"""Force models: grid-fin and cold-gas symmetry, fin forces at hand-computed points, body aerodynamics in
both flight directions, thrust moments."""

from __future__ import annotations

import math

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from plant.body_aero import BodyAeroModel
from plant.cold_gas import ColdGasModel
from plant.grid_fins import GridFinModel
from tests.conftest import make_mission

VEHICLE = make_mission("thesis_openloop").vehicle
FINS = GridFinModel(VEHICLE.grid_fins)
GAS = ColdGasModel(VEHICLE.cold_gas)
AERO = BodyAeroModel(VEHICLE.aero)
X_CM = 16.0
RHO, MU, A = 0.05, 1.5e-5, 300.0
D10 = math.radians(10.0)


def fin_wrench(u: float, v: float, w: float, d: tuple[float, float, float, float], rho: float = RHO, a: float = A):
    return FINS.wrench(u, v, w, d, 1.0, rho, MU, a, X_CM)


@pytest.mark.parametrize("u", [-900.0, 900.0, -150.0])  # tail-first supersonic, nose-first, subsonic
def test_symmetric_fin_deflection_is_a_pure_roll_moment(u: float) -> None:
    fx, fy, fz, mx, my, mz = fin_wrench(u, 0.0, 0.0, (D10, D10, D10, D10))
    assert abs(mx) > 1e3
    scale = abs(mx)
    for value in (fy, fz, my, mz):
        assert abs(value) < 1e-9 * scale
    assert fx * u < 0.0  # the fins' drag opposes the axial flow


@pytest.mark.parametrize("u", [-900.0, -150.0])
def test_antisymmetric_pairs_are_pure_pitch_or_yaw(u: float) -> None:
    # Fin i sits at azimuth 45 + 90 (i - 1) deg from +y towards +z, its normal force along the tangent.
    # (+, -, -, +) puts every normal force's z component the same way: body z force, a pitch moment;
    # (-, -, +, +) does the same for y: a yaw moment. No roll and no cross-axis terms either way.
    pitch = fin_wrench(u, 0.0, 0.0, (D10, -D10, -D10, D10))
    yaw = fin_wrench(u, 0.0, 0.0, (-D10, -D10, D10, D10))
    _, fy, fz, mx, my, mz = pitch
    assert abs(my) > 1e3 and abs(fz) > 1e2
    for value in (fy, mx, mz):
        assert abs(value) < 1e-9 * abs(my)
    _, fy, fz, mx, my, mz = yaw
    assert abs(mz) > 1e3 and abs(fy) > 1e2
    for value in (fz, mx, my):
        assert abs(value) < 1e-9 * abs(mz)


@settings(max_examples=60, deadline=None)
@given(
    u=st.floats(-1500.0, 1500.0).filter(lambda x: abs(x) > 1.0),
    v=st.floats(-200.0, 200.0),
    w=st.floats(-200.0, 200.0),
    d=st.tuples(*[st.floats(-0.4, 0.4)] * 4),
)
def test_fin_model_mirror_symmetry(u: float, v: float, w: float, d: tuple[float, float, float, float]) -> None:
    # Mirroring in the x-z plane (y -> -y) maps fin 1 (45 deg) <-> 2 (135 deg) and 3 <-> 4, and each
    # fin's tangential direction onto minus its image's, so deflections change sign. The mirrored
    # wrench must come out mirrored: Fy, Mx, Mz flip sign, the rest stay.
    base = fin_wrench(u, v, w, d)
    mirrored = fin_wrench(u, -v, w, (-d[1], -d[0], -d[3], -d[2]))
    signs = (1, -1, 1, -1, 1, -1)
    for b, m, s in zip(base, mirrored, signs, strict=True):
        assert m == pytest.approx(s * b, rel=1e-9, abs=1e-6)


def test_fin_force_supersonic_hand_point() -> None:
    # Fin 1 alone at +10 deg, axial tail-first flow u = -1000 m/s, rho 0.01, a 300 (M = 3.33).
    # s = sign(u) = -1, alpha_eff = s * delta = -10 deg; eq. 25 in degrees:
    #   f_delta = 0.02 (-10) / (1 + 10/25) = -0.142857; f_alpha = 0.067 (-10) / (1 + 10/90) = -0.603
    #   coupling = 1 - 0.02 * 10 / (1 + (10/25)^2) = 0.827586; C_N = -0.641892
    # N = q S C_N = 0.5 * 0.01 * 1000^2 * 21 * -0.641892 = -67398.6 N along e_n1 = (0, -sin45, cos45).
    fx, fy, fz, mx, _, _ = FINS.wrench(-1000.0, 0.0, 0.0, (D10, 0.0, 0.0, 0.0), 1.0, 0.01, MU, 300.0, X_CM)
    normal = -67398.62
    assert fy == pytest.approx(-normal * math.sqrt(0.5), rel=1e-6)
    assert fz == pytest.approx(normal * math.sqrt(0.5), rel=1e-6)
    assert mx == pytest.approx(5.33 * normal, rel=1e-6)  # r_fin * N, the fin's roll moment
    assert fx > 0.0  # tail-first: axial flow from the base, drag pushes towards +x


def test_fin_force_subsonic_hand_point() -> None:
    # Fin 1 alone at +10 deg, u = -200 m/s, rho 1.0, a 340 (M = 0.588). alpha_eff = -0.174533 rad;
    # eq. 26: C_N_alpha = 0.067 * 180/pi = 3.838817 /rad, C_N0 = 3.838817 * -0.174533 / (1 + pi/6 * 0.030462)
    # = -0.659489; eq. 27: * (1 - 0.588^2)^(1/6) = 0.931672 -> C_N = -0.614417;
    # N = 0.5 * 1 * 200^2 * 21 * C_N.
    _, fy, fz, _, _, _ = FINS.wrench(-200.0, 0.0, 0.0, (D10, 0.0, 0.0, 0.0), 1.0, 1.0, MU, 340.0, X_CM)
    normal = -258055.15
    assert fz == pytest.approx(normal * math.sqrt(0.5), rel=1e-6)
    assert fy == pytest.approx(-normal * math.sqrt(0.5), rel=1e-6)


def test_transonic_blend_is_continuous_and_dips() -> None:
    # The blend meets eq. 27 at M = 0.8 and eq. 25 at M = 1.4 with no step, and is weakest in between.
    def cn(mach: float) -> float:
        return FINS.cn(-D10, -D10, mach)

    assert cn(0.8 + 1e-9) == pytest.approx(cn(0.8), rel=1e-6)
    assert cn(1.4 - 1e-9) == pytest.approx(cn(1.4), rel=1e-6)
    assert abs(cn(1.1)) < 0.2 * min(abs(cn(0.8)), abs(cn(1.4)))


def test_cold_gas_patterns() -> None:
    # Errata: both pods at 1500 N pushing the same way give 1500 * 2 * (42 - x_cm) of pitch moment.
    _, fy, fz, mx, my, mz = GAS.wrench(1.0, 0.0, 1.0, 0.0, X_CM)
    assert my == pytest.approx(-2 * 1500.0 * (42.0 - X_CM))
    assert fz == pytest.approx(3000.0) and fy == 0.0 and mx == 0.0 and mz == 0.0
    _, fy, fz, mx, my, mz = GAS.wrench(1.0, 0.0, -1.0, 0.0, X_CM)  # opposite: pure roll
    assert mx == pytest.approx(2 * 1500.0 * 1.83) and fy == fz == my == mz == 0.0
    _, fy, fz, mx, my, mz = GAS.wrench(0.0, 1.0, 0.0, 1.0, X_CM)  # both along +y: yaw
    assert mz == pytest.approx(2 * 1500.0 * (42.0 - X_CM)) and fz == mx == my == 0.0
    _, fy, fz, _, _, _ = GAS.wrench(1.0, 1.0, 0.0, 0.0, X_CM)  # pod 1 diagonal: capped at 1500 N
    assert fy == pytest.approx(1500.0 / math.sqrt(2)) and fz == pytest.approx(1500.0 / math.sqrt(2))


def test_errata_cold_gas_pitch_authority_at_m0() -> None:
    # 7.6e4 N m and 2.4e-3 rad/s^2 at m0 (x_cm 16.62 m, I_yy 3.147e7).
    _, _, _, _, my, _ = GAS.wrench(1.0, 0.0, 1.0, 0.0, 16.62)
    assert abs(my) == pytest.approx(7.6e4, rel=0.01)
    assert abs(my) / 3.147e7 == pytest.approx(2.4e-3, rel=0.02)


@pytest.mark.parametrize("alpha_deg", [5.0, 20.0, 50.0, 89.0])
def test_body_aero_mirrors_between_nose_first_and_tail_first(alpha_deg: float) -> None:
    # Folding the flow angle into [0, 90] deg: tail-first at 180 - alpha sees the same coefficients as
    # nose-first at alpha, and the force mirrors in x (drag and lift follow the real flow).
    speed, a = 800.0, math.radians(alpha_deg)
    nose = AERO.wrench(speed * math.cos(a), 0.0, speed * math.sin(a), 0.02, X_CM)
    tail = AERO.wrench(-speed * math.cos(a), 0.0, speed * math.sin(a), 0.02, X_CM)
    assert tail[0] == pytest.approx(-nose[0], rel=1e-12)
    assert tail[2] == pytest.approx(nose[2], rel=1e-12)
    assert nose[2] < 0.0  # the normal force opposes the crossflow (eq. 23 with positive CL, CD)


def test_body_aero_lift_falls_to_zero_at_broadside() -> None:
    # Nose-first at 80 deg: the lift is on its straight line from CL(75 deg) of eq. 20 to zero at 90 deg,
    # two thirds of the way up; the drag is eq. 20's.
    speed, a, rho = 12.0, math.radians(80.0), 1.2
    q_s = 0.5 * rho * speed**2 * 173.85
    cl = (-0.2070 + 1.676 * math.radians(75.0)) * 10.0 / 15.0
    cd = 0.07854 - 0.3529 * a + 2.040 * a * a
    fx, _, fz, *_ = AERO.wrench(speed * math.cos(a), 0.0, speed * math.sin(a), rho, X_CM)
    assert fx == pytest.approx(q_s * (cl * math.sin(a) - cd * math.cos(a)), rel=1e-12)
    assert fz == pytest.approx(q_s * (-cl * math.cos(a) - cd * math.sin(a)), rel=1e-12)


@pytest.mark.parametrize("speed", [5.0, 12.0, 300.0])
def test_body_aero_is_continuous_through_broadside(speed: float) -> None:
    # A flow passing 90 deg turns the fold's nose-first reading into the tail-first one. The force must not
    # jump: with eq. 20's CL(90 deg) = 2.43 the axial force would flip from +L to -L (2 CL q S, 74 kN in a
    # 12 m/s wind at sea level). Either side of broadside by 1e-6 rad, the lift's ramp (slope CL(75)/15 deg,
    # 7.6 per rad) and the drag's slope move the force by about 1e-5 q S.
    rho, eps = 1.2, 1e-6
    q_s = 0.5 * rho * speed**2 * 173.85
    before = AERO.wrench(-speed * math.sin(eps), 0.0, speed * math.cos(eps), rho, X_CM)
    after = AERO.wrench(speed * math.sin(eps), 0.0, speed * math.cos(eps), rho, X_CM)
    for b, c in zip(before[:3], after[:3], strict=True):
        assert abs(b - c) < 1e-4 * q_s
    assert abs(before[0]) < 1e-4 * q_s  # no axial force in pure crossflow
    assert before[2] == pytest.approx(-q_s * (0.07854 - 0.3529 * math.pi / 2 + 2.040 * (math.pi / 2) ** 2), rel=1e-5)


def test_body_aero_matches_eq_23_nose_first() -> None:
    # Nose-first at alpha = 30 deg, beta = 0: F_x = L sin a - D cos a, F_z = -L cos a - D sin a.
    speed, a, rho = 500.0, math.radians(30.0), 0.1
    q_s = 0.5 * rho * speed**2 * 173.85
    cl = -0.2070 + 1.676 * a
    cd = 0.07854 - 0.3529 * a + 2.040 * a * a
    fx, fy, fz, _, my, _ = AERO.wrench(speed * math.cos(a), 0.0, speed * math.sin(a), rho, X_CM)
    assert fx == pytest.approx(q_s * (cl * math.sin(a) - cd * math.cos(a)), rel=1e-12)
    assert fz == pytest.approx(q_s * (-cl * math.cos(a) - cd * math.sin(a)), rel=1e-12)
    assert fy == 0.0
    assert my == pytest.approx(-(14.0 - X_CM) * fz, rel=1e-12)  # applied at x_cp = 14 m from the base
