"""The landing burn's horizontal plan (fsw/landing_planner.py): its discretisation, its constraints, and that
re-solving it as the burn goes on lands a point mass on the target."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import expm

from fsw.landing_planner import (
    _DIRECTIONS,
    _INSCRIBED,
    DescentReference,
    LateralPlanner,
    PlannerWeights,
    _within_limits,
)
from fsw.qp_build import lag_chain_step as _step

WEIGHTS = PlannerWeights(
    accel=1.0,
    untrusted=10.0,
    trusted=0.25,
    accel_change=20.0,
    position=0.02,
    terminal_position=3000.0,
    terminal_velocity=3000.0,
    terminal_lean=300.0,
    settle_s=2.0,
    glide_slack=1000.0,
)
STEPS = 20


def reference(
    t_go_s: float, c: float = 1.0, damping: float = 0.05, lean_max: float = 3.0, lag_s: float = 0.5
) -> DescentReference:
    return DescentReference(
        dt_s=t_go_s / STEPS,
        height_m=np.linspace(8.0 * t_go_s, 0.0, STEPS + 1),
        lean_effectiveness=np.full(STEPS, c),
        damping_per_s=np.full(STEPS, damping),
        lean_max_m_s2=np.full(STEPS, lean_max),
        lean_rate_m_s3=np.full(STEPS, 2.0),
        lean_lag_s=lag_s,
        glide_cot=1.0,
        glide_floor_m=3.0,
    )


@settings(max_examples=60, deadline=None)
@given(
    c=st.floats(-3.0, 1.5),
    # (subnormal dampings send scipy's expm astray, not the closed form: none are physical)
    damping=st.one_of(st.just(0.0), st.floats(1e-6, 2.0)),
    lag_s=st.floats(0.05, 3.0),
    dt_s=st.floats(0.01, 2.0),
)
def test_step_is_the_exact_discretisation(c: float, damping: float, lag_s: float, dt_s: float) -> None:
    # The closed form against the matrix exponential of the continuous chain (p, v, a; inputs a_cmd, d).
    m = np.zeros((5, 5))
    m[0, 1] = 1.0
    m[1, 1], m[1, 2], m[1, 4] = -damping, c, 1.0
    m[2, 2], m[2, 3] = -1.0 / lag_s, 1.0 / lag_s
    exact = expm(m * dt_s)
    ad, bd = _step(c, damping, lag_s, dt_s)
    # 1e-6 relative: the equal-rates nudge (1e-6 of the rate) is the largest error the closed form makes.
    np.testing.assert_allclose(ad, exact[:3, :3], rtol=1e-6, atol=1e-6 * max(1.0, dt_s * dt_s))
    np.testing.assert_allclose(bd, exact[:3, 3:], rtol=1e-6, atol=1e-6 * max(1.0, dt_s * dt_s))


@settings(max_examples=40, deadline=None)
@given(
    pos=st.tuples(st.floats(-200.0, 200.0), st.floats(-200.0, 200.0)),
    vel=st.tuples(st.floats(-30.0, 30.0), st.floats(-30.0, 30.0)),
    lean=st.tuples(st.floats(-3.0, 3.0), st.floats(-3.0, 3.0)),
    c=st.floats(-2.0, 1.2),
    lean_max=st.floats(0.5, 5.0),
    t_go=st.floats(2.0, 20.0),
)
def test_every_plan_keeps_the_lean_and_its_rate_within_limits(
    pos: tuple[float, float],
    vel: tuple[float, float],
    lean: tuple[float, float],
    c: float,
    lean_max: float,
    t_go: float,
) -> None:
    planner = LateralPlanner(STEPS, WEIGHTS)
    ref = reference(t_go, c=c, lean_max=lean_max)
    prev = np.array(lean)
    plan = planner.solve(0.0, np.array(pos), np.array(vel), np.array(lean), prev, np.zeros(2), ref)
    size = float(np.max(np.abs(_DIRECTIONS @ prev)))
    start = prev * (lean_max * _INSCRIBED / size) if size > lean_max * _INSCRIBED else prev
    if not plan.ok:  # not solved within the iteration bound: the lean in force is held, flagged
        assert plan.status in ("maximum iterations reached", "solved inaccurate")
        np.testing.assert_allclose(plan.accel_m_s2[0], start)
        return
    # The inputs are put inside their limits after the solve: only rounding is left.
    tol = 1e-9
    projections = plan.accel_m_s2 @ _DIRECTIONS.T
    assert np.all(np.abs(projections) <= lean_max * _INSCRIBED + tol)
    changes = np.diff(plan.accel_m_s2, axis=0)
    assert np.all(np.abs(changes) <= 2.0 * ref.dt_s + tol)
    # The first input is within one rate step of the command in force (clipped into the polygon first).
    assert np.all(np.abs(plan.accel_m_s2[0] - start) <= 2.0 * ref.dt_s + tol)


def simulate_landing(
    c: float, damping: float, lag_s: float, disturbance: np.ndarray, t_go_s: float = 12.0
) -> tuple[np.ndarray, np.ndarray, float]:
    """A point mass with the planner's own dynamics, integrated finely, the plan re-solved at 10 Hz with a
    shrinking horizon (and the disturbance observed perfectly). Returns the touchdown position and speed
    and the largest lean used."""
    planner = LateralPlanner(STEPS, WEIGHTS)
    x = np.array([[40.0, -25.0], [-6.0, 4.0], [0.0, 0.0]])  # rows p, v, a; columns north, east
    command = np.zeros(2)
    dt_sim, t = 0.01, 0.0
    plan = None
    largest = 0.0
    while t < t_go_s - 1e-9:
        remaining = t_go_s - t
        if plan is None or (round(t / dt_sim) % 10 == 0 and remaining > 1.0):
            ref = reference(remaining, c, damping, 3.0, lag_s)
            plan = planner.solve(t, x[0], x[1], x[2], command, disturbance, ref)
            assert plan.ok, plan.status
        command = plan.accel_at(t)
        largest = max(largest, float(np.linalg.norm(command)))
        ad, bd = _step(c, damping, lag_s, dt_sim)
        x = ad @ x + bd @ np.vstack((command, disturbance))
        t += dt_sim
    return x[0], x[1], largest


@pytest.mark.parametrize(
    ("c", "damping", "disturbance"),
    [
        (1.0, 0.02, (0.0, 0.0)),  # thrust alone
        (0.6, 0.3, (0.4, -0.3)),  # air against the lean, a steady push (wind)
    ],
)
def test_re_solved_plan_lands_a_point_mass_on_the_target(
    c: float, damping: float, disturbance: tuple[float, float]
) -> None:
    pos, vel, largest = simulate_landing(c, damping, 0.5, np.array(disturbance))
    # From 47 m off and 7 m/s sideways: within 0.5 m and 0.2 m/s (the touchdown limits are 10 m and 1 m/s;
    # what is left is the soft terminal weights' share and the last second flown without re-solving).
    assert float(np.linalg.norm(pos)) < 0.5
    assert float(np.linalg.norm(vel)) < 0.2
    assert largest <= 3.0 + 1e-2


def test_where_the_air_wins_the_plan_leans_the_other_way() -> None:
    # c < 0: leaning north pushes south. To go north (the target is north of the stage), lean south.
    planner = LateralPlanner(STEPS, WEIGHTS)
    ref = reference(10.0, c=-1.0)
    plan = planner.solve(0.0, np.array([-30.0, 0.0]), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), ref)
    assert plan.ok
    assert float(np.mean(plan.accel_m_s2[: STEPS // 2, 0])) < -0.1
    # and the predicted end is at the target, from the plan's own states
    assert abs(float(plan.pos_m[-1, 0])) < 1.0


@pytest.mark.parametrize("bad", [math.nan, math.inf])
def test_non_finite_input_gives_no_plan_and_holds_the_lean(bad: float) -> None:
    planner = LateralPlanner(STEPS, WEIGHTS)
    lean = np.array([0.3, -0.2])
    plan = planner.solve(0.0, np.array([bad, 0.0]), np.zeros(2), lean, lean, np.zeros(2), reference(8.0))
    assert not plan.ok
    assert plan.status == "non-finite input"
    np.testing.assert_array_equal(plan.accel_at(1.0), lean)
    assert planner.failures == 1
    # the planner is not broken by it
    good = planner.solve(0.0, np.array([5.0, 0.0]), np.zeros(2), lean, lean, np.zeros(2), reference(8.0))
    assert good.ok


def test_too_few_steps_is_refused() -> None:
    with pytest.raises(ValueError, match="at least 2 steps"):
        LateralPlanner(1, WEIGHTS)


def test_a_push_per_step_equal_to_a_constant_gives_the_same_plan() -> None:
    ref = reference(10.0, c=0.8, damping=0.2)
    x0 = (np.array([-20.0, 5.0]), np.array([2.0, -1.0]), np.zeros(2), np.zeros(2))
    push = np.array([0.3, -0.4])
    constant = LateralPlanner(STEPS, WEIGHTS).solve(0.0, *x0, push, ref)
    per_step = LateralPlanner(STEPS, WEIGHTS).solve(0.0, *x0, np.tile(push, (STEPS, 1)), ref)
    np.testing.assert_allclose(per_step.accel_m_s2, constant.accel_m_s2, atol=1e-12)
    # A push that fades over the horizon is a different problem: the plan leans less against it late.
    fading = np.outer(np.linspace(1.0, 0.0, STEPS), push)
    faded = LateralPlanner(STEPS, WEIGHTS).solve(0.0, *x0, fading, ref)
    assert float(np.abs(faded.accel_m_s2[-5:] - constant.accel_m_s2[-5:]).max()) > 0.05


def test_the_plan_ends_leaning_against_a_steady_push() -> None:
    # The plan ends at the low gate, where the terminal hold takes over: a stage over the target and at rest
    # in a steady 1 m/s^2 push (c = 1) is handed over holding the lean that cancels it, c a = -d, not upright.
    ref = reference(10.0, c=1.0, damping=0.05)
    push = np.array([0.0, 1.0])
    plan = LateralPlanner(STEPS, WEIGHTS).solve(0.0, np.zeros(2), np.zeros(2), -push, -push, push, ref)
    assert plan.ok
    # 2 % of the push: OSQP's tolerance and the effort weight (1 against the end's 3000) are all that pull
    # the last commands away from it. Pulled towards upright instead, they were 0.53-0.93 of it, and the
    # stage reached the gate at 0.17 m/s downwind.
    np.testing.assert_allclose(plan.accel_m_s2[-6:], np.tile(-push, (6, 1)), atol=0.02)
    assert float(np.linalg.norm(plan.vel_m_s[-1])) < 0.01


def test_the_holding_lean_is_inside_the_polygon_and_only_where_the_lean_is_trusted() -> None:
    planner = LateralPlanner(STEPS, WEIGHTS)
    c = np.linspace(-1.0, 1.0, STEPS)
    ref = dataclasses.replace(reference(10.0), lean_effectiveness=c)
    hold = planner._hold_lean_m_s2(ref, np.array([0.0, 9.0]))  # three times the 3 m/s^2 reach
    for k in range(STEPS):
        if c[k] < WEIGHTS.trusted:
            np.testing.assert_array_equal(hold[k], 0.0)
        else:
            assert hold[k, 1] < 0.0  # against the push
            # On the polygon's edge (1e-12: round-off), never beyond it.
            assert float(np.max(np.abs(_DIRECTIONS @ hold[k]))) == pytest.approx(3.0 * _INSCRIBED, rel=1e-12)


def test_the_plan_ends_at_the_handover_it_is_given() -> None:
    # Asked to reach the gate 6 m east of the target moving west at 1.5 m/s (what the terminal hold needs in a
    # strong crosswind), a stage at rest over the target gets there; its settled part runs along that line.
    ref = reference(10.0, c=1.0, damping=0.0)
    end_pos, end_vel = np.array([0.0, 6.0]), np.array([0.0, -1.5])
    plan = LateralPlanner(STEPS, WEIGHTS).solve(
        0.0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), ref, end_pos, end_vel
    )
    assert plan.ok
    # The lean's rate limit (2 m/s^3) turns the stage onto the line late: the plan makes up for it with a
    # little more speed and ends a little short (measured: 0.10 m/s and 0.46 m), against the 1.5 m/s and the
    # 9 m it has travelled. Pulled to rest instead, the end would be 1.5 m/s and metres off.
    np.testing.assert_allclose(plan.vel_m_s[-1], end_vel, atol=0.15)
    np.testing.assert_allclose(plan.pos_m[-1], end_pos, atol=0.6)
    # Without a handover the same stage stays put.
    still = LateralPlanner(STEPS, WEIGHTS).solve(
        0.0, np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), ref
    )
    np.testing.assert_allclose(still.pos_m[-1], 0.0, atol=1e-3)


def _within_limits_on_vectors(accel: np.ndarray, a_prev: np.ndarray, ref: DescentReference) -> np.ndarray:
    """`_within_limits` as first written, on numpy 2-vectors with the polygon's matrix product every step: the
    float version must give its bits (the flights were tuned with it)."""
    out = accel.copy()
    last = np.asarray(a_prev, dtype=float)
    for k in range(len(out)):
        step = float(ref.lean_rate_m_s3[k]) * ref.dt_s
        delta = np.clip(out[k], last - step, last + step) - last
        reach = float(ref.lean_max_m_s2[k]) * _INSCRIBED
        t = 1.0
        for d in _DIRECTIONS:
            start, move = float(d @ last), float(d @ delta)
            limit = reach if move > 0.0 else -reach
            if move != 0.0 and abs(start + move) > reach:
                t = min(t, max(0.0, (limit - start) / move))
        last = last + t * delta
        if float(np.max(np.abs(_DIRECTIONS @ last))) > reach:
            last = last * (reach / float(np.max(np.abs(_DIRECTIONS @ last))))
        out[k] = last
    return out


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    scale=st.sampled_from([1e-3, 1.0, 3.0, 30.0]),
    shrinking=st.booleans(),
)
def test_the_inputs_put_within_limits_are_those_of_the_vector_form_to_the_bit(
    seed: int, scale: float, shrinking: bool
) -> None:
    """Inputs near, on and beyond both limits, and a polygon that shrinks under the last input (the case the
    float pre-check must not skip). A check that skipped a needed rescale, or arithmetic in another order,
    changes a bit somewhere in these 200 cases."""
    rng = np.random.default_rng(seed)
    n = 25
    lean_max = np.linspace(3.0, 0.2, n) if shrinking else rng.uniform(0.5, 4.0, n)
    ref = dataclasses.replace(
        reference(20.0),
        lean_max_m_s2=lean_max,
        lean_rate_m_s3=rng.uniform(0.2, 3.0, n),
    )
    accel = rng.normal(size=(n, 2)) * scale
    a_prev = rng.normal(size=2) * min(scale, 0.5)
    fast, slow = _within_limits(accel, a_prev, ref), _within_limits_on_vectors(accel, a_prev, ref)
    assert fast.tobytes() == slow.tobytes()
