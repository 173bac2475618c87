"""AttitudeMpc on its own: the QP against a closed form, its constraints, closed loops on a rigid body, the
fallback and the refusal of non-finite input.

Timing is not tested here (benchmarks/bench_mpc.py measures it): except in the fallback tests, the settings
give the solver a generous time budget so a loaded machine cannot turn a correct solve into a fallback.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.frames import Quat, Vec3, quat_from_euler_rad, quat_multiply
from fsw.attitude_mpc import THESIS_SETTINGS, AttitudeMpc, MpcSettings, attitude_ahead, pointing_errors_b
from fsw.control import DisturbanceObserver, pointing_error_b
from fsw.vehicle_model import VehicleModel
from tests.conftest import make_mission
from tests.fsw.rigid_body import RigidBody, pitch_axis, pitch_quat
from tests.fsw.test_control import directions, unit_quats

NON_FINITE = (math.nan, math.inf, -math.inf)
# A generous budget and iteration bound: these tests are about the answer, not the clock.
OURS = replace(MpcSettings(), solve_budget_s=1.0, max_iter=4000)
THESIS = replace(THESIS_SETTINGS, solve_budget_s=1.0, max_iter=4000)
# Gimbal authority of the full stage, order of magnitude: 3 x 854 kN x sin(10 deg) x ~16 m = 7e6 N m.
GIMBAL_LIMIT_N_M = 1.0e7
GIMBAL_RATE_N_M_S = 2.0e7


@pytest.fixture(scope="module")
def inertia() -> tuple[float, float, float]:
    """The thesis's stage at m0 = 228 t (errata, eq. 39): Ixx 3.8e5, Iyy = Izz 3.1e7 kg m2."""
    return VehicleModel(make_mission("thesis_pitch")).inertia_kg_m2(228_000.0)


# --- the reference's pointing errors ------------------------------------------------------------------
@given(q=unit_quats(), targets=st.lists(directions(), min_size=1, max_size=5))
def test_vectorised_pointing_errors_match_the_pid_controllers(q: Quat, targets: list[Vec3]) -> None:
    """The MPC and the PID must measure the same error, or switching between them would kick the stage."""
    from booster.frames import rotation_matrix

    got = pointing_errors_b(np.array(rotation_matrix(q)), np.array(targets))
    for row, target in zip(got, targets, strict=True):
        expected, _ = pointing_error_b(q, target)
        np.testing.assert_allclose(row, expected, atol=1e-9)


# --- the QP against a closed form ---------------------------------------------------------------------
def riccati_by_iteration(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: float) -> np.ndarray:
    """Value iteration of the discrete Riccati recursion, independent of scipy's DARE solver."""
    p = q.copy()
    for _ in range(200_000):
        k = (b.T @ p @ a) / (r + float((b.T @ p @ b)[0, 0]))
        nxt = q + a.T @ p @ a - a.T @ p @ b @ k
        if np.max(np.abs(nxt - p)) < 1e-13 * np.max(np.abs(p)):
            return nxt
        p = nxt
    raise AssertionError("Riccati iteration did not converge")


def condensed_optimum(s: MpcSettings, e0: float, w0: float, v_prev: float, f: float) -> tuple[np.ndarray, np.ndarray]:
    """One axis, exact double integrator x+ = A x + B (v + f): the optimal inputs v_0..v_{Nc-1} from the
    normal equations of the same cost written as a function of the inputs alone, and the predicted states."""
    N, Nc, ts = s.horizon, s.control_horizon, s.sample_time_s
    a = np.array(((1.0, -ts), (0.0, 1.0)))
    b = np.array(((-0.5 * ts * ts,), (ts,)))
    q_stage = ts * np.diag((s.w_att, s.w_rate))
    q_term = riccati_by_iteration(a, b, q_stage, ts * s.w_accel) if s.terminal_cost else q_stage
    held = [min(k, Nc - 1) for k in range(N)]
    # x_k = c_k + S_k v, k = 1..N
    c = np.zeros((N + 1, 2))
    S = np.zeros((N + 1, 2, Nc))
    c[0] = (e0, w0)
    for k in range(N):
        c[k + 1] = a @ c[k] + b[:, 0] * f
        S[k + 1] = a @ S[k]
        S[k + 1][:, held[k]] += b[:, 0]
    H = np.zeros((Nc, Nc))
    g = np.zeros(Nc)
    for k in range(1, N + 1):
        weight = q_term if k == N else q_stage
        H += S[k].T @ weight @ S[k]
        g += S[k].T @ weight @ c[k]
    v_eq = -f  # holds the rate against the disturbance (no gyroscopic term on this axis)
    for k in range(N):
        e = np.zeros(Nc)
        e[held[k]] = 1.0
        H += ts * s.w_accel * np.outer(e, e)
        g -= ts * s.w_accel * e * v_eq
    for j in range(Nc):
        d = np.zeros(Nc)
        d[j] = 1.0
        if j > 0:
            d[j - 1] = -1.0
        H += s.w_jerk / ts * np.outer(d, d)
        if j == 0:
            g -= s.w_jerk / ts * d * v_prev
    v = np.linalg.solve(H, -g)
    states = np.array([c[k] + S[k] @ v for k in range(1, N + 1)])
    return v, states


@pytest.mark.parametrize("condensed", [True, False])
@pytest.mark.parametrize(
    ("horizon", "control_horizon", "terminal"), [(2, 2, False), (3, 2, False), (3, 1, True), (3, 3, True)]
)
def test_qp_reproduces_the_hand_checked_double_integrator(
    horizon: int, control_horizon: int, terminal: bool, condensed: bool
) -> None:
    """Pitch only, no gyroscopic coupling (a pitch rate about an axisymmetric body has none on pitch), limits far
    away: the unconstrained optimum in closed form. OSQP stops when its residuals are below
    eps_abs + eps_rel * scale; at 1e-10 the solution error is of that order divided by the smallest curvature
    of the cost (~1e-4 here), so 1e-5 relative on the inputs is a tolerance with margin, not a fit."""
    s = replace(
        OURS,
        sample_time_s=0.1,
        horizon=horizon,
        control_horizon=control_horizon,
        terminal_cost=terminal,
        w_att=3.0,
        w_rate=0.5,
        w_accel=0.2,
        w_jerk=0.05,
        eps_abs=1e-10,
        eps_rel=1e-10,
        max_iter=100_000,
        condensed=condensed,
    )
    inertia = (2.0, 5.0, 5.0)
    e0, w0, m_prev, d = 0.3, -0.2, 1.5, 0.7  # rad, rad/s, N m, N m (pitch)
    mpc = AttitudeMpc(s)
    mpc.applied((0.0, m_prev, 0.0))
    out = mpc.update(pitch_quat(0.0), (0.0, w0, 0.0), pitch_axis(e0), inertia, (1e9,) * 3, None, (0.0, d, 0.0))
    assert out.valid and not out.fallback and out.status == "solved"
    v, states = condensed_optimum(s, e0, w0, m_prev / inertia[1], d / inertia[1])
    plan_x, plan_m = mpc.prediction
    held = [min(k, control_horizon - 1) for k in range(horizon)]
    np.testing.assert_allclose(plan_m[:, 1] / inertia[1], v[held], rtol=1e-5, atol=1e-7)
    np.testing.assert_allclose(out.moment_b_n_m[1], inertia[1] * v[0], rtol=1e-5)
    np.testing.assert_allclose(plan_x[:, [1, 4]], states, rtol=1e-5, atol=1e-7)
    # Roll and yaw start at rest with nothing to correct: they stay at zero.
    np.testing.assert_allclose(plan_m[:, [0, 2]], 0.0, atol=1e-6)


def test_the_terminal_weight_is_the_riccati_cost_to_go() -> None:
    s = OURS
    ts = s.sample_time_s
    a = np.array(((1.0, -ts), (0.0, 1.0)))
    b = np.array(((-0.5 * ts * ts,), (ts,)))
    expected = riccati_by_iteration(a, b, ts * np.diag((s.w_att, s.w_rate)), ts * s.w_accel)
    np.testing.assert_allclose(AttitudeMpc(s).terminal_2x2, expected, rtol=1e-8)


# --- the condensed QP against the sparse one --------------------------------------------------------------
TIGHT = {"eps_abs": 1e-10, "eps_rel": 1e-10, "max_iter": 100_000}


@settings(max_examples=40, deadline=None)
@given(
    q=unit_quats(),
    omega=st.tuples(*[st.floats(-0.3, 0.3)] * 3),
    target=directions(),
    previous=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    disturbance=st.tuples(*[st.floats(-1e6, 1e6)] * 3),
    limited=st.booleans(),
    ramp=st.booleans(),
    thesis=st.booleans(),
)
def test_the_condensed_qp_has_the_sparse_qps_optimum(
    inertia: tuple[float, float, float],
    q: Quat,
    omega: Vec3,
    target: Vec3,
    previous: Vec3,
    disturbance: Vec3,
    limited: bool,
    ramp: bool,
    thesis: bool,
) -> None:
    """The states eliminated through the dynamics (fsw.mpc_condensing) leave the same QP over the inputs: both
    solved to 1e-10, the moments and the predicted states agree. Tumbling rates couple the axes (the Hessian's
    off-diagonal blocks); the limits, when on, bind (the gimbal's 1e7 N m against errors up to 180 deg), and a
    moving setpoint exercises the reference terms. Each solution is off the optimum by about its residual (1e-10
    times the problem's scale, up to 1e2 here) over the Hessian's smallest eigenvalue (at least 2 Ts w_accel,
    0.04): 2.5e-7 at most. The tolerance, 1e-6 rad/s2 of angular acceleration (30 N m on the 3.1e7 kg m2 axes)
    and 1e-6 rad or rad/s in the plan, leaves a factor 4 over that; a wrong block of G or of the gradient moves
    them by 1e-3 or more (a 5 % error in the gradient's state weight moved a moment by 0.1 rad/s2)."""
    base = THESIS if thesis else OURS
    limit = (GIMBAL_LIMIT_N_M,) * 3 if limited else (1e12,) * 3
    rate = (GIMBAL_RATE_N_M_S,) * 3 if limited else None
    ahead = None
    if ramp:
        ahead = [(math.cos(0.02 * k), 0.0, -math.sin(0.02 * k)) for k in range(1, base.horizon + 1)]
    outs, plans = [], []
    for condensed in (True, False):
        mpc = AttitudeMpc(replace(base, condensed=condensed, **TIGHT))
        mpc.applied(tuple(np.array(previous) * GIMBAL_LIMIT_N_M))
        out = mpc.update(q, omega, target, inertia, limit, rate, disturbance, ahead)
        assert out.valid and not out.fallback, out.status
        outs.append(out)
        plans.append(mpc.prediction)
    (condensed_out, sparse_out), inertia_axes = outs, np.array(inertia)
    np.testing.assert_allclose(
        np.array(condensed_out.moment_b_n_m) / inertia_axes, np.array(sparse_out.moment_b_n_m) / inertia_axes, atol=1e-6
    )
    np.testing.assert_allclose(plans[0][0], plans[1][0], atol=1e-6)
    np.testing.assert_allclose(plans[0][1] / inertia_axes, plans[1][1] / inertia_axes, atol=1e-6)
    assert condensed_out.predicted_error_rad == pytest.approx(sparse_out.predicted_error_rad, abs=1e-6)


# --- constraints on every solution --------------------------------------------------------------------
limits = st.tuples(*[st.floats(1e3, 1e8)] * 3)
rate_limits = st.one_of(st.none(), st.tuples(*[st.floats(1e4, 1e9)] * 3))


@settings(max_examples=60, deadline=None)
@given(
    q=unit_quats(),
    omega=st.tuples(*[st.floats(-0.3, 0.3)] * 3),
    target=directions(),
    limit=limits,
    rate=rate_limits,
    previous=st.tuples(*[st.floats(-2.0, 2.0)] * 3),
    disturbance=st.tuples(*[st.floats(-1e6, 1e6)] * 3),
    thesis=st.booleans(),
    condensed=st.booleans(),
)
def test_constraints_hold_on_every_solution(
    inertia: tuple[float, float, float],
    q: Quat,
    omega: Vec3,
    target: Vec3,
    limit: Vec3,
    rate: Vec3 | None,
    previous: Vec3,
    disturbance: Vec3,
    thesis: bool,
    condensed: bool,
) -> None:
    """Random states, setpoints, authorities and previous moments (up to twice the new authority: it shrank).
    The moment sent respects the bounds exactly (it is clipped into them); the whole plan respects them to
    OSQP's primal tolerance, eps_abs + eps_rel * (the largest term of the row), times 10 for margin."""
    s = replace(THESIS if thesis else OURS, condensed=condensed)
    mpc = AttitudeMpc(s)
    lim = np.array(limit)
    prev = np.array(previous) * lim
    mpc.applied(tuple(prev))
    out = mpc.update(q, omega, target, inertia, limit, rate, disturbance)
    assert out.valid
    if out.fallback:
        # A known limit: below ~1e-4 rad/s^2 of authority (1e3 N m on 3e7 kg m^2) the QP is so badly scaled
        # that OSQP runs out of iterations. That is flagged, and nothing unbounded is sent: the PID flies.
        assert float(np.min(lim / np.array(inertia))) < 1e-4, out.status
        assert out.moment_b_n_m == (0.0, 0.0, 0.0)
        return
    m = np.array(out.moment_b_n_m)
    ts = s.sample_time_s
    step = np.full(3, math.inf) if rate is None else np.array(rate) * ts
    assert np.all(np.abs(m) <= lim * (1.0 + 1e-12))
    prev_reachable = np.clip(prev, -lim, lim)  # the old moment, as far as the new authority allows
    assert np.all(np.abs(m - prev_reachable) <= step * (1.0 + 1e-12) + 1e-9 * lim)

    _, plan = mpc.prediction
    inertia_axes = np.array(inertia)
    v, v_max, dv_max = plan / inertia_axes, lim / inertia_axes, step / inertia_axes
    tol = 10.0 * (s.eps_abs + s.eps_rel * np.maximum(v_max, np.max(np.abs(v))))
    assert np.all(np.abs(v) <= v_max + tol)
    increments = np.diff(np.vstack((prev_reachable / inertia_axes, v)), axis=0)
    assert np.all(np.abs(increments) <= dv_max + tol)


# --- closed loops on the rigid body ---------------------------------------------------------------------
def fly(
    mpc: AttitudeMpc,
    body: RigidBody,
    setpoint_rad: Callable[[float], float],
    duration_s: float,
    disturbance_b_n_m: np.ndarray,
    feed: str,
    ahead: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """The MPC every Ts (the moment held between), the body integrated in five RK4 substeps. feed: "none", "truth"
    (the disturbance given exactly) or "observer" (fsw.control.DisturbanceObserver's estimate)."""
    ts = mpc.settings.sample_time_s
    substeps = 5
    observer = DisturbanceObserver(tau_s=0.3)
    t_s, pitch, reference = [], [], []
    estimate = np.zeros(3)
    for k in range(round(duration_s / ts)):
        t = k * ts
        if feed == "observer":
            estimate = observer.update(body.omega, body.inertia_kg_m2, ts)
        elif feed == "truth":
            estimate = disturbance_b_n_m
        future = [pitch_axis(setpoint_rad(t + j * ts)) for j in range(1, mpc.settings.horizon + 1)]
        out = mpc.update(
            body.quat,
            body.omega,
            pitch_axis(setpoint_rad(t)),
            body.inertia_kg_m2,
            (GIMBAL_LIMIT_N_M,) * 3,
            (GIMBAL_RATE_N_M_S,) * 3,
            estimate,
            future if ahead else None,
        )
        assert out.valid and not out.fallback, out.status
        moment = np.array(out.moment_b_n_m)
        observer.applied(moment)
        for _ in range(substeps):
            body.step(moment + disturbance_b_n_m, ts / substeps)
        t_s.append(t + ts)
        pitch.append(body.pitch_rad)
        reference.append(setpoint_rad(t + ts))
    return np.array(t_s), np.array(pitch) - np.array(reference)


@pytest.mark.parametrize(("name", "s", "overshoot_deg"), [("ours", OURS, 0.1), ("thesis", THESIS, 0.35)])
def test_a_pitch_step_converges_without_overshoot(
    inertia: tuple[float, float, float], name: str, s: MpcSettings, overshoot_deg: float
) -> None:
    """45 to 50 deg with the gimbal's authority: settles within 5 s, overshoot at most 2 % (ours) / 7 %
    (thesis horizons: 0.5 s of look-ahead and no terminal cost)."""
    start, target = math.radians(45.0), math.radians(50.0)
    body = RigidBody(pitch_quat(start), np.zeros(3), inertia)
    t, error = fly(AttitudeMpc(s), body, lambda _t: target, 10.0, np.zeros(3), "none")
    assert np.max(error) <= math.radians(overshoot_deg), f"{name}: overshoot {math.degrees(np.max(error)):.3f} deg"
    assert np.all(np.abs(error[t >= 5.0]) < math.radians(0.02))
    assert abs(error[-1]) < math.radians(1e-4)


@pytest.mark.parametrize("feed", ["truth", "observer"])
def test_a_constant_disturbance_is_rejected_when_fed_in(inertia: tuple[float, float, float], feed: str) -> None:
    """1e6 N m on pitch (the issue's upper test level), the stage holding 90 deg: no steady error when the MPC
    knows the disturbance, exactly or through the observer; without it, the weights leave a visible offset."""
    hold = math.radians(90.0)
    d = np.array((0.0, 1.0e6, 0.0))
    fed_body = RigidBody(pitch_quat(hold), np.zeros(3), inertia)
    _, fed = fly(AttitudeMpc(OURS), fed_body, lambda _t: hold, 10.0, d, feed)
    blind_body = RigidBody(pitch_quat(hold), np.zeros(3), inertia)
    _, blind = fly(AttitudeMpc(OURS), blind_body, lambda _t: hold, 10.0, d, "none")
    assert abs(fed[-1]) < math.radians(1e-3)
    assert abs(blind[-1]) > math.radians(0.05)  # the test can fail: without the feed the offset is there


def ramp_profile(t_s: float) -> float:
    """Ramp 45 -> 130 deg at 5 deg/s, hold 3 s, ramp down to 90 deg: the thesis's setpoint shape, shortened
    (benchmarks/bench_mpc.py flies the whole 45 -> 175 -> 90 deg profile)."""
    up_end = 17.0
    if t_s < up_end:
        return math.radians(45.0 + 5.0 * t_s)
    if t_s < up_end + 3.0:
        return math.radians(130.0)
    return math.radians(max(90.0, 130.0 - 5.0 * (t_s - up_end - 3.0)))


def test_the_setpoint_sequence_anticipates_the_ramps(inertia: tuple[float, float, float]) -> None:
    """With the future setpoints the ramps and their corners are tracked far better than from the current
    setpoint alone (which lags a ramp by rate x K_w / K_e, 2.5 deg at 5 deg/s). Scored after the start-up (the
    stage starts at rest under a moving setpoint and needs 0.5 s of moment rate to reach full authority); the
    corners then cost what the authority allows: stopping 5 deg/s at 0.3 rad/s2 cannot be done in no time."""
    mean_deg, max_deg = {}, {}
    for ahead in (False, True):
        body = RigidBody(pitch_quat(ramp_profile(0.0)), np.zeros(3), inertia)
        t, error = fly(AttitudeMpc(OURS), body, ramp_profile, 30.0, np.zeros(3), "none", ahead)
        scored = np.degrees(np.abs(error[t >= 3.0]))
        mean_deg[ahead], max_deg[ahead] = float(np.mean(scored)), float(np.max(scored))
    assert mean_deg[True] < 0.05 * mean_deg[False]
    assert max_deg[True] < 0.2 * max_deg[False]
    assert mean_deg[True] < 0.05  # measured 0.014 deg (the thesis's MPC: 0.078 mean, 0.412 max)
    assert max_deg[True] < 0.5  # measured 0.34 deg, at the last corner


def test_one_step_prediction_matches_the_rigid_body(inertia: tuple[float, float, float]) -> None:
    """A tumbling stage (rates on every axis: gyroscopic coupling): the plan's first state against the truth
    integrated over Ts under the same moment. The linearisation's error is second order in the rate change."""
    s = OURS
    q = quat_from_euler_rad(0.1, 0.6, -0.2)
    omega = np.array((0.3, 0.05, -0.04))
    d = np.array((2e4, -3e5, 1e5))
    mpc = AttitudeMpc(s)
    out = mpc.update(q, omega, (0.0, 0.6, -0.8), inertia, (GIMBAL_LIMIT_N_M,) * 3, None, d)
    assert out.valid and not out.fallback
    plan_x, plan_m = mpc.prediction
    body = RigidBody(q, omega, inertia)
    for _ in range(100):
        body.step(plan_m[0] + d, s.sample_time_s / 100)
    change = float(np.linalg.norm(body.omega - omega))
    assert change > 1e-4  # something happened
    np.testing.assert_allclose(plan_x[0, 3:], body.omega, atol=0.01 * change)


@settings(max_examples=60, deadline=None)
@given(
    q=unit_quats(),
    omega=st.tuples(*[st.floats(-0.5, 0.5)] * 3),
    moment=st.tuples(*[st.floats(-1e7, 1e7)] * 3),
)
def test_one_frame_ahead_matches_the_rigid_body(
    inertia: tuple[float, float, float], q: Quat, omega: Vec3, moment: Vec3
) -> None:
    """attitude_ahead over a 10 ms frame against the rigid body in 100 RK4 substeps. Heun's method errs in the
    third order of the step: at these extremes (1e7 N m on the 3.8e5 kg m2 roll axis, 26 rad/s2, coupled
    through the rates) the worst of 200 random cases was 1.6e-6 rad/s and 6e-8 rad. The tolerances are more
    than ten times those; a wrong sign in the gyroscopic term errs by up to 8e-3 rad/s (the pitch-yaw coupling,
    0.4 rad/s2 at these rates, over 10 ms). The quaternion stays a unit one."""
    dt = 0.01
    body = RigidBody(q, np.array(omega), inertia)
    for _ in range(100):
        body.step(np.array(moment), dt / 100)
    q_ahead, omega_ahead = attitude_ahead(q, omega, moment, inertia, dt)
    np.testing.assert_allclose(omega_ahead, body.omega, atol=2e-5)
    assert math.isclose(math.sqrt(sum(c * c for c in q_ahead)), 1.0, abs_tol=1e-12)
    conjugate = (float(body.q[0]), -float(body.q[1]), -float(body.q[2]), -float(body.q[3]))
    difference = quat_multiply(conjugate, q_ahead)
    angle = 2.0 * math.asin(min(1.0, math.sqrt(sum(c * c for c in difference[1:]))))
    assert angle < 1e-6


def test_the_applied_moment_is_where_the_next_increment_starts(inertia: tuple[float, float, float]) -> None:
    """applied() takes three finite numbers (an array, as the allocator's, or a sequence) and ignores anything
    else: the moment sent stays within one rate step of the last good one. The array is copied: changing it
    later changes nothing."""
    step = GIMBAL_RATE_N_M_S * OURS.sample_time_s
    args = (
        pitch_quat(0.5),
        (0.0, 0.0, 0.0),
        pitch_axis(1.5),
        inertia,
        (GIMBAL_LIMIT_N_M,) * 3,
        (GIMBAL_RATE_N_M_S,) * 3,
    )
    for bad in ((math.nan, 0.0, 0.0), (1.0, 2.0), "abc", np.zeros((3, 1)), np.array((0.0, math.inf, 0.0)), None):
        mpc = AttitudeMpc(OURS)
        good = np.array((0.0, 5e6, 0.0))
        mpc.applied(good)
        good[1] = -5e6  # the MPC kept its own copy
        mpc.applied(bad)  # type: ignore[arg-type]
        out = mpc.update(*args)
        assert out.valid and not out.fallback
        # A 1 rad error asks for the whole authority: the first moment is the rate step above the 5e6 kept, to
        # OSQP's precision (eps 1e-5 rad/s2 x Iyy 3.1e7 = 300 N m, with 20x margin); -5e6 or zero kept would
        # be 1e7 or 5e6 away.
        assert out.moment_b_n_m[1] == pytest.approx(5e6 + step, abs=20.0 * OURS.eps_abs * inertia[1]), bad


def test_the_jacobian_is_rewritten_only_when_it_moved(inertia: tuple[float, float, float]) -> None:
    """A rate change below relin_tol keeps the QP's matrices (no refactorisation) and changes the moment by a
    negligible amount against re-linearising every call; a larger one rewrites them."""
    q, target, limit = pitch_quat(0.5), pitch_axis(0.6), (GIMBAL_LIMIT_N_M,) * 3
    lazy, eager = AttitudeMpc(OURS), AttitudeMpc(replace(OURS, relin_tol=0.0))
    for omega in ((0.05, 0.02, 0.01), (0.05 + 1e-5, 0.02, 0.01), (0.05 + 2e-5, 0.02, 0.01)):
        a = lazy.update(q, omega, target, inertia, limit)
        b = eager.update(q, omega, target, inertia, limit)
        # Two solves agree to OSQP's precision: eps 1e-5 rad/s2 x Iyy 3.1e7 = 300 N m, with 20x margin; the stale
        # Jacobian's own effect (K Ts moved by ~2e-7) is far below that.
        np.testing.assert_allclose(a.moment_b_n_m, b.moment_b_n_m, rtol=0.0, atol=20.0 * OURS.eps_abs * inertia[1])
    assert (lazy.relinearisations, eager.relinearisations) == (1, 3)
    lazy.update(q, (0.3, 0.02, 0.01), target, inertia, limit)
    assert lazy.relinearisations == 2


# --- fallback and refusal -----------------------------------------------------------------------------
def test_fallback_when_the_solver_cannot_converge(inertia: tuple[float, float, float]) -> None:
    """One ADMM iteration towards a 1e-12 tolerance cannot converge: the output says so and holds no moment."""
    # The generous budget: on a loaded machine the time limit would otherwise stop it first, another status.
    mpc = AttitudeMpc(replace(OURS, max_iter=1, eps_abs=1e-12, eps_rel=1e-12, check_termination=1))
    out = mpc.update(pitch_quat(0.5), (0.0, 0.1, 0.0), pitch_axis(0.8), inertia, (GIMBAL_LIMIT_N_M,) * 3)
    assert out.fallback and out.valid
    assert out.status == "maximum iterations reached"
    assert out.moment_b_n_m == (0.0, 0.0, 0.0)
    assert (mpc.fallbacks, mpc.solves) == (1, 1)


def test_fallback_when_the_solve_runs_late(inertia: tuple[float, float, float]) -> None:
    """A budget no solve can meet: late is as bad as failed."""
    mpc = AttitudeMpc(replace(MpcSettings(), solve_budget_s=1e-9))
    for _ in range(3):
        out = mpc.update(pitch_quat(0.5), (0.0, 0.1, 0.0), pitch_axis(0.8), inertia, (GIMBAL_LIMIT_N_M,) * 3)
        assert out.fallback and out.moment_b_n_m == (0.0, 0.0, 0.0)
        assert out.solve_time_s > 1e-9
    assert mpc.fallbacks == 3


def test_a_good_solve_follows_a_fallback(inertia: tuple[float, float, float]) -> None:
    """After a failure the warm start is cleared; the PID's moment, reported through applied(), is where the
    next increment starts from."""
    mpc = AttitudeMpc(replace(OURS, max_iter=4000))
    mpc.applied((0.0, 3e6, 0.0))
    out = mpc.update(
        pitch_quat(0.5), (0.0, 0.0, 0.0), pitch_axis(0.5), inertia, (GIMBAL_LIMIT_N_M,) * 3, (1e6, 1e6, 1e6)
    )
    assert not out.fallback
    assert abs(out.moment_b_n_m[1] - 3e6) <= 1e6 * OURS.sample_time_s * (1.0 + 1e-12)


def _good_args(inertia: tuple[float, float, float]) -> dict[str, object]:
    return {
        "q": pitch_quat(0.5),
        "omega_b_rad_s": (0.0, 0.01, 0.0),
        "x_des_ned": pitch_axis(0.6),
        "inertia_kg_m2": inertia,
        "moment_limit_b_n_m": (GIMBAL_LIMIT_N_M,) * 3,
        "moment_rate_limit_b_n_m_s": (GIMBAL_RATE_N_M_S,) * 3,
        "disturbance_b_n_m": (0.0, 1e4, 0.0),
        "x_des_ahead_ned": [pitch_axis(0.6)] * 3,
    }


@pytest.mark.parametrize("bad", NON_FINITE)
@pytest.mark.parametrize(
    ("name", "index"),
    [
        ("q", 0),
        ("omega_b_rad_s", 1),
        ("x_des_ned", 2),
        ("inertia_kg_m2", 1),
        ("moment_limit_b_n_m", 0),
        ("moment_rate_limit_b_n_m_s", 2),
        ("disturbance_b_n_m", 1),
        ("x_des_ahead_ned", 1),
    ],
)
def test_non_finite_input_gives_zero_moment_and_a_flag(
    inertia: tuple[float, float, float], name: str, index: int, bad: float
) -> None:
    args = _good_args(inertia)
    if name in ("moment_limit_b_n_m", "moment_rate_limit_b_n_m_s") and bad == math.inf:
        return  # an infinite limit is a legal "unconstrained"
    if name == "x_des_ahead_ned":
        seq = [list(v) for v in args[name]]  # type: ignore[attr-defined]
        seq[1][index] = bad
        args[name] = seq
    else:
        values = list(args[name])  # type: ignore[call-overload]
        values[index] = bad
        args[name] = tuple(values)
    mpc = AttitudeMpc(OURS)
    out = mpc.update(**args)  # type: ignore[arg-type]
    assert not out.valid and not out.fallback
    assert out.moment_b_n_m == (0.0, 0.0, 0.0)
    assert out.status == "rejected"
    assert mpc.rejected == 1 and mpc.solves == 0


@pytest.mark.parametrize(
    ("name", "value"),
    [
        ("x_des_ned", (0.0, 0.0, 0.0)),
        ("q", (0.0, 0.0, 0.0, 0.0)),
        ("inertia_kg_m2", (3.8e5, 0.0, 3.1e7)),
        ("moment_limit_b_n_m", (1e7, -1.0, 1e7)),
        ("moment_rate_limit_b_n_m_s", (1e7, 0.0, 1e7)),
        ("omega_b_rad_s", (0.0, 1.0)),
        ("x_des_ahead_ned", []),
    ],
)
def test_out_of_domain_input_is_refused(inertia: tuple[float, float, float], name: str, value: object) -> None:
    args = _good_args(inertia)
    args[name] = value
    out = AttitudeMpc(OURS).update(**args)  # type: ignore[arg-type]
    assert not out.valid and out.moment_b_n_m == (0.0, 0.0, 0.0)


def test_a_refused_call_does_not_disturb_the_next(inertia: tuple[float, float, float]) -> None:
    mpc = AttitudeMpc(OURS)
    args = _good_args(inertia)
    first = mpc.update(**args)  # type: ignore[arg-type]
    mpc.update(**{**args, "omega_b_rad_s": (math.nan, 0.0, 0.0)})  # type: ignore[arg-type]
    again = AttitudeMpc(OURS)
    again.update(**args)  # type: ignore[arg-type]
    np.testing.assert_allclose(
        mpc.update(**args).moment_b_n_m,  # type: ignore[arg-type]
        again.update(**args).moment_b_n_m,  # type: ignore[arg-type]
        rtol=1e-6,
        atol=1.0,
    )
    assert first.valid


@pytest.mark.parametrize(
    "changes",
    [
        {"horizon": 0},
        {"control_horizon": 0},
        {"horizon": 3, "control_horizon": 4},
        {"sample_time_s": 0.0},
        {"w_att": -1.0},
        {"w_accel": 0.0, "w_jerk": 0.0},
        {"w_accel": 0.0, "terminal_cost": True},
        {"max_iter": 0},
        {"relin_tol": -1.0},
    ],
)
def test_settings_out_of_range_are_refused(changes: dict[str, object]) -> None:
    with pytest.raises(ValueError):
        replace(MpcSettings(), **changes)  # type: ignore[arg-type]


def test_sizes_follow_the_horizons() -> None:
    sparse = AttitudeMpc(MpcSettings(horizon=20, control_horizon=4, condensed=False))
    assert sparse.n_var == 20 * 6 + 4 * 3
    assert sparse.n_con == 20 * 6 + 4 * 3 + 3 * 3
    condensed = AttitudeMpc(MpcSettings(horizon=20, control_horizon=4))
    assert (condensed.n_var, condensed.n_con) == (4 * 3, 4 * 3 + 3 * 3)
    assert condensed.nnz_P == 12 * 13 // 2  # the dense Hessian's upper triangle, zeros kept in the pattern
