"""Pieces shared by the OSQP problems of the landing burn: a sparse pattern whose values are updated in place,
and the exact discretisations of a damped, driven axis over a step with its inputs held."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp

from fsw.osqp_session import OsqpSession


class TripletPattern:
    """A sparse matrix assembled from (row, col, value) triplets in a fixed order; `values` in the same order
    give the CSC data array OSQP wants, so updates keep the pattern it factorised."""

    def __init__(self, rows: list[int], cols: list[int], shape: tuple[int, int]) -> None:
        order = np.arange(1, len(rows) + 1, dtype=float)
        m = sp.csc_matrix((order, (rows, cols)), shape=shape)
        if m.nnz != len(rows):
            raise ValueError("duplicate entries in a QP pattern")
        self.permutation = m.data.astype(np.int64) - 1
        self.matrix = m

    def csc(self, values: np.ndarray) -> sp.csc_matrix:
        m = self.matrix.copy()
        m.data = values[self.permutation]
        return m

    def data(self, values: np.ndarray) -> np.ndarray:
        return values[self.permutation]


def landing_solver(
    P: sp.csc_matrix,
    A: sp.csc_matrix,
    max_iter: int,
    eps_rel: float = 1e-4,
    check_dualgap: bool = True,
    scaled_termination: bool = False,
) -> OsqpSession:
    """OSQP set up for the landing plans: warm-started (each solve updates values only), unpolished, to 1e-4
    absolute: the plan is re-solved ten times a second, and the inputs flown are put inside the limits exactly.
    The relative tolerance and how OSQP ends are the 3-D burn's to change (fsw/powered_descent.py says why)."""
    n_rows, n_z = A.shape
    return OsqpSession(
        P=P,
        q=np.zeros(n_z),
        A=A,
        l=np.zeros(n_rows),
        u=np.zeros(n_rows),
        verbose=False,
        warm_starting=True,
        polishing=False,
        eps_abs=1e-4,
        eps_rel=eps_rel,
        check_dualgap=check_dualgap,
        scaled_termination=scaled_termination,
        max_iter=max_iter,
    )


def phi(rate: float, t: float) -> float:
    """int_0^t exp(-rate s) ds."""
    return -math.expm1(-rate * t) / rate if rate * t > 1e-9 else t


def phi_integral(rate: float, t: float) -> float:
    """int_0^t phi(rate, s) ds."""
    return (t - phi(rate, t)) / rate if rate * t > 1e-6 else 0.5 * t * t


class LagChainStep(NamedTuple):
    """`lag_chain_step`'s non-constant entries, as floats: Ad = [[1, phi_k, c Psi], [0, e_k, c psi], [0, 0, e_lam]],
    Bd = [[c (Phi_k - Psi), Phi_k], [c (phi_k - psi), phi_k], [1 - e_lam, 0]]."""

    phi_k: float
    c_big_psi: float
    e_k: float
    c_psi: float
    e_lam: float
    a_cmd_p: float  # c (Phi_k - Psi)
    big_phi_k: float
    a_cmd_v: float  # c (phi_k - psi)
    a_cmd_a: float  # 1 - e_lam


def lag_chain_terms(c: float, damping_per_s: float, lag_s: float, dt_s: float) -> LagChainStep:
    """Exact discretisation of one axis over a step: state (p, v, a), inputs (a_cmd, d) held. Closed form
    (the chain is triangular): a relaxes to a_cmd at 1/lag, v is driven by c a + d and damped at k."""
    k, lam, h = max(damping_per_s, 0.0), 1.0 / lag_s, dt_s
    if abs(k - lam) < 1e-6 * lam:  # the two rates equal: nudge one (the closed form's 0/0)
        k = lam * (1.0 - 1e-6)
    e_lam, e_k = math.exp(-lam * h), math.exp(-k * h)
    phi_k = phi(k, h)
    big_phi_k = phi_integral(k, h)
    psi = (e_lam - e_k) / (k - lam)  # int_0^h exp(-k (h - s)) exp(-lam s) ds
    big_psi = (phi(lam, h) - phi_k) / (k - lam)  # int_0^h psi
    return LagChainStep(
        phi_k, c * big_psi, e_k, c * psi, e_lam, c * (big_phi_k - big_psi), big_phi_k, c * (phi_k - psi), 1.0 - e_lam
    )


def lag_chain_step(c: float, damping_per_s: float, lag_s: float, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """`lag_chain_terms` as the matrices (Ad, Bd) of x_k+1 = Ad x_k + Bd (a_cmd, d)."""
    t = lag_chain_terms(c, damping_per_s, lag_s, dt_s)
    ad = np.array([[1.0, t.phi_k, t.c_big_psi], [0.0, t.e_k, t.c_psi], [0.0, 0.0, t.e_lam]])
    bd = np.array([[t.a_cmd_p, t.big_phi_k], [t.a_cmd_v, t.phi_k], [t.a_cmd_a, 0.0]])
    return ad, bd
