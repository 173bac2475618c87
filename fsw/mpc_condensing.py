"""The attitude MPC's QP condensed: the states eliminated through the dynamics, leaving a dense QP over the
inputs alone. fsw.attitude_mpc's module docstring gives the model and the sparse QP this is derived from.

With x_{k+1} = Phi x_k + Gamma v_{held(k)} + r_k (k = 0..N-1; r_0 already holds Phi x_0), the stacked states
are X = c + G V:
- c, the free response: c_1 = r_0, c_{k+1} = Phi c_k + r_k;
- G, the inputs' response: G_1 = Gamma S_held(0), G_{k+1} = Phi G_k + Gamma S_held(k), where S_j picks v_j.
Phi = [[I, -F1], [0, E]] and Gamma = [[-F2], [F1]] (the discretisation's blocks). The sparse cost
    1/2 X' Pxx X + qx' X + 1/2 V' Pvv V + qv' V
becomes 1/2 V' (G' Pxx G + Pvv) V + (G' (Pxx c + qx) + qv)' V plus a constant: the same optimum, over Nc x 3
variables instead of N x 6 + Nc x 3. The input bounds and increments, which never touch a state, are then the
only constraints. Pxx is block diagonal: 2 w_stage on each state but the last, 2 w_term (6 x 6) on the last.

G and the Hessian change only when the linearisation does (a relinearisation); c and the gradient change every
call.
"""

from __future__ import annotations

import numpy as np

from booster.jit import kernel

N_X = 6  # the attitude MPC's state (e, w): pointing error and body rate, three each


def hessian_size(n_inputs: int) -> int:
    """Entries of the dense Hessian's upper triangle: its CSC data, column by column."""
    return n_inputs * (n_inputs + 1) // 2


def upper_triangle_pattern(n_inputs: int) -> tuple[np.ndarray, np.ndarray]:
    """CSC (indices, indptr) of a full upper triangle, explicit zeros included: the pattern is fixed at setup,
    and an entry that is zero at one linearisation (no gyroscopic coupling) is not at the next."""
    indices = np.concatenate([np.arange(col + 1) for col in range(n_inputs)])
    indptr = np.concatenate(([0], np.cumsum(np.arange(1, n_inputs + 1))))
    return indices.astype(np.int64), indptr.astype(np.int64)


@kernel(
    signature="void(f8[:, ::1], f8[:, ::1], f8[:, ::1], i8[::1], f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1])"
)
def condensed_hessian(
    F1: np.ndarray,
    E: np.ndarray,
    F2: np.ndarray,
    held: np.ndarray,
    w_stage: np.ndarray,
    w_term: np.ndarray,
    P_vv: np.ndarray,
    G: np.ndarray,
    Px: np.ndarray,
) -> None:
    """G (N x 6 rows, Nc x 3 columns) into G, and the upper triangle of G' Pxx G + P_vv into Px (CSC order)."""
    N = held.shape[0]
    n_v = P_vv.shape[0]
    for k in range(N):
        first = held[k] * 3  # the column block Gamma acts on
        for col in range(n_v):
            for a in range(3):
                e = 0.0
                w = 0.0
                if k > 0:
                    row = (k - 1) * N_X
                    e = G[row + a, col]
                    for b in range(3):
                        w_prev = G[row + 3 + b, col]
                        e -= F1[a, b] * w_prev
                        w += E[a, b] * w_prev
                if first <= col < first + 3:
                    e -= F2[a, col - first]
                    w += F1[a, col - first]
                G[k * N_X + a, col] = e
                G[k * N_X + 3 + a, col] = w
    last = (N - 1) * N_X
    slot = 0
    for c2 in range(n_v):
        for c1 in range(c2 + 1):
            acc = P_vv[c1, c2]
            for k in range(N - 1):
                for i in range(N_X):
                    acc += 2.0 * w_stage[i] * G[k * N_X + i, c1] * G[k * N_X + i, c2]
            for i in range(N_X):
                for m in range(N_X):
                    acc += 2.0 * w_term[i, m] * G[last + i, c1] * G[last + m, c2]
            Px[slot] = acc
            slot += 1


@kernel(signature="void(f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[:, ::1], f8[::1], f8[:, ::1], f8[::1], f8[::1])")
def condensed_gradient(
    F1: np.ndarray,
    E: np.ndarray,
    r: np.ndarray,
    q_sparse: np.ndarray,
    G: np.ndarray,
    w_stage: np.ndarray,
    w_term: np.ndarray,
    c: np.ndarray,
    q_v: np.ndarray,
) -> None:
    """The free response c (N x 6) from the dynamics' right-hand sides r (the sparse QP's first N x 6 bounds),
    and the condensed gradient G' (Pxx c + qx) + qv into q_v, from the sparse QP's linear cost q_sparse."""
    N = G.shape[0] // N_X
    n_v = G.shape[1]
    for k in range(N):
        row = k * N_X
        for a in range(3):
            e = r[row + a]
            w = r[row + 3 + a]
            if k > 0:
                prev = row - N_X
                e += c[prev + a]
                for b in range(3):
                    e -= F1[a, b] * c[prev + 3 + b]
                    w += E[a, b] * c[prev + 3 + b]
            c[row + a] = e
            c[row + 3 + a] = w
    for col in range(n_v):
        q_v[col] = q_sparse[N * N_X + col]
    last = (N - 1) * N_X
    for k in range(N):
        row = k * N_X
        for i in range(N_X):
            y = q_sparse[row + i]
            if k < N - 1:
                y += 2.0 * w_stage[i] * c[row + i]
            else:
                for m in range(N_X):
                    y += 2.0 * w_term[i, m] * c[last + m]
            for col in range(n_v):
                q_v[col] += G[row + i, col] * y
