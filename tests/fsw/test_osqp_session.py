"""The OSQP session against OSQP's public API: the same C calls on the same data, so the same answers to the bit."""

from __future__ import annotations

import numpy as np
import osqp
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st

from fsw.osqp_session import OSQP_INFTY, OsqpSession

SETTINGS = {"verbose": False, "warm_starting": True, "polishing": False, "eps_abs": 1e-6, "eps_rel": 1e-6}


def _problem(rng: np.random.Generator, n: int, m: int) -> tuple[sp.csc_matrix, np.ndarray, sp.csc_matrix]:
    M = rng.normal(size=(n, n))
    P = sp.csc_matrix(np.triu(M.T @ M + 0.1 * np.eye(n)))
    A = sp.csc_matrix(np.vstack([np.eye(n), rng.normal(size=(m - n, n))]))
    return P, rng.normal(size=n), A


def _public(P: sp.csc_matrix, q: np.ndarray, A: sp.csc_matrix, low: np.ndarray, high: np.ndarray) -> osqp.OSQP:
    solver = osqp.OSQP()
    solver.setup(P=P, q=q, A=A, l=low, u=high, **SETTINGS)
    return solver


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 6), extra=st.integers(0, 4), updates=st.integers(1, 4))
def test_the_session_solves_as_the_public_api_to_the_bit(seed: int, n: int, extra: int, updates: int) -> None:
    """Set up alike, then the same sequence of value updates (vectors, P's values, A's values, infinite bounds)
    and warm-started solves: every iterate, status and iteration count is the public API's."""
    rng = np.random.default_rng(seed)
    m = n + extra
    P, q, A = _problem(rng, n, m)
    low, high = -np.abs(rng.normal(size=m)) - 0.1, np.abs(rng.normal(size=m)) + 0.1
    public = _public(P, q, A, low, high)
    session = OsqpSession(P=P, q=q, A=A, l=low, u=high, **SETTINGS)
    assert session.compiled
    for _ in range(updates):
        q = rng.normal(size=n)
        low, high = -np.abs(rng.normal(size=m)) - 0.1, np.abs(rng.normal(size=m)) + 0.1
        low[rng.random(m) < 0.2] = -np.inf  # unbounded rows: both clamp them to OSQP's infinity
        Px = P.data * rng.uniform(0.5, 1.5)  # scaled: still convex, same pattern
        Ax = A.data + rng.normal(scale=0.1, size=A.nnz)
        public.update(q=q, l=low, u=high, Px=Px, Ax=Ax)
        session.update(q=q, l=low, u=high, Px=Px, Ax=Ax)
        expected = public.solve(raise_error=False)
        got = session.solve()
        assert got.status_val == expected.info.status_val
        assert got.status == expected.info.status
        assert got.iterations == expected.info.iter
        assert got.x is not None
        assert np.array_equal(got.x, expected.x)
        assert got.obj_val == expected.info.obj_val


def test_without_the_compiled_solver_the_public_api_gives_the_same_answer() -> None:
    """The fallback for an OSQP release that no longer holds a compiled solver: the same answer."""
    rng = np.random.default_rng(7)
    P, q, A = _problem(rng, 4, 6)
    fast = OsqpSession(P=P, q=q, A=A, l=-np.ones(6), u=np.ones(6), **SETTINGS)
    slow = OsqpSession(P=P, q=q, A=A, l=-np.ones(6), u=np.ones(6), **SETTINGS)
    slow._compiled = None  # as if the release had none
    for session in (fast, slow):
        session.update(q=-q, u=2.0 * np.ones(6))
    a, b = fast.solve(), slow.solve()
    assert not slow.compiled
    assert a.x is not None and b.x is not None
    assert np.array_equal(a.x, b.x) and a.iterations == b.iterations


def test_an_infeasible_problem_is_a_status_not_an_exception() -> None:
    """x >= 1 and x <= -1 at once: OSQP certifies primal infeasibility; the session reports it."""
    P = sp.csc_matrix(np.eye(1))
    A = sp.csc_matrix(np.array([[1.0], [1.0]]))
    session = OsqpSession(P=P, q=np.zeros(1), A=A, l=np.array([1.0, -OSQP_INFTY]), u=np.array([OSQP_INFTY, -1.0]),
                          verbose=False)  # fmt: skip
    result = session.solve()
    assert result.status_val == int(osqp.SolverStatus.OSQP_PRIMAL_INFEASIBLE)
    assert result.status == "primal infeasible"


def test_a_solution_is_a_fresh_array() -> None:
    """The caller may keep or change x: the next solve does not write into it."""
    rng = np.random.default_rng(3)
    P, q, A = _problem(rng, 3, 3)
    session = OsqpSession(P=P, q=q, A=A, l=-np.ones(3), u=np.ones(3), **SETTINGS)
    first = session.solve().x
    assert first is not None
    kept = first.copy()
    session.update(q=-q)
    session.solve()
    assert np.array_equal(first, kept)


@pytest.mark.parametrize("bound", [np.inf, 1e40])
def test_bounds_beyond_osqps_infinity_are_clamped_as_the_public_api_does(bound: float) -> None:
    rng = np.random.default_rng(5)
    P, q, A = _problem(rng, 2, 2)
    low, high = -np.ones(2), np.array([bound, 1.0])
    public = _public(P, q, A, -np.ones(2), np.ones(2))
    session = OsqpSession(P=P, q=q, A=A, l=-np.ones(2), u=np.ones(2), **SETTINGS)
    public.update(l=low, u=high)
    session.update(l=low, u=high)
    expected, got = public.solve(raise_error=False), session.solve()
    assert got.x is not None
    assert np.array_equal(got.x, expected.x)
