"""The landing burn's 3-D convex problem (fsw/powered_descent.py): its ignition curve and even burn against the
closed forms, its plans against the model they are made of, its limits on every solution, and that re-solving
it as the burn goes on lands a point mass on the aim."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from fsw.powered_descent import (
    _DIRECTIONS,
    _INSCRIBED,
    BurnPlan,
    BurnReference,
    PoweredDescentQP,
    braking_curve,
    even_burn,
)
from tests.fsw import point_mass
from tests.fsw.point_mass import FULL, WEIGHTS, G, rk4

STEPS = 20


def reference(t_go_s: float, unlit_s: float = 0.0, tilt_deg: float = 10.0, damping_d: float = 0.0) -> BurnReference:
    return point_mass.reference(t_go_s, STEPS, unlit_s, tilt_deg, damping_d)


def test_braking_curve_is_the_constant_deceleration_without_drag() -> None:
    curve = braking_curve(0.0, 1500.0, 25.5, G, lambda h: 0.0)
    for h in (100.0, 700.0, 1400.0):
        assert curve.speed_at(h) == pytest.approx(math.sqrt(2.0 * (25.5 - G) * h), rel=1e-9)
    for h in curve.height_m[1::8]:  # at the bands' edges the time is exact (mean speed of a constant deceleration)
        assert curve.time_at(float(h)) == pytest.approx(math.sqrt(2.0 * h / (25.5 - G)), rel=1e-9)


def test_braking_curve_with_quadratic_drag_matches_the_integrated_fall() -> None:
    """Backwards from the aim with drag k(h) v^2: integrate the braking stage forward from a point on the
    curve and it must stop at the aim."""
    drag = lambda h: 2e-4 * math.exp(-h / 8000.0)  # noqa: E731 (a 1/m drag coefficient thinning with height)
    curve = braking_curve(0.0, 2000.0, 25.0, G, drag, bands=256)
    h0 = 1800.0

    def fall(_t: float, y: np.ndarray) -> np.ndarray:
        h, v = y
        return np.array([-v, G - 25.0 - drag(h) * v * v])

    stop = lambda _t, y: y[1]  # noqa: E731
    stop.terminal = True  # type: ignore[attr-defined]
    out = solve_ivp(fall, (0.0, 60.0), [h0, curve.speed_at(h0)], events=stop, rtol=1e-10, atol=1e-10)
    assert out.y[0, -1] == pytest.approx(0.0, abs=0.5)  # m: where it stops, against 1800 m fallen
    assert out.t[-1] == pytest.approx(curve.time_at(h0), rel=2e-3)


def test_the_curve_gives_the_fuel_optimal_ignition_of_a_stage_that_cannot_hover() -> None:
    """Coasting from 1500 m at 150 m/s, the stage must light when its speed meets the curve; the closed form of
    coast-then-ceiling gives 2.934 s and a touchdown 14.320 s from now."""
    curve = braking_curve(0.0, 2000.0, 25.5, G, lambda h: 0.0)
    times = np.linspace(0.0, 6.0, 60001)
    heights = 1500.0 - 150.0 * times - 0.5 * G * times**2
    speeds = 150.0 + G * times
    due = np.array([v - curve.speed_at(h) for h, v in zip(heights, speeds, strict=True)]) >= 0.0
    t_light = float(times[np.argmax(due)])
    assert t_light == pytest.approx(2.9344, abs=1e-3)
    assert t_light + curve.time_at(float(heights[np.argmax(due)])) == pytest.approx(14.3202, abs=5e-3)


def test_even_burn_is_the_constant_deceleration_that_meets_the_aim() -> None:
    burn = even_burn(1000.0, 150.0, 5.0, G, lambda h: 0.0, (10.0, 30.0))
    assert burn.within_bounds
    assert burn.up_m_s2 == pytest.approx(G + (150.0**2 - 5.0**2) / 2000.0, rel=1e-9)
    assert burn.time_s == pytest.approx(2000.0 / 155.0, rel=1e-6)
    late = even_burn(100.0, 150.0, 0.0, G, lambda h: 0.0, (10.0, 30.0))
    assert not late.within_bounds and late.up_m_s2 == 30.0  # it needs more than the ceiling: the ceiling


def test_a_plan_follows_its_own_model() -> None:
    """The discretisation is exact: the plan's inputs, held over each step and integrated finely through the
    continuous model (drag as a damping included), give the plan's states."""
    # A cold start to convergence, tighter than flown (the model is the test, not the solver's tolerance): at the
    # 1e-3 flown the states drift from the plan by up to 14 cm, at 1e-5 by 3 cm
    qp = PoweredDescentQP(STEPS, WEIGHTS, max_iter=20000, eps_rel=1e-5)
    x = np.array([40.0, -25.0, -900.0, 4.0, -2.0, 120.0, 0.3, -0.2])
    ref = reference(2.0 * 900.0 / 120.0, damping_d=0.02)  # the even burn's time to go (drag aside)
    plan = qp.solve(0.0, x[:3], x[3:6], x[6:8], np.array([0.0, 0.0, 20.0]), ref)
    assert plan.ok, plan.status
    y = x.copy()
    for k in range(STEPS):
        for _ in range(50):
            y = rk4(y, plan.inputs[k], ref.dt_s / 50, damping_d=0.02)
        # The flown inputs are put inside the limits after the solve (mm/s^2 at most): cm of drift.
        assert np.allclose(y, plan.states[k + 1], atol=0.05), (k, y - plan.states[k + 1])


@settings(max_examples=25, deadline=None)
@given(
    north=st.floats(-80.0, 80.0),
    east=st.floats(-80.0, 80.0),
    height=st.floats(400.0, 1500.0),
    v_h=st.tuples(st.floats(-8.0, 8.0), st.floats(-8.0, 8.0)),
    v_down=st.floats(60.0, 170.0),
    stretch=st.floats(0.8, 1.25),
    unlit=st.floats(0.0, 1.5),
    tilt=st.floats(2.0, 15.0),
)
def test_every_solution_keeps_the_limits(
    north: float,
    east: float,
    height: float,
    v_h: tuple[float, float],
    v_down: float,
    stretch: float,
    unlit: float,
    tilt: float,
) -> None:
    """Whatever the state and a time to go up to a quarter off the even burn's (many of these cannot meet the
    aim: the end is a penalty, so they still solve), the inputs flown hold the thrust's floor and ceiling, the
    cone, the lean's and the throttle's rates."""
    qp = PoweredDescentQP(STEPS, WEIGHTS, max_iter=20000)
    ref = reference(stretch * (unlit + 2.0 * height / v_down), unlit_s=unlit, tilt_deg=tilt)
    u_prev = np.array([0.0, 0.0, 20.0])
    plan = qp.solve(0.0, np.array([north, east, -height]), np.array([*v_h, v_down]), np.zeros(2), u_prev, ref)
    if not plan.ok:  # flagged, and what it holds is the input in force: the caller's law stands in
        assert qp.failures == 1 and np.array_equal(plan.inputs[0], u_prev)
        return
    last = u_prev.copy()
    last[:2] = 0.0  # the cone at step 0 may be closed (unlit): the rate starts from inside it
    for k, u in enumerate(plan.inputs):
        assert ref.up_min_m_s2[k] - 1e-9 <= u[2] <= ref.up_max_m_s2[k] + 1e-9
        reach = ref.tilt_tan[k] * _INSCRIBED * u[2]
        assert np.max(np.abs(_DIRECTIONS @ u[:2])) <= reach + 1e-9
        if k > 0:
            # Where the cone shrinks below the last lean by the solver's tolerance, the cone wins: the rate may
            # be exceeded by that much (1e-4 relative), never more.
            assert np.all(np.abs(u[:2] - last[:2]) <= ref.lean_rate_m_s3[k] * ref.dt_s + 1e-4)
            assert abs(u[2] - last[2]) <= ref.up_rate_m_s3[k] * ref.dt_s + 1e-9
        last = u


def test_non_finite_input_is_refused_and_flagged() -> None:
    qp = PoweredDescentQP(STEPS, WEIGHTS)
    plan = qp.solve(
        0.0, np.array([0.0, math.nan, -500.0]), np.array([0.0, 0.0, 80.0]), np.zeros(2), np.zeros(3), reference(8.0)
    )
    assert not plan.ok and plan.status == "non-finite input" and qp.failures == 1


def test_re_solving_lands_a_point_mass_on_the_aim() -> None:
    """Plant-free: a stage that cannot hover coasts from 1500 m at 150 m/s, 50 m and 30 m off, drifting 5 m/s;
    it lights where the curve at 85 % of full thrust says, and the plan, re-solved at 10 Hz with the time to
    go shrinking, is flown through the lagging lean; each solve starts from the last one's answer moved onto its
    nodes. It arrives on the aim. (A marginal case: the lean works at its cone's edge in the last seconds, where
    the vertical channel needs most of the ceiling; to 1e-3 unscaled, or with 30 steps, it ends 2-3.5 m off.)"""
    qp = PoweredDescentQP(STEPS, WEIGHTS)
    ceiling = 0.85 * FULL
    curve = braking_curve(0.0, 2000.0, ceiling, G, lambda h: 0.0)
    x = np.array([50.0, -30.0, -1500.0, 5.0, -2.0, 150.0, 0.0, 0.0])
    dt, t = 0.01, 0.0
    while x[5] - curve.speed_at(-x[2]) < 0.0:  # the coast, until the burn is due
        x = rk4(x, np.zeros(3), dt)
        t += dt
    end = t + curve.time_at(-x[2])
    u = np.array([0.0, 0.0, ceiling])
    plan = None
    frames = solves = 0
    while t < end - 1e-9:
        if (plan is None or frames % 10 == 0) and end - t > 1.0:
            new = qp.solve(t, x[:3], x[3:6], x[6:8], u, reference(end - t))
            solves += 1
            plan = new if new.ok else plan
        frames += 1
        u = plan.input_at(t) if plan is not None else u
        x = rk4(x, u, dt)
        t += dt
    assert solves > 100 and qp.failures == 0
    assert np.linalg.norm(x[:3]) < 0.5  # m from the aim, from 1500 m up and 58 m off
    assert np.linalg.norm(x[3:6]) < 0.5  # m/s, from 150


def _descending_plan(qp: PoweredDescentQP, t_go_s: float) -> tuple[np.ndarray, BurnPlan]:
    x = np.array([30.0, -20.0, -900.0, 3.0, -1.0, 120.0, 0.0, 0.0])
    plan = qp.solve(0.0, x[:3], x[3:6], x[6:8], np.array([0.0, 0.0, 20.0]), reference(t_go_s))
    assert plan.ok, plan.status
    return x, plan


def test_the_warm_start_is_the_last_solution_moved_onto_the_new_nodes() -> None:
    qp = PoweredDescentQP(STEPS, WEIGHTS)
    _descending_plan(qp, 12.0)
    assert qp._last is not None
    t0, dt, z = qp._last
    assert np.array_equal(qp._shifted_start(t0, dt), z)  # the same nodes: the same iterate
    moved = qp._shifted_start(t0 + dt, dt)  # one node on: node k is the last plan's node k + 1, the end held
    assert moved is not None
    states, old = moved[: qp.n_x].reshape(STEPS + 1, -1), z[: qp.n_x].reshape(STEPS + 1, -1)
    assert np.allclose(states[:-1], old[1:], rtol=0.0, atol=1e-9) and np.array_equal(states[-1], old[-1])
    inputs = moved[qp.n_x : qp.n_x + qp.n_u].reshape(STEPS, -1)
    old_inputs = z[qp.n_x : qp.n_x + qp.n_u].reshape(STEPS, -1)
    assert np.allclose(inputs[:-1], old_inputs[1:], rtol=0.0, atol=1e-9)


def test_a_re_solve_a_tenth_of_a_second_on_starts_near_its_answer() -> None:
    """Flying the plan for 0.1 s and re-solving over the shrunk horizon: from the last solution moved onto the
    new nodes it takes fewer iterations than from OSQP's own last iterate (node k of the last plan, 0.1 s
    earlier) and a fraction of a cold start's (deterministic counts: OSQP checks its residuals every 25; 50,
    100 and 325 here), for an answer as good."""
    later = reference(11.9)
    starts = {}
    for name in ("moved", "as left"):
        qp = PoweredDescentQP(STEPS, WEIGHTS)
        if name == "as left":
            qp._shifted_start = lambda t_s, dt_s: None  # type: ignore[method-assign]
        x, plan = _descending_plan(qp, 12.0)
        u = plan.inputs[0]
        for _ in range(10):
            x = rk4(x, u, 0.01)
        starts[name] = qp.solve(0.1, x[:3], x[3:6], x[6:8], u, later)
    cold = PoweredDescentQP(STEPS, WEIGHTS).solve(0.1, x[:3], x[3:6], x[6:8], u, later)
    exact = PoweredDescentQP(STEPS, WEIGHTS, max_iter=20000, eps_rel=1e-7).solve(0.1, x[:3], x[3:6], x[6:8], u, later)
    moved, as_left = starts["moved"], starts["as left"]
    assert moved.ok and as_left.ok and cold.ok and exact.ok
    assert moved.iterations < as_left.iterations and moved.iterations * 3 <= cold.iterations
    # To OSQP's 1e-3 both stop within about 1 % of the optimal cost (1.1 and 1.5 % here); the warm start's is no
    # worse than the cold one's.
    assert exact.cost <= moved.cost <= min(cold.cost, 1.02 * exact.cost)
