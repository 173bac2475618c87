"""Control allocation: the effectiveness matrix, and the QP and pseudo-inverse allocators against their bounds."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fsw import allocation
from fsw.allocation import (
    FIN,
    GAS,
    GIMBAL,
    N_U,
    AllocationResult,
    Effectiveness,
    EffectivenessCache,
    FlightCondition,
    PinvAllocator,
    QpAllocator,
    _bounds,
    effectiveness,
)
from fsw.params import ParamStore
from fsw.vehicle_model import FINS, VehicleModel
from tests.conftest import make_mission

DT = 0.01  # the FSW frame
MODEL = VehicleModel(make_mission("terminal_descent"))
PARAMS = ParamStore()
W_EFFORT, W_RATE = PARAMS["ALLOC_W_EFFORT"], PARAMS["ALLOC_W_RATE"]
W_GIMBAL = PARAMS["ALLOC_W_GIMBAL"]
# The flight weights on each actuator's effort: the gimbal's above the rest (fsw/allocation.py).
W_EFFORT_U = np.where(np.arange(N_U) < GIMBAL.stop, W_GIMBAL, W_EFFORT)
X_CM = MODEL.x_cm_m(31_000.0)
# Dynamic pressure and axial airspeed at and below which the fins are left alone.
FIN_QBAR = allocation.FIN_MIN_QBAR_PA
FIN_AXIAL = allocation.FIN_MIN_AXIAL_AIRSPEED_M_S


def condition(**changes: float | bool) -> FlightCondition:
    base: dict[str, float | bool] = {
        "thrust_n": 854_000.0,
        "dynamic_pressure_pa": 20_000.0,
        "mach": 2.0,
        "flow_sign": -1.0,
        "axial_airspeed_m_s": 150.0,
        "x_cm_m": X_CM,
        "fins_deployed": True,
        "cold_gas": True,
    }
    base.update(changes)
    return FlightCondition(**base)  # type: ignore[arg-type]


@st.composite
def flight_conditions(draw: st.DrawFn) -> FlightCondition:
    mass = draw(st.floats(MODEL.dry_mass_kg, 228_000.0))
    return FlightCondition(
        # No subnormal thrust: np.linalg.pinv overflows on it (test_pinv_with_a_subnormal_thrust).
        thrust_n=draw(st.one_of(st.just(0.0), st.floats(0.0, 2.5e6, allow_subnormal=False))),
        # Zero, around the fins' cut-off, or anything up to max-q.
        dynamic_pressure_pa=draw(
            st.one_of(st.just(0.0), st.floats(0.5 * FIN_QBAR, 2.0 * FIN_QBAR), st.floats(0.0, 50e3))
        ),
        mach=draw(st.floats(0.3, 5.0)),
        flow_sign=draw(st.sampled_from([-1.0, 1.0])),
        # Around the fins' cut-off, or anything up to the entry burn's.
        axial_airspeed_m_s=draw(st.one_of(st.floats(0.5 * FIN_AXIAL, 2.0 * FIN_AXIAL), st.floats(0.0, 2_000.0))),
        x_cm_m=MODEL.x_cm_m(mass),
        fins_deployed=draw(st.booleans()),
        cold_gas=draw(st.booleans()),
    )


u_vectors = st.lists(st.floats(-1.0, 1.0), min_size=N_U, max_size=N_U).map(np.array)


def reach(eff: Effectiveness) -> np.ndarray:
    """Per axis, the largest moment magnitude the actuators could give together (each at its limit)."""
    return np.sum(np.abs(eff.B), axis=1)


def check_result(result: AllocationResult, request: np.ndarray, eff: Effectiveness, u_prev: np.ndarray) -> None:
    """What every allocation must satisfy, feasible or not."""
    low, high = _bounds(eff, u_prev, DT)
    assert result.u.shape == (N_U,)
    # 1e-9: the allocators clip to the bounds, so only round-off could put u outside.
    assert np.all(result.u >= low - 1e-9), (result.u - low).min()
    assert np.all(result.u <= high + 1e-9), (result.u - high).max()
    assert np.all(np.abs(result.u) <= 1.0 + 1e-9)
    # Rate limit on its own terms too: no actuator moved more than rate * dt (1e-9 as above).
    assert np.all(np.abs(result.u - u_prev) <= eff.rate_per_s * DT + 1e-9)
    scale = 1.0 + float(np.linalg.norm(request))
    np.testing.assert_allclose(result.achieved_n_m, eff.B @ result.u, rtol=0.0, atol=1e-9 * scale)
    np.testing.assert_allclose(result.unallocated_n_m, request - result.achieved_n_m, rtol=0.0, atol=1e-9 * scale)
    assert result.solve_time_s >= 0.0


def objective(eff: Effectiveness, u: np.ndarray, request: np.ndarray, u_prev: np.ndarray) -> float:
    """The QP's cost, in the allocator's own normalisation (moments over max |B|)."""
    scale = max(float(np.max(np.abs(eff.B))), 1.0)
    r = (eff.B @ u - request) / scale
    return float(r @ r + W_EFFORT_U @ (u * u) + W_RATE * ((u - u_prev) @ (u - u_prev)))


# ======================================== effectiveness ====================================================
def test_gimbal_only_with_thrust() -> None:
    off = effectiveness(MODEL, condition(thrust_n=0.0))
    assert not off.available[GIMBAL].any()
    assert np.all(off.B[:, GIMBAL] == 0.0)
    assert not effectiveness(MODEL, condition(thrust_n=1.0)).available[GIMBAL].any()  # a newton is no engine
    on = effectiveness(MODEL, condition(thrust_n=2.0))
    assert on.available[GIMBAL].all()


def test_positive_gimbal_pitch_gives_positive_pitch_moment() -> None:
    thrust = 854_000.0
    eff = effectiveness(MODEL, condition(thrust_n=thrust))
    lever = X_CM - MODEL.x_engine_m
    assert lever > 0.0  # the engines are aft of the centre of mass
    expected = thrust * lever * MODEL.gimbal_max_rad
    # Exact up to the order of the product: 1e-12 relative.
    assert eff.B[1, 0] == pytest.approx(expected, rel=1e-12)
    assert eff.B[2, 1] == pytest.approx(expected, rel=1e-12)
    assert eff.B[0, 0] == eff.B[2, 0] == eff.B[0, 1] == eff.B[1, 1] == 0.0  # small angles: no cross-coupling


@pytest.mark.parametrize(
    ("deployed", "qbar", "available"),
    [
        (True, FIN_QBAR, False),
        (True, math.nextafter(FIN_QBAR, math.inf), True),
        (False, 50e3, False),
        (True, 0.0, False),
    ],
)
def test_fins_only_deployed_and_above_the_cut_off(deployed: bool, qbar: float, available: bool) -> None:
    eff = effectiveness(MODEL, condition(fins_deployed=deployed, dynamic_pressure_pa=qbar))
    assert bool(eff.available[FIN].all()) is available
    assert bool(eff.available[FIN].any()) is available
    assert bool(np.any(eff.B[:, FIN] != 0.0)) is available


@pytest.mark.parametrize(
    ("axial_m_s", "available"),
    [(FIN_AXIAL, False), (math.nextafter(FIN_AXIAL, math.inf), True), (0.0, False), (100.0, True)],
)
def test_fins_only_where_the_air_has_a_direction_along_the_axis(axial_m_s: float, available: bool) -> None:
    # Their effect reverses with the axial flow: below a few m/s of it (a slow fall in a crosswind, the
    # wind estimate's error) the FSW cannot tell which way they work.
    eff = effectiveness(MODEL, condition(axial_airspeed_m_s=axial_m_s))
    assert bool(eff.available[FIN].all()) is available
    assert bool(np.any(eff.B[:, FIN] != 0.0)) is available


def test_the_gimbal_leaves_to_the_fins_what_they_can_do() -> None:
    # The landing burn's condition (one engine near the floor, 1 kPa), a pitch moment of half what the fins
    # reach. No rate term: this is the split the effort weights settle on frame after frame.
    eff = effectiveness(MODEL, condition(thrust_n=400_000.0, dynamic_pressure_pa=1_000.0, mach=0.1, cold_gas=False))
    request = np.array([0.0, 0.5 * float(np.sum(np.abs(eff.B[1, FIN]))), 0.0])

    def gimbal_share(w_gimbal: float) -> float:
        result = QpAllocator(W_EFFORT, 0.0, w_gimbal).allocate(request, eff, np.zeros(N_U), 1.0)
        assert result.ok
        # Met within 1e-4 of the request (the effort weights trade ~2e-5 of it, OSQP's eps 1e-5 the rest).
        assert result.achieved_n_m[1] == pytest.approx(request[1], rel=1e-4)
        return float(eff.B[1, GIMBAL] @ result.u[GIMBAL]) / float(request[1])

    # By hand, with the weights as the only difference: the gimbal's share goes as its B^2 / w against the
    # four fins' (about equal B): 1 / (1 + 4) = 0.2 at equal weights (0.27 measured: the fins also have to
    # cancel each other's roll and yaw), 1 / (1 + 4 * 30) = 0.008 at the flight weights.
    assert gimbal_share(W_EFFORT) > 0.2
    assert gimbal_share(W_GIMBAL) < 0.02


@pytest.mark.parametrize("flow_sign", [-1.0, 1.0])
def test_symmetric_fin_pattern_is_pure_roll(flow_sign: float) -> None:
    eff = effectiveness(MODEL, condition(flow_sign=flow_sign))
    column_sum = eff.B[:, FIN] @ np.ones(4)
    per_rad = 20_000.0 * MODEL.fin_area_m2 * MODEL.fin_slope_per_rad(2.0) * flow_sign
    assert column_sum[0] == pytest.approx(4.0 * per_rad * MODEL.fin_max_rad * MODEL.fin_r_m, rel=1e-12)
    # Four fins 90 deg apart: their normal directions cancel; 1e-9 of the roll is round-off of sin/cos.
    assert np.all(np.abs(column_sum[1:]) <= 1e-9 * abs(column_sum[0]))
    # And the anti-symmetric pair pattern is pitch/yaw with no roll.
    pair = eff.B[:, FIN] @ np.array([1.0, 0.0, -1.0, 0.0])
    assert abs(pair[0]) <= 1e-9 * abs(column_sum[0])
    assert np.hypot(pair[1], pair[2]) > 0.1 * abs(column_sum[0])


def test_fin_columns_follow_the_fin_normals() -> None:
    eff = effectiveness(MODEL, condition(flow_sign=1.0))
    d = MODEL.fin_x_m - X_CM
    for i, fin in enumerate(FINS):
        n_y, n_z = fin.e_n
        column = eff.B[:, 2 + i]
        # Pitch and yaw moment of a fin force along e_n applied d ahead of the centre of mass.
        assert column[1] / column[0] == pytest.approx(-d * n_z / MODEL.fin_r_m, rel=1e-12)
        assert column[2] / column[0] == pytest.approx(d * n_y / MODEL.fin_r_m, rel=1e-12)


def test_cold_gas_only_when_enabled_and_its_signs() -> None:
    off = effectiveness(MODEL, condition(cold_gas=False))
    assert not off.available[GAS].any()
    assert np.all(off.B[:, GAS] == 0.0)
    eff = effectiveness(MODEL, condition(cold_gas=True))
    assert eff.available[GAS].all()
    t = MODEL.gas_thrust_n
    d = MODEL.gas_x_m - X_CM
    assert d > 0.0  # the pods are forward of the centre of mass
    for z_col in (6, 8):  # the pods' z thrusters
        assert eff.B[1, z_col] == pytest.approx(-d * t, rel=1e-12)
        assert eff.B[2, z_col] == 0.0
    assert eff.B[0, 6] == pytest.approx(MODEL.gas_r_m * t, rel=1e-12)
    assert eff.B[0, 8] == pytest.approx(-MODEL.gas_r_m * t, rel=1e-12)  # opposite pods: opposite roll
    for y_col in (7, 9):
        np.testing.assert_allclose(eff.B[:, y_col], [0.0, 0.0, d * t], rtol=1e-12)


def test_nothing_available_gives_a_zero_matrix() -> None:
    eff = effectiveness(MODEL, condition(thrust_n=0.0, fins_deployed=False, cold_gas=False))
    assert not eff.available.any()
    assert np.all(eff.B == 0.0)
    # Rate limits are defined regardless (an unavailable actuator still parks at its rate).
    assert np.all(eff.rate_per_s > 0.0)


# ======================================== allocators =======================================================
@settings(max_examples=150, deadline=None)
@given(fc=flight_conditions(), u_frac=st.lists(st.floats(-0.8, 0.8), min_size=N_U, max_size=N_U))
def test_qp_reproduces_a_feasible_request(fc: FlightCondition, u_frac: list[float]) -> None:
    # u0 well inside the range; u_prev = u0 puts u0 inside the rate box for any dt (the box is centred on it),
    # and the rate term is then minimal at u0 too: a dt of 1 s opens the box to the full range as well.
    # The effort term would pull u towards 0 and trade up to ~0.7 % of the request for it (with only the cold
    # gas, whose roll arm is 15x shorter than its pitch arm, see the report), so it is off here: this is the
    # solver's accuracy on its own. test_qp_is_the_regularised_optimum covers the flight weights.
    eff = effectiveness(MODEL, fc)
    u0 = np.where(eff.available, np.array(u_frac), 0.0)
    request = eff.B @ u0
    norm = float(np.linalg.norm(request))
    assume(norm > 0.0)
    result = QpAllocator(0.0, W_RATE).allocate(request, eff, u0, 1.0)
    assert result.ok
    # 1e-3 relative: OSQP stops at eps 1e-5 on the normalised problem; what it leaves is ~1e-5 here. Its
    # tolerance is absolute, though, so tiny requests are met only to ~1e-5 of max |B|: a floor at 1e-4 of it.
    floor = 1e-4 * max(float(np.max(np.abs(eff.B))), 1.0)
    assert float(np.linalg.norm(result.achieved_n_m - request)) <= 1e-3 * norm + floor


@settings(max_examples=100, deadline=None)
@given(fc=flight_conditions(), u_frac=st.lists(st.floats(-0.8, 0.8), min_size=N_U, max_size=N_U))
def test_qp_is_the_regularised_optimum(fc: FlightCondition, u_frac: list[float]) -> None:
    # With the flight weights and no bound active (u_prev = u0 inside, wide box), the QP's minimiser is the
    # closed-form solution of (Bn'Bn + diag(w_e) + w_r I) u = Bn' mn + w_r u_prev.
    eff = effectiveness(MODEL, fc)
    u0 = np.where(eff.available, np.array(u_frac), 0.0)
    request = eff.B @ u0
    assume(float(np.linalg.norm(request)) > 0.0)
    scale = max(float(np.max(np.abs(eff.B))), 1.0)
    Bn = eff.B / scale
    H = Bn.T @ Bn + np.diag(W_EFFORT_U + W_RATE)
    u_star = np.linalg.solve(H, Bn.T @ (request / scale) + W_RATE * u0)
    assume(np.all(np.abs(u_star) < 0.99))  # bounds inactive, or the closed form does not apply
    result = QpAllocator(W_EFFORT, W_RATE, W_GIMBAL).allocate(request, eff, u0, 1.0)
    assert result.ok
    # Cost within 1e-5 of the optimum's. Not tighter, and u itself not compared: along B's null space (four
    # fins, three moments) the cost's curvature is only 2 (w_e + w_r) = 2.2e-3, so OSQP's eps of 1e-5 leaves u
    # there up to ~0.03 off the optimum (fins alone at Mach 1), costing up to ~4e-6; the moment is unaffected.
    j_star = objective(eff, u_star, request, u0)
    assert objective(eff, result.u, request, u0) <= j_star + 1e-5 * (1.0 + j_star)
    # The achieved moment within 1e-3 of the request norm of the optimum's, with the absolute floor of
    # test_qp_reproduces_a_feasible_request.
    atol = 1e-3 * float(np.linalg.norm(request)) + 1e-4 * scale
    np.testing.assert_allclose(result.achieved_n_m, eff.B @ u_star, rtol=0.0, atol=atol)


SHARED_QP = QpAllocator(W_EFFORT, W_RATE, W_GIMBAL)  # one solver across examples, warm-started, as in flight


@settings(max_examples=300, deadline=None)
@given(fc=flight_conditions(), demand=st.tuples(*[st.floats(-10.0, 10.0)] * 3), u_prev=u_vectors)
def test_limits_and_rate_limits_always_hold(
    fc: FlightCondition, demand: tuple[float, float, float], u_prev: np.ndarray
) -> None:
    eff = effectiveness(MODEL, fc)
    request = np.array(demand) * np.maximum(reach(eff), 1.0)  # up to 10x the authority on each axis
    failures = SHARED_QP.failures
    qp = SHARED_QP.allocate(request, eff, u_prev, DT)
    pinv = PinvAllocator().allocate(request, eff, u_prev, DT)
    for result in (qp, pinv):
        check_result(result, request, eff, u_prev)
    assert pinv.ok
    # A QP that did not converge says so, counts it, and hands over the clipped pseudo-inverse (see
    # test_qp_converges_from_a_cold_start for such a case).
    assert SHARED_QP.failures == failures + (0 if qp.ok else 1)
    if not qp.ok:
        np.testing.assert_array_equal(qp.u, pinv.u)


@settings(max_examples=300, deadline=None)
@given(fc=flight_conditions(), demand=st.tuples(*[st.floats(-10.0, 10.0)] * 3), u_prev=u_vectors)
def test_qp_no_worse_than_clipped_pseudo_inverse(
    fc: FlightCondition, demand: tuple[float, float, float], u_prev: np.ndarray
) -> None:
    eff = effectiveness(MODEL, fc)
    authority = reach(eff)
    request = np.array(demand) * authority
    assume(np.any(np.abs(request) > 1.01 * authority) and np.any(authority > 0.0))  # infeasible on some axis
    qp = QpAllocator(W_EFFORT, W_RATE, W_GIMBAL).allocate(request, eff, u_prev, DT)
    pinv = PinvAllocator().allocate(request, eff, u_prev, DT)
    scale = max(float(np.max(np.abs(eff.B))), 1.0)
    # The QP minimises the residual plus small effort and rate penalties, so the statement that holds is on
    # its cost: no worse than the clipped pseudo-inverse's. Tolerance 1e-5 relative: OSQP runs at
    # eps_rel = eps_abs = 1e-5, and its u error of that order moves a cost of ~|r|^2 by ~2 |r| 1e-5 (a
    # 1e-6 tolerance fails on fins at Mach 1 with the cold gas: 76.58032 against 76.58017).
    j_qp, j_pinv = objective(eff, qp.u, request, u_prev), objective(eff, pinv.u, request, u_prev)
    assert j_qp <= j_pinv + 1e-5 * (1.0 + j_pinv)
    # Hence on the residual: |r_qp|^2 <= |r_pinv|^2 + the penalties the pseudo-inverse's u would pay
    # (normalised units), plus the same 1e-5 relative.
    r_qp = float(np.linalg.norm(qp.unallocated_n_m)) / scale
    r_pinv = float(np.linalg.norm(pinv.unallocated_n_m)) / scale
    penalty = float(W_EFFORT_U @ (pinv.u * pinv.u)) + W_RATE * float((pinv.u - u_prev) @ (pinv.u - u_prev))
    assert r_qp**2 <= r_pinv**2 + penalty + 1e-5 * (1.0 + j_pinv)


# A flight's next condition: a new one, or the last with only what B ignores changed (in the coast the air
# moves every frame while only the pods act), or with one of B's terms nudged by a bit.
_IGNORED = {
    "dynamic_pressure_pa": st.floats(0.0, 50e3),
    "mach": st.floats(0.3, 5.0),
    "axial_airspeed_m_s": st.floats(0.0, 2_000.0),
    "flow_sign": st.sampled_from([-1.0, 1.0]),
    "thrust_n": st.floats(0.0, 1.0),
}


@st.composite
def condition_sequences(draw: st.DrawFn) -> list[FlightCondition]:
    sequence = [draw(flight_conditions())]
    for _ in range(draw(st.integers(1, 12))):
        last = sequence[-1]
        step = draw(st.sampled_from(["new", "ignored", "nudge"]))
        if step == "new":
            sequence.append(draw(flight_conditions()))
        elif step == "ignored":
            name = draw(st.sampled_from(sorted(_IGNORED)))
            sequence.append(dataclasses.replace(last, **{name: draw(_IGNORED[name])}))
        else:
            name = draw(st.sampled_from(["thrust_n", "dynamic_pressure_pa", "mach", "x_cm_m"]))
            sequence.append(dataclasses.replace(last, **{name: math.nextafter(getattr(last, name), math.inf)}))
    return sequence


@settings(max_examples=300, deadline=None)
@given(sequence=condition_sequences())
def test_the_cached_effectiveness_is_the_fresh_one_to_the_bit(sequence: list[FlightCondition]) -> None:
    """The cache hands back the last frame's arrays only when B would come out the same: every frame's B,
    availability and reach equal a fresh computation's exactly."""
    cache = EffectivenessCache(MODEL)
    for fc in sequence:
        eff, summed = cache(fc)
        fresh = effectiveness(MODEL, fc)
        assert eff.B.tobytes() == fresh.B.tobytes(), fc
        assert np.array_equal(eff.available, fresh.available), fc
        assert summed.tobytes() == reach(fresh).tobytes(), fc


def test_qp_can_leave_more_residual_than_pinv_by_design() -> None:
    # Why the literal "residual no worse than pinv + 1e-6" is not asserted: gimbal only, pitch asked at 1.01x
    # and yaw at 0.5x the authority. Both saturate pitch; the pseudo-inverse gives yaw exactly, the QP gives
    # yaw short by (w_g + w_r) / (1 + w_g + w_r) of it, for the effort it saves (w_g: the gimbal's weight).
    eff = effectiveness(MODEL, condition(fins_deployed=False, cold_gas=False))
    authority = reach(eff)
    request = np.array([0.0, 1.01, 0.5]) * authority
    u_prev = np.zeros(N_U)
    qp = QpAllocator(W_EFFORT, W_RATE, W_GIMBAL).allocate(request, eff, u_prev, 1.0)
    pinv = PinvAllocator().allocate(request, eff, u_prev, 1.0)
    assert pinv.unallocated_n_m[2] == pytest.approx(0.0, abs=1e-6 * authority[2])
    lam = W_GIMBAL + W_RATE
    # 2 % of the expected shortfall: OSQP's eps 1e-5 against a shortfall of ~2e-3 (normalised).
    assert qp.unallocated_n_m[2] == pytest.approx(0.5 * authority[2] * lam / (1.0 + lam), rel=0.02)
    excess = (np.linalg.norm(qp.unallocated_n_m) - np.linalg.norm(pinv.unallocated_n_m)) / np.linalg.norm(request)
    assert excess > 1e-6


def test_qp_converges_from_a_cold_start() -> None:
    # Found by hypothesis: engine lit, cold gas on, fins stowed (their bounds collapse to 0 = 0); pure yaw at
    # 6x the authority, the gimbal rate-limited around u_prev.
    fc = FlightCondition(2_036_353.0, 0.0, 1.0, -1.0, 0.0, 14.9, False, True)
    eff = effectiveness(MODEL, fc)
    u_prev = np.zeros(N_U)
    u_prev[0] = 0.125
    qp = QpAllocator(W_EFFORT, W_RATE, W_GIMBAL)
    result = qp.allocate(np.array([0.0, 0.0, 6.0]) * reach(eff), eff, u_prev, DT)
    assert result.ok
    assert qp.failures == 0


def test_pinv_with_a_subnormal_thrust() -> None:
    eff = effectiveness(MODEL, condition(thrust_n=2.2250738585e-313, fins_deployed=False, cold_gas=False))
    u_prev = np.zeros(N_U)
    with np.errstate(all="ignore"):
        result = PinvAllocator().allocate(np.array([0.0, 0.0, 2.0]) * reach(eff), eff, u_prev, DT)
    assert np.all(np.isfinite(result.u))
    check_result(result, np.array([0.0, 0.0, 2.0]) * reach(eff), eff, u_prev)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("kind", ["qp", "pinv"])
def test_non_finite_request_is_refused_as_a_zero_request(bad: float, axis: int, kind: str) -> None:
    eff = effectiveness(MODEL, condition())
    u_prev = np.linspace(-0.5, 0.5, N_U)
    request = np.array([1e5, -2e5, 3e5])
    request[axis] = bad

    def make() -> QpAllocator | PinvAllocator:
        return QpAllocator(W_EFFORT, W_RATE, W_GIMBAL) if kind == "qp" else PinvAllocator()

    refused = make().allocate(request, eff, u_prev, DT)
    zero = make().allocate(np.zeros(3), eff, u_prev, DT)
    assert not refused.ok
    assert zero.ok
    np.testing.assert_allclose(refused.u, zero.u, rtol=0.0, atol=1e-12)  # two fresh solvers: same iterates
    check_result(refused, np.zeros(3), eff, u_prev)
    assert np.all(np.isfinite(refused.unallocated_n_m))


def test_qp_recovers_after_a_refused_request() -> None:
    # The refused frame must not leave the warm start poisoned.
    qp = QpAllocator(W_EFFORT, W_RATE, W_GIMBAL)
    eff = effectiveness(MODEL, condition())
    u_prev = np.zeros(N_U)
    qp.allocate(np.array([math.nan, 0.0, 0.0]), eff, u_prev, DT)
    request = eff.B @ np.full(N_U, 0.01)
    result = qp.allocate(request, eff, u_prev, DT)
    assert result.ok
    assert qp.failures == 0
    check_result(result, request, eff, u_prev)


def test_unavailable_actuators_park_at_their_rate() -> None:
    # Fins stowed mid-deflection: they return towards neutral at their rate limit, and the allocators put them
    # exactly there (the bounds collapse to one value).
    eff = effectiveness(MODEL, condition(fins_deployed=False))
    u_prev = np.zeros(N_U)
    u_prev[FIN] = [0.5, -0.5, 0.001, 0.0]
    step = eff.rate_per_s[2] * DT
    for allocator in (QpAllocator(W_EFFORT, W_RATE, W_GIMBAL), PinvAllocator()):
        result = allocator.allocate(np.array([0.0, 1e5, 0.0]), eff, u_prev, DT)
        np.testing.assert_allclose(result.u[FIN], [0.5 - step, -0.5 + step, 0.0, 0.0], atol=1e-12)
