"""Attitude model-predictive control: a QP over a horizon (condensed to its inputs, or sparse over states and
inputs), solved by OSQP at every call, linearised about the current state each time (the successive
linearisation of the thesis's future work, section 9.1).

Model, per call (body axes, inertia diagonal as fsw.vehicle_model gives it):

- state x_k = (e_k, w_k), k = 1..N: e the pointing error, the rotation vector (rad) that takes the stage axis
  onto the desired one (fsw.control.pointing_error_b: no roll component), w the body rate (rad/s);
- input v_j = M_j / I, j = 0..Nc-1: the body moment divided by the axis inertia (rad/s2). Angular-acceleration
  units keep the QP equally well scaled for a 3e7 kg m2 full stage and a 4e6 kg m2 empty one, and make the
  weights independent of the inertia. After the control horizon the last input is held (v_k = v_{Nc-1}).
- dynamics: Euler's equations I w_dot = M + d - w x I w linearised about the current rate w0
  (w x I w ~ c0 + J (w - w0), J = [w0]x I - [I w0]x), so w_dot = v - K w + f with K = J / I and
  f = (d + c0) / I (d the known disturbance moment); attitude error e_dot = w_ref - w to first order in e (the
  e x w terms are dropped: every call re-measures e). Zero-order hold over Ts, discretised exactly up to
  fourth order in K Ts (|K| ~ |w0|, so K Ts < 0.1 and the truncation is below 1e-7).
- reference: the errors E_k to the setpoints at t + k Ts, all measured at the current attitude; the step
  E_{k+1} - E_k drives the error dynamics, and w_ref = dE/dt is the rate the tracking cost asks for. A held
  setpoint gives E_k = E_0 and w_ref = 0; a sequence (a ramp of the thesis's pitch profile) is anticipated.

Cost (continuous-time weights, each stage multiplied by Ts so "thesis" and "ours" settings share weights):
    sum_{k=1..N-1} Ts (q_e |e_k|^2 + q_w |w_k - w_ref_k|^2)  +  terminal(x_N)
  + sum_{k=0..N-1} Ts r_a |v_k - v_eq|^2  +  sum_{j=0..Nc-1} Ts r_j |(v_j - v_{j-1}) / Ts|^2
with v_{-1} the moment applied last (over I), v_eq = (c0 - d) / I the input that holds the current rate
against the disturbance (penalising v - v_eq, not v, leaves no steady error under a known disturbance), and
the terminal cost either the stage cost or, by default, the per-axis LQR cost-to-go of the double integrator
with the same weights (the discrete Riccati solution): a short horizon then behaves like the infinite one.

Constraints: |v_j| <= M_max / I per axis (the allocator's current authority, per call) and
|v_j - v_{j-1}| <= Mdot_max Ts / I (moment-rate limit, per call, optional). The previous moment is clipped into
the new bounds first, so the QP is always feasible even when the authority shrinks.

The sparsity pattern is built once; a call writes new values into q, l and u (the affine terms: exact every
call) and, when the rate moved enough to change the Jacobian (relin_tol), into A, and solves warm-started.
By default (`condensed`) OSQP gets the same QP with the states eliminated through the dynamics
(fsw.mpc_condensing): 12 variables and 21 constraints instead of 132 and 141 at N 20, Nc 4, the Hessian dense
and rewritten instead of A. The optimum is the same (tests/fsw/test_attitude_mpc.py); in flight a solve took
9 iterations of 1.3 us against 25 of 5 us (seed 2).
A solve that does not converge within max_iter, converges inaccurately beyond a threshold, or exceeds its
time budget if one is set (OSQP's own run_time) returns `fallback=True` with zero moment: the caller flies
PID for that cycle. The budget is off by default: lockstep flights must be reproducible.
Non-finite inputs are refused like fsw.control.AttitudeController does: zero moment, `valid=False`.

The caller should call `update` every Ts (the QP's moment-rate rows assume one call per sample) and hold the
moment in between. A solve may start before its sample from the state predicted for it (`attitude_ahead`:
FlightSoftware solves in the frame before, after the answer, off the lockstep's critical path).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sp

from booster.frames import Quat, Vec3
from booster.jit import kernel
from fsw.frame_kernels import quat_from_rotation_vector_kernel, quat_multiply_kernel, rotation_matrix_kernel
from fsw.mpc_condensing import (
    N_X,  # (e_x, e_y, e_z, w_x, w_y, w_z)
    condensed_gradient,
    condensed_hessian,
    hessian_size,
    upper_triangle_pattern,
)
from fsw.osqp_session import OSQP_INFTY, OsqpSession

_SOLVED = int(osqp.SolverStatus.OSQP_SOLVED)
_SOLVED_INACCURATE = int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)
_UNFINISHED = frozenset(
    int(status)
    for status in (
        osqp.SolverStatus.OSQP_SOLVED,
        osqp.SolverStatus.OSQP_SOLVED_INACCURATE,
        osqp.SolverStatus.OSQP_MAX_ITER_REACHED,
        osqp.SolverStatus.OSQP_TIME_LIMIT_REACHED,
    )
)
N_V = 3  # (M_x, M_y, M_z) / I
_NO_AHEAD = np.empty((0, 3))  # no setpoints ahead: the present one held
_OSQP_NO_TIME_LIMIT_S = 1e10  # OSQP 1.x's own default: no limit
_NO_INFEASIBILITY_CHECK = 1e-30  # the certificates never pass: the QP cannot be infeasible
_SERIES_ORDER = 4  # terms of the K Ts series in the discretisation (module docstring)
# OSQP's initial ADMM step, by formulation (condensed: True). Sparse: with bounds active (saturation) 1.0 halved
# the worst iterations of 0.1. Condensed: 1.0 ran out of 200 iterations on 2 of 4,000 samples of
# benchmarks/bench_mpc.py's disturbed profile; 0.4 needed at most 105 there, and in flight (seed 2) 9
# iterations on average and 35 at most, against 15.5 and 55.
_RHO = {False: 1.0, True: 0.4}


@dataclass(frozen=True, slots=True)
class MpcSettings:
    """Horizon, weights (continuous-time, per unit of the module docstring's cost) and solver settings."""

    sample_time_s: float = 0.02
    horizon: int = 20  # N: prediction steps
    control_horizon: int = 4  # Nc: free inputs, the last held to the end of the horizon
    w_att: float = 100.0  # q_e, on the pointing error (rad)
    w_rate: float = 5.0  # q_w, on the rate error (rad/s)
    w_accel: float = 1.0  # r_a, on M / I - v_eq (rad/s2)
    w_jerk: float = 1e-3  # r_j, on d(M / I)/dt (rad/s3)
    terminal_cost: bool = True  # LQR cost-to-go on the last state (False: the stage cost, as Matlab's MPC)
    eps_abs: float = 1e-5
    eps_rel: float = 1e-5
    max_iter: int = 200  # warm-started it needs a few tens; a bound keeps a bad call from running on
    rho: float | None = None  # initial ADMM step; None: the formulation's own (_RHO above)
    # Residuals every 5th iteration: checked every one, they were a third of the solve (in flight 227 us a solve,
    # 23 iterations; every 5th, 147 us and 25); OSQP's 25 forces 25 iterations on a solve that needs a few.
    check_termination: int = 5
    # A solve that took longer (OSQP's run_time, wall clock) is late: fallback. Off by default: a wall-clock
    # decision would make lockstep flights irreproducible; max_iter bounds the work deterministically. Set it
    # (e.g. 1e-3) for real-time mode.
    solve_budget_s: float = math.inf
    max_prim_res: float = 1e-3  # "solved inaccurate" accepted up to this primal residual (rad, rad/s2)
    # The linearisation's matrices (A, or the condensed Hessian) are rewritten, and OSQP refactorises, when the
    # Jacobian K Ts moved by more than this: the rate
    # prediction's relative error per step stays below it. 0: every call (pure successive linearisation).
    relin_tol: float = 1e-4
    # The states eliminated (fsw.mpc_condensing): a dense QP over the Nc x 3 inputs, the same optimum. In flight
    # (N 20, Nc 4: 12 variables against 132) it is the faster; False solves the sparse QP over states and inputs.
    condensed: bool = True

    def __post_init__(self) -> None:
        problems = []
        if not (math.isfinite(self.sample_time_s) and self.sample_time_s > 0.0):
            problems.append(f"sample_time_s = {self.sample_time_s} must be positive")
        if self.horizon < 1:
            problems.append(f"horizon = {self.horizon} must be at least 1")
        if not 1 <= self.control_horizon <= self.horizon:
            problems.append(f"control_horizon = {self.control_horizon} must be in [1, horizon = {self.horizon}]")
        for name in ("w_att", "w_rate", "w_accel", "w_jerk"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                problems.append(f"{name} = {value} must be finite and non-negative")
        if self.w_accel <= 0.0 and self.w_jerk <= 0.0:
            problems.append("w_accel or w_jerk must be positive (else the inputs are not determined)")
        if self.terminal_cost and self.w_accel <= 0.0:
            problems.append("terminal_cost needs w_accel > 0 (the Riccati equation's input weight)")
        if not self.solve_budget_s > 0.0:
            problems.append(f"solve_budget_s = {self.solve_budget_s} must be positive (inf: no budget)")
        if self.rho is not None and not (math.isfinite(self.rho) and self.rho > 0.0):
            problems.append(f"rho = {self.rho} must be positive")
        if not (math.isfinite(self.relin_tol) and self.relin_tol >= 0.0):
            problems.append(f"relin_tol = {self.relin_tol} must be finite and non-negative")
        if self.max_iter < 1 or self.check_termination < 1:
            problems.append("max_iter and check_termination must be at least 1")
        if problems:
            raise ValueError("; ".join(problems))


# Thesis section 6.3.1: sample time 0.1 s, prediction horizon 5, control horizon 2. The thesis gives no
# weights (Matlab's MPC Designer chose them); ours are used, with Matlab's cost shape (no terminal term).
THESIS_SETTINGS = MpcSettings(sample_time_s=0.1, horizon=5, control_horizon=2, terminal_cost=False)


@dataclass(frozen=True, slots=True)
class MpcOutput:
    moment_b_n_m: tuple[float, float, float]
    pointing_error_rad: float  # |E_0|, as AttitudeOutput.pointing_error_rad
    predicted_error_rad: float  # |e_N|: the pointing error the plan ends the horizon with
    solve_time_s: float  # OSQP's run_time (setup of the values excluded)
    iterations: int
    status: str  # OSQP's status text, or "rejected" for non-finite input
    fallback: bool  # the solver failed or ran late: fly PID this cycle
    valid: bool  # False: the input was refused (zero moment)


def pointing_errors_b(R_b_to_ned: np.ndarray, x_des_ned: np.ndarray) -> np.ndarray:
    """pointing_error_b for many setpoints at one attitude: (K, 3) desired axes (NED) -> (K, 3) rotations."""
    out = np.empty((len(x_des_ned), 3))
    _pointing_errors_into(
        np.ascontiguousarray(R_b_to_ned, dtype=float), np.ascontiguousarray(x_des_ned, dtype=float), out
    )
    return out


@kernel
def _pointing_errors_into(R: np.ndarray, x_des: np.ndarray, out: np.ndarray) -> None:
    for k in range(x_des.shape[0]):
        # R^T x_des: each setpoint in body axes (the length cancels below)
        d0 = x_des[k, 0] * R[0, 0] + x_des[k, 1] * R[1, 0] + x_des[k, 2] * R[2, 0]
        d1 = x_des[k, 0] * R[0, 1] + x_des[k, 1] * R[1, 1] + x_des[k, 2] * R[2, 1]
        d2 = x_des[k, 0] * R[0, 2] + x_des[k, 1] * R[1, 2] + x_des[k, 2] * R[2, 2]
        length = math.sqrt(d0 * d0 + d1 * d1 + d2 * d2)
        s = math.hypot(d1, d2)  # |x_b cross d|
        angle = math.atan2(s, d0)
        out[k, 0] = 0.0
        if s >= 1e-9 * length:
            out[k, 1] = -d2 * (angle / s)
            out[k, 2] = d1 * (angle / s)
        else:
            # Aligned, or exactly opposite: pitch is the axis the flip uses (as pointing_error_b).
            out[k, 1] = angle if d0 < 0.0 else 0.0
            out[k, 2] = 0.0


@kernel(signature="void(f8[:, ::1], f8, f8[:, ::1], f8[:, ::1], f8[:, ::1])")
def _discretise(K: np.ndarray, ts: float, E: np.ndarray, F1: np.ndarray, F2: np.ndarray) -> None:
    """E = exp(-K Ts), F1 = int_0^Ts exp(-K s) ds, F2 = int_0^Ts F1(s) ds, as power series in K Ts, into E, F1, F2.
    (Compiled, ts ** n is numba's repeated squaring, not libm's pow: for n >= 5 they may differ in the last bit,
    in terms 1e-10 below the last bit of the sums they join; tests/test_aot.py holds the results to the bit.)"""
    term = np.eye(3)
    nxt = np.empty((3, 3))
    for i in range(3):
        for j in range(3):
            unit = 1.0 if i == j else 0.0
            E[i, j] = unit
            F1[i, j] = ts * unit
            F2[i, j] = 0.5 * ts * ts * unit
    factorial = 1.0
    for n in range(1, _SERIES_ORDER + 1):
        for i in range(3):
            for j in range(3):
                nxt[i, j] = -(term[i, 0] * K[0, j] + term[i, 1] * K[1, j] + term[i, 2] * K[2, j])
        factorial *= n
        for i in range(3):
            for j in range(3):
                term[i, j] = nxt[i, j]
                E[i, j] += term[i, j] * ts**n / factorial
                F1[i, j] += term[i, j] * ts ** (n + 1) / (factorial * (n + 1))
                F2[i, j] += term[i, j] * ts ** (n + 2) / (factorial * (n + 1) * (n + 2))


@kernel(signature="f8(f8[::1], f8[::1], f8[:, ::1], f8[:, ::1])")
def _jacobian(omega: np.ndarray, inertia: np.ndarray, K_ref: np.ndarray, K: np.ndarray) -> float:
    """K = J / I (module docstring), J = [w0]x I - [I w0]x, into K; returns max |K - K_ref|."""
    h0, h1, h2 = inertia[0] * omega[0], inertia[1] * omega[1], inertia[2] * omega[2]
    w0, w1, w2 = omega[0], omega[1], omega[2]
    i0, i1, i2 = inertia[0], inertia[1], inertia[2]
    # [w]x diag(I) - [h]x, each row over its axis inertia.
    K[0, 0], K[0, 1], K[0, 2] = 0.0, (h2 - w2 * i1) / i0, (w1 * i2 - h1) / i0
    K[1, 0], K[1, 1], K[1, 2] = (w2 * i0 - h2) / i1, 0.0, (h0 - w0 * i2) / i1
    K[2, 0], K[2, 1], K[2, 2] = (h1 - w1 * i0) / i2, (w0 * i1 - h0) / i2, 0.0
    change = 0.0
    for i in range(3):
        for j in range(3):
            change = max(change, abs(K[i, j] - K_ref[i, j]))
    return change


@kernel(signature="f8(f8[::1], i8, f8[::1], f8[::1], f8[::1], f8[:, ::1], b1, f8[::1], f8[::1])")
def _plan_of(
    x: np.ndarray,
    iv: int,
    first: np.ndarray,
    inertia: np.ndarray,
    free: np.ndarray,
    G: np.ndarray,
    condensed: bool,
    moment: np.ndarray,
    plan_x: np.ndarray,
) -> float:
    """The solution's plan: NaN if x has a non-finite entry; else the first moment, clipped into the first
    input's bounds (ADMM meets them to its tolerance only), into `moment`, the predicted states (N x 6, flat)
    into plan_x (condensed: c + G V) and |e_N| returned."""
    for i in range(x.shape[0]):
        if not math.isfinite(x[i]):
            return math.nan
    for a in range(3):
        moment[a] = inertia[a] * min(max(x[iv + a], first[a]), first[3 + a])
    for i in range(plan_x.shape[0]):
        if condensed:
            acc = free[i]
            for j in range(G.shape[1]):
                acc += G[i, j] * x[j]
            plan_x[i] = acc
        else:
            plan_x[i] = x[i]
    last = plan_x.shape[0] - N_X
    return math.sqrt(plan_x[last] ** 2 + plan_x[last + 1] ** 2 + plan_x[last + 2] ** 2)


@kernel  # inside _prepare only: compiled into it, not exported
def _qp_vectors(
    R: np.ndarray,
    ahead: np.ndarray,
    x0_des: np.ndarray,
    omega: np.ndarray,
    inertia: np.ndarray,
    v_max: np.ndarray,
    dv_max: np.ndarray,
    disturbance: np.ndarray,
    last_moment: np.ndarray,
    Ed: np.ndarray,
    F1: np.ndarray,
    F2: np.ndarray,
    w_stage: np.ndarray,
    w_term: np.ndarray,
    w_accel: np.ndarray,
    w_jerk: float,
    ts: float,
    N: int,
    Nc: int,
    lo: np.ndarray,
    hi: np.ndarray,
    qv: np.ndarray,
    first: np.ndarray,
) -> float:
    """The QP's vectors for one call, into lo, hi and q (the layout of AttitudeMpc.__init__), and the first
    input's bounds into `first` (lower, upper); returns |E_0|. Compiled: as some sixty numpy calls on
    3-vectors it cost 230 us a call, fifteen times OSQP's warm-started solve."""
    # Reference: errors to the setpoints at t + k Ts, k = 0..N, all at the current attitude; the last setpoint
    # ahead held if there are fewer than N.
    setpoints = np.empty((N + 1, 3))
    count = min(ahead.shape[0], N)
    for k in range(N + 1):
        for a in range(3):
            if k == 0 or count == 0:
                setpoints[k, a] = x0_des[a]
            else:
                setpoints[k, a] = ahead[min(k, count) - 1, a]
    E = np.empty((N + 1, 3))
    _pointing_errors_into(R, setpoints, E)

    # c0 = w0 x I w0; f the constant input over a step, v_eq the input that holds the rate (module docstring).
    h0, h1, h2 = inertia[0] * omega[0], inertia[1] * omega[1], inertia[2] * omega[2]
    c = (omega[1] * h2 - omega[2] * h1, omega[2] * h0 - omega[0] * h2, omega[0] * h1 - omega[1] * h0)
    f = np.empty(3)
    v_eq = np.empty(3)
    for a in range(3):
        f[a] = (disturbance[a] + c[a]) / inertia[a]
        v_eq[a] = (c[a] - disturbance[a]) / inertia[a]

    # Dynamics rows: x_{k+1} - Phi x_k - Gamma v = gamma + (dE_k, 0); x_0 moves to the right-hand side.
    for a in range(3):
        gamma_e = -(F2[a, 0] * f[0] + F2[a, 1] * f[1] + F2[a, 2] * f[2])
        gamma_w = F1[a, 0] * f[0] + F1[a, 1] * f[1] + F1[a, 2] * f[2]
        for k in range(N):
            lo[k * N_X + a] = gamma_e + (E[k + 1, a] - E[k, a])
            lo[k * N_X + 3 + a] = gamma_w
        lo[a] += E[0, a] - (F1[a, 0] * omega[0] + F1[a, 1] * omega[1] + F1[a, 2] * omega[2])
        lo[3 + a] += Ed[a, 0] * omega[0] + Ed[a, 1] * omega[1] + Ed[a, 2] * omega[2]
    for i in range(N * N_X):
        hi[i] = lo[i]

    # Input bounds; the first intersected with the increment from the previous moment (clipped into the new
    # bounds: always feasible); then the increments' bounds.
    ib = N * N_X
    inc = ib + Nc * N_V
    for a in range(3):
        v_prev = min(max(last_moment[a] / inertia[a], -v_max[a]), v_max[a])
        first[a] = max(-v_max[a], v_prev - dv_max[a])
        first[3 + a] = min(v_max[a], v_prev + dv_max[a])
        for j in range(Nc):
            lo[ib + j * N_V + a] = -v_max[a]
            hi[ib + j * N_V + a] = v_max[a]
        lo[ib + a], hi[ib + a] = first[a], first[3 + a]
        for j in range(Nc - 1):
            lo[inc + j * N_V + a] = -dv_max[a]
            hi[inc + j * N_V + a] = dv_max[a]
        # Linear cost of the inputs: about v_eq, the first increment from v_prev.
        for j in range(Nc):
            qv[ib + j * N_V + a] = v_eq[a] * (-2.0 * w_accel[j * N_V + a])
        qv[ib + a] -= 2.0 * w_jerk * v_prev

    # Linear cost of the states: the rate the setpoints' motion asks for (central difference, backward at the
    # end), with the stage weights and, on the last state, the terminal one.
    r = np.zeros(N_X)
    for k in range(N):
        for a in range(3):
            if k < N - 1:
                r[3 + a] = (E[k + 2, a] - E[k, a]) / (2.0 * ts)
            else:
                r[3 + a] = (E[N, a] - E[N - 1, a]) / ts
        for i in range(N_X):
            if k < N - 1:
                qv[k * N_X + i] = -2.0 * r[i] * w_stage[i]
            else:
                acc = 0.0
                for j in range(N_X):
                    acc += -2.0 * w_term[i, j] * r[j]
                qv[k * N_X + i] = acc
    return math.sqrt(E[0, 0] * E[0, 0] + E[0, 1] * E[0, 1] + E[0, 2] * E[0, 2])


@kernel(
    signature="Tuple((UniTuple(f8, 4), UniTuple(f8, 3)))(UniTuple(f8, 4), UniTuple(f8, 3), UniTuple(f8, 3),"
    " UniTuple(f8, 3), f8)"
)
def attitude_ahead(
    q: Quat, omega_b_rad_s: Vec3, moment_b_n_m: Vec3, inertia_kg_m2: Vec3, dt_s: float
) -> tuple[Quat, Vec3]:
    """The attitude and body rate dt later under a constant moment (all of it: the controls' and the
    disturbance): Euler's equations by Heun's method, the attitude turned by the mean rate. The state a solve
    started now should plan from when its moment applies only then (FlightSoftware.task_control_ahead)."""
    i0, i1, i2 = inertia_kg_m2
    m0, m1, m2 = moment_b_n_m
    w0, w1, w2 = omega_b_rad_s
    # I w_dot = M - w x I w
    a0 = (m0 - (w1 * i2 * w2 - w2 * i1 * w1)) / i0
    a1 = (m1 - (w2 * i0 * w0 - w0 * i2 * w2)) / i1
    a2 = (m2 - (w0 * i1 * w1 - w1 * i0 * w0)) / i2
    p0, p1, p2 = w0 + dt_s * a0, w1 + dt_s * a1, w2 + dt_s * a2
    b0 = (m0 - (p1 * i2 * p2 - p2 * i1 * p1)) / i0
    b1 = (m1 - (p2 * i0 * p0 - p0 * i2 * p2)) / i1
    b2 = (m2 - (p0 * i1 * p1 - p1 * i0 * p0)) / i2
    n0, n1, n2 = w0 + 0.5 * dt_s * (a0 + b0), w1 + 0.5 * dt_s * (a1 + b1), w2 + 0.5 * dt_s * (a2 + b2)
    turn = quat_from_rotation_vector_kernel((0.5 * (w0 + n0) * dt_s, 0.5 * (w1 + n1) * dt_s, 0.5 * (w2 + n2) * dt_s))
    r = quat_multiply_kernel(q, turn)
    norm = math.sqrt(r[0] * r[0] + r[1] * r[1] + r[2] * r[2] + r[3] * r[3])
    return (r[0] / norm, r[1] / norm, r[2] / norm, r[3] / norm), (n0, n1, n2)


def lqr_cost_to_go(settings: MpcSettings) -> np.ndarray:
    """Per-axis terminal weight (2 x 2, on (e, w)): the discrete Riccati solution of the double integrator
    e+ = e - Ts w - Ts^2/2 v, w+ = w + Ts v with the stage weights Ts diag(q_e, q_w) and Ts r_a."""
    import scipy.linalg  # here: a sixteenth of a second of every FSW's start, and only an MPC needs it

    ts = settings.sample_time_s
    A = np.array(((1.0, -ts), (0.0, 1.0)))
    B = np.array(((-0.5 * ts * ts,), (ts,)))
    Q = ts * np.diag((settings.w_att, settings.w_rate))
    R = np.array(((ts * settings.w_accel,),))
    P: np.ndarray = scipy.linalg.solve_discrete_are(A, B, Q, R)
    return P


class _Pattern:
    """A sparse matrix's entries, each taking its value from a slot of a small source vector: the CSC data is
    then `source[slots]`, one gather per call, in an order fixed at setup."""

    def __init__(self, shape: tuple[int, int]) -> None:
        self.shape = shape
        self.rows: list[int] = []
        self.cols: list[int] = []
        self.tags: list[int] = []

    def add(self, row: int, col: int, tag: int) -> None:
        self.rows.append(row)
        self.cols.append(col)
        self.tags.append(tag)

    def block(self, row: int, col: int, tags: np.ndarray) -> None:
        for (i, j), tag in np.ndenumerate(tags):
            self.add(row + i, col + j, int(tag))

    def diagonal(self, row: int, col: int, size: int, tag: int) -> None:
        for i in range(size):
            self.add(row + i, col + i, tag)

    def csc(self, source: np.ndarray) -> tuple[sp.csc_matrix, np.ndarray]:
        """The matrix with values from `source`, and the slot of each CSC data entry."""
        order = np.arange(1, len(self.rows) + 1, dtype=float)  # entry ids, never zero: none is dropped
        pattern = sp.csc_matrix((order, (self.rows, self.cols)), shape=self.shape)
        pattern.sort_indices()
        if pattern.nnz != len(self.rows):
            raise ValueError("duplicate entries in a QP pattern")
        slots = np.asarray(self.tags)[pattern.data.astype(int) - 1]
        return sp.csc_matrix((source[slots], pattern.indices, pattern.indptr), shape=self.shape), slots


# Slots of the constraint matrix's source vector: constants, then the linearisation's blocks (row-major).
_ONE, _MINUS_ONE = 0, 1
_PHI_EW = 2 + np.arange(9).reshape(3, 3)  # -d e_{k+1} / d w_k = F1
_PHI_WW = 11 + np.arange(9).reshape(3, 3)  # -d w_{k+1} / d w_k = -E
_GAM_E = 20 + np.arange(9).reshape(3, 3)  # -d e_{k+1} / d v = F2
_GAM_W = 29 + np.arange(9).reshape(3, 3)  # -d w_{k+1} / d v = -F1
# The flat input vector of AttitudeMpc._flat: q 0-3, omega 4-6, x_des 7-9, inertia 10-12, moment limit 13-15,
# moment-rate limit 16-18, disturbance 19-21. The checked inputs: omega, the unit x_des, inertia, v_max, dv_max,
# the disturbance, three each.
_N_INPUTS = 18


@kernel  # inside _prepare only: compiled into it, not exported
def _checked_inputs(flat: np.ndarray, ts: float, R: np.ndarray, out: np.ndarray) -> bool:
    """False when any input is non-finite or out of its domain (limits may be +inf, never NaN or negative);
    else the attitude's rotation matrix into R and the inputs the QP uses into `out` (above)."""
    for i in range(22):
        if math.isnan(flat[i]) or (math.isinf(flat[i]) and not 13 <= i < 19):
            return False
    for a in range(3):
        if flat[10 + a] <= 0.0 or flat[13 + a] < 0.0 or flat[16 + a] <= 0.0:
            return False
    q_norm = math.sqrt(flat[0] * flat[0] + flat[1] * flat[1] + flat[2] * flat[2] + flat[3] * flat[3])
    x_norm = math.sqrt(flat[7] * flat[7] + flat[8] * flat[8] + flat[9] * flat[9])
    if q_norm < 1e-9 or x_norm < 1e-9:
        return False
    rows = rotation_matrix_kernel((flat[0] / q_norm, flat[1] / q_norm, flat[2] / q_norm, flat[3] / q_norm))
    for i in range(3):
        for j in range(3):
            R[i, j] = rows[i][j]
    for a in range(3):
        out[a] = flat[4 + a]
        out[3 + a] = flat[7 + a] / x_norm
        out[6 + a] = flat[10 + a]
        # Infinite limits become OSQP's infinity (1e30) through the bounds; inf / I stays inf.
        out[9 + a] = flat[13 + a] / flat[10 + a]
        out[12 + a] = flat[16 + a] * ts / flat[10 + a]
        out[15 + a] = flat[19 + a]
    return True


# _prepare's answer: the inputs refused, the QP's vectors ready, or ready with the linearisation rewritten too.
_REFUSED, _READY, _RELINEARISED = -1, 0, 1


@kernel(
    signature="i8(f8[::1], f8[:, ::1], f8, i8, i8, f8, b1, b1, f8[::1], f8[:, ::1], f8[::1], f8, i8[::1], f8[:, ::1],"
    " f8[::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[:, ::1], f8[::1], f8[::1], f8[::1],"
    " f8[::1], f8[::1], f8[::1], f8[::1], f8[::1])"
)
def _prepare(
    flat: np.ndarray,
    ahead: np.ndarray,
    ts: float,
    N: int,
    Nc: int,
    relin_tol: float,
    linearised: bool,
    condensed: bool,
    w_stage: np.ndarray,
    w_term: np.ndarray,
    w_accel: np.ndarray,
    w_jerk: float,
    held: np.ndarray,
    P_vv: np.ndarray,
    last_moment: np.ndarray,
    K_used: np.ndarray,
    E: np.ndarray,
    F1: np.ndarray,
    F2: np.ndarray,
    G: np.ndarray,
    R: np.ndarray,
    Px: np.ndarray,
    lo: np.ndarray,
    hi: np.ndarray,
    qv: np.ndarray,
    first: np.ndarray,
    free: np.ndarray,
    q_condensed: np.ndarray,
    out: np.ndarray,
) -> int:
    """One call's work before the solve, in one compiled call (as six, each handing over its arrays, it cost
    twice as much): the inputs checked, the Jacobian and, when it moved by more than relin_tol (or never was),
    the discretisation (E, F1, F2, K_used) and the condensed G and Hessian rewritten; then the QP's vectors, the
    bounds clamped to OSQP's infinity, and the condensed gradient. out: the checked inputs (_checked_inputs),
    then |E_0|."""
    inputs = np.empty(_N_INPUTS)
    if not _checked_inputs(flat, ts, R, inputs):
        return _REFUSED
    omega, x0_des, inertia = inputs[0:3].copy(), inputs[3:6].copy(), inputs[6:9].copy()
    v_max, dv_max, disturbance = inputs[9:12].copy(), inputs[12:15].copy(), inputs[15:18].copy()
    K = np.empty((3, 3))
    moved = _jacobian(omega, inertia, K_used, K)
    answer = _READY
    if not linearised or moved * ts > relin_tol:
        answer = _RELINEARISED
        for i in range(3):
            for j in range(3):
                K_used[i, j] = K[i, j]
        _discretise(K, ts, E, F1, F2)
        if condensed:
            condensed_hessian(F1, E, F2, held, w_stage, w_term, P_vv, G, Px)
    pointing = _qp_vectors(
        R, ahead, x0_des, omega, inertia, v_max, dv_max, disturbance, last_moment, E, F1, F2, w_stage, w_term,
        w_accel, w_jerk, ts, N, Nc, lo, hi, qv, first,
    )  # fmt: skip
    for i in range(lo.shape[0]):
        lo[i] = max(lo[i], -OSQP_INFTY)
        hi[i] = min(hi[i], OSQP_INFTY)
    if condensed:
        condensed_gradient(F1, E, lo, qv, G, w_stage, w_term, free, q_condensed)
    for i in range(_N_INPUTS):
        out[i] = inputs[i]
    out[_N_INPUTS] = pointing
    return answer


class AttitudeMpc:
    """The QP of the module docstring, set up once; `update` re-linearises, solves and returns the moment."""

    def __init__(self, settings: MpcSettings) -> None:
        self.settings = s = settings
        N, Nc, ts = s.horizon, s.control_horizon, s.sample_time_s
        # The sparse layout (the condensed QP keeps its input rows and columns): every call's vectors are built
        # in it (_qp_vectors).
        n_var = N * N_X + Nc * N_V
        n_con = N * N_X + Nc * N_V + (Nc - 1) * N_V
        iv = N * N_X  # first input variable
        ib = N * N_X  # first input-bound row
        inc = N * N_X + Nc * N_V  # first increment row
        # Each prediction step's input: v_j until the control horizon, then the last one held.
        self._held = np.minimum(np.arange(N), Nc - 1)

        # --- cost: P is constant (weights only); q changes with the reference and the previous input ---
        self._w_stage = ts * np.concatenate((np.full(3, s.w_att), np.full(3, s.w_rate)))
        term = lqr_cost_to_go(s) if s.terminal_cost else np.diag(self._w_stage[[0, 3]])
        self.terminal_2x2 = term
        self._w_term = np.zeros((N_X, N_X))
        for axis in range(3):
            idx = np.array((axis, 3 + axis))
            self._w_term[np.ix_(idx, idx)] = term
        multiplicity = np.bincount(self._held, minlength=Nc).astype(float)  # held input counted each step
        self._w_accel = ts * s.w_accel * np.repeat(multiplicity, N_V)
        self._w_jerk = s.w_jerk / ts
        P = sp.lil_matrix((n_var, n_var))
        for k in range(N - 1):
            for i in range(N_X):
                P[k * N_X + i, k * N_X + i] = 2.0 * self._w_stage[i]
        last = (N - 1) * N_X
        for i in range(N_X):
            for j in range(i, N_X):
                if self._w_term[i, j] != 0.0:
                    P[last + i, last + j] = 2.0 * self._w_term[i, j]
        for j in range(Nc):
            for a in range(N_V):
                col = iv + j * N_V + a
                jerk_terms = 1.0 if j == Nc - 1 else 2.0  # (v_j - v_{j-1}) and (v_{j+1} - v_j)
                P[col, col] = 2.0 * (self._w_accel[j * N_V + a] + jerk_terms * self._w_jerk)
                if j > 0:
                    P[col - N_V, col] = -2.0 * self._w_jerk
        P_csc = sp.csc_matrix(sp.triu(P))

        # --- constraints: dynamics (equalities), input bounds, input increments ---
        pattern = _Pattern((n_con, n_var))
        for k in range(N):
            row = k * N_X
            pattern.diagonal(row, k * N_X, N_X, _ONE)  # x_{k+1}
            if k > 0:
                prev = (k - 1) * N_X
                pattern.diagonal(row, prev, 3, _MINUS_ONE)  # e_k, identity in Phi
                pattern.block(row, prev + 3, _PHI_EW)
                pattern.block(row + 3, prev + 3, _PHI_WW)
            v = iv + int(self._held[k]) * N_V
            pattern.block(row, v, _GAM_E)
            pattern.block(row + 3, v, _GAM_W)
        for j in range(Nc):
            pattern.diagonal(ib + j * N_V, iv + j * N_V, N_V, _ONE)
        for j in range(1, Nc):
            row = inc + (j - 1) * N_V
            pattern.diagonal(row, iv + j * N_V, N_V, _ONE)
            pattern.diagonal(row, iv + (j - 1) * N_V, N_V, _MINUS_ONE)
        # Set up with a representative linearisation (a slow tumble of the thesis's stage): OSQP's scaling is
        # computed from these values once; zeros would not matter to the pattern (the ids above fix it).
        phi = self._linearisation(np.array((0.01, 0.02, 0.01)), np.array((3.8e5, 3.1e7, 3.1e7)))
        A_csc, self._slots = pattern.csc(self._a_source(phi))
        self._P_vv: np.ndarray = np.zeros((0, 0))
        self._G: np.ndarray = np.zeros((0, 0))
        self._Px = np.zeros(0)
        self._free = np.zeros(N * N_X)  # the free response c (condensed)
        self._q_condensed = np.zeros(Nc * N_V)
        if s.condensed:
            # Only the input rows stay, on the input columns; the Hessian is dense and changes with the
            # linearisation (fsw.mpc_condensing).
            upper = P_csc.toarray()[iv:, iv:]
            self._P_vv = np.ascontiguousarray(upper + np.triu(upper, 1).T)
            self._G = np.zeros((N * N_X, Nc * N_V))
            self._Px = np.zeros(hessian_size(Nc * N_V))
            condensed_hessian(
                phi[1], phi[0], phi[2], self._held, self._w_stage, self._w_term, self._P_vv, self._G, self._Px
            )
            indices, indptr = upper_triangle_pattern(Nc * N_V)
            P_csc = sp.csc_matrix((self._Px.copy(), indices, indptr), shape=(Nc * N_V, Nc * N_V))
            A_csc = sp.csc_matrix(A_csc[ib:, iv:])
        self._iv = 0 if s.condensed else iv  # first input variable of the QP solved
        self._rows = ib if s.condensed else 0  # the QP's first bound row in the sparse layout's vectors
        self.n_var, self.n_con = P_csc.shape[0], A_csc.shape[0]
        self.nnz_P = int(P_csc.nnz)
        self.nnz_A = int(A_csc.nnz)

        self._solver = OsqpSession(
            P=P_csc,
            q=np.zeros(self.n_var),
            A=A_csc,
            l=np.zeros(self.n_con),
            u=np.zeros(self.n_con),
            verbose=False,
            warm_starting=True,
            polishing=False,
            eps_abs=s.eps_abs,
            eps_rel=s.eps_rel,
            # The QP is feasible by construction (free states, non-empty boxes); with authorities of a few
            # 1e-5 rad/s^2 OSQP's default certificate tolerance declared it infeasible (hypothesis found it).
            eps_prim_inf=_NO_INFEASIBILITY_CHECK,
            eps_dual_inf=_NO_INFEASIBILITY_CHECK,
            max_iter=s.max_iter,
            check_termination=s.check_termination,
            rho=_RHO[s.condensed] if s.rho is None else s.rho,
            time_limit=s.solve_budget_s if math.isfinite(s.solve_budget_s) else _OSQP_NO_TIME_LIMIT_S,
        )
        self._l = np.zeros(n_con)
        self._u = np.zeros(n_con)
        self._q = np.zeros(n_var)
        self._first = np.zeros(2 * N_V)  # the first input's bounds: (lower, upper)
        self._R = np.zeros((3, 3))  # the attitude's rotation matrix, this call's
        self._work = np.zeros(_N_INPUTS + 1)  # _prepare's out
        self._last_moment_n_m: np.ndarray = np.zeros(3)
        self._plan_x = np.zeros(N * N_X)  # the last accepted plan's states, flat
        self._trial_x = np.zeros(N * N_X)  # this call's, until it is accepted
        self._plan_solution: np.ndarray = np.zeros(self.n_var)
        self._plan_inertia: np.ndarray = np.ones(3)
        self._linearised = False
        self._K_used = np.zeros((3, 3))  # the Jacobian the QP's matrices were last written with
        self._phi = (np.eye(3), ts * np.eye(3), 0.5 * ts * ts * np.eye(3))  # (E, F1, F2) of _K_used
        self.solves = 0
        self.fallbacks = 0
        self.rejected = 0
        self.relinearisations = 0

    # --- state ---------------------------------------------------------------------------------------
    def reset(self) -> None:
        """Forget the previous moment and the warm start (a new flight, or after the PID flew a while)."""
        self._last_moment_n_m = np.zeros(3)
        self._solver.warm_start(x=np.zeros(self.n_var), y=np.zeros(self.n_con))

    def applied(self, moment_b_n_m: Sequence[float] | np.ndarray) -> None:
        """The moment actually applied this cycle (the PID's during a fallback): the next increment starts here."""
        # Three floats checked by hand cost a fifth of numpy's reductions, and the allocator's array read at once
        # (tolist) a fifth of a generator over its numpy scalars (8 us in flight, when it was called every frame).
        try:
            if isinstance(moment_b_n_m, np.ndarray) and moment_b_n_m.dtype == np.float64:
                m0, m1, m2 = moment_b_n_m.tolist()
            else:
                m0, m1, m2 = (float(m) for m in moment_b_n_m)
            finite = math.isfinite(m0) and math.isfinite(m1) and math.isfinite(m2)
        except (TypeError, ValueError):
            return  # not three numbers
        if finite:
            self._last_moment_n_m = np.array((m0, m1, m2))

    @property
    def prediction(self) -> tuple[np.ndarray, np.ndarray]:
        """The last accepted plan: states (N, 6) at t + Ts .. t + N Ts, and moments (N, 3) from t to t + (N-1) Ts."""
        s = self.settings
        plan_v = self._plan_solution[self._iv :].reshape(s.control_horizon, N_V)
        return self._plan_x.reshape(s.horizon, N_X).copy(), plan_v[self._held] * self._plan_inertia

    # --- the QP's values -------------------------------------------------------------------------------
    def _linearisation(self, omega: np.ndarray, inertia: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        K = np.empty((3, 3))
        _jacobian(omega, inertia, K, K)
        phi = (np.empty((3, 3)), np.empty((3, 3)), np.empty((3, 3)))
        _discretise(K, self.settings.sample_time_s, *phi)
        return phi

    @staticmethod
    def _a_source(phi: tuple[np.ndarray, np.ndarray, np.ndarray]) -> np.ndarray:
        """The sparse constraint matrix's source vector (the slots above) for a discretisation (E, F1, F2)."""
        E, F1, F2 = phi
        return np.concatenate(((1.0, -1.0), F1.ravel(), (-E).ravel(), F2.ravel(), (-F1).ravel()))

    @staticmethod
    def _flat(
        q: Quat,
        omega_b_rad_s: Sequence[float] | np.ndarray,
        x_des_ned: Vec3,
        inertia_kg_m2: tuple[float, float, float],
        moment_limit_b_n_m: tuple[float, float, float],
        moment_rate_limit_b_n_m_s: tuple[float, float, float] | None,
        disturbance_b_n_m: Sequence[float] | np.ndarray | None,
    ) -> np.ndarray | None:
        """The inputs as one flat vector (_checked_inputs's layout), or None when one is not a vector of numbers
        of its length; _prepare checks their values."""
        rate = (math.inf,) * 3 if moment_rate_limit_b_n_m_s is None else moment_rate_limit_b_n_m_s
        disturbance = (0.0, 0.0, 0.0) if disturbance_b_n_m is None else disturbance_b_n_m
        parts = (q, omega_b_rad_s, x_des_ned, inertia_kg_m2, moment_limit_b_n_m, rate, disturbance)
        try:
            if tuple(len(part) for part in parts) != (4, 3, 3, 3, 3, 3, 3):
                return None
            return np.array(
                (*q, *omega_b_rad_s, *x_des_ned, *inertia_kg_m2, *moment_limit_b_n_m, *rate, *disturbance), dtype=float
            )
        except (TypeError, ValueError):
            return None

    @staticmethod
    def _ahead_ok(ahead: np.ndarray) -> bool:
        if ahead.ndim != 2 or ahead.shape[1] != 3 or len(ahead) == 0 or not np.all(np.isfinite(ahead)):
            return False
        return bool(np.all(np.einsum("ij,ij->i", ahead, ahead) > 1e-18))

    # --- the call ------------------------------------------------------------------------------------
    def update(
        self,
        q: Quat,
        omega_b_rad_s: Sequence[float] | np.ndarray,
        x_des_ned: Vec3,
        inertia_kg_m2: tuple[float, float, float],
        moment_limit_b_n_m: tuple[float, float, float],
        moment_rate_limit_b_n_m_s: tuple[float, float, float] | None = None,
        disturbance_b_n_m: Sequence[float] | np.ndarray | None = None,
        x_des_ahead_ned: Sequence[Vec3] | np.ndarray | None = None,
    ) -> MpcOutput:
        """One solve. x_des_ahead_ned: the setpoints at t + Ts, t + 2 Ts, ... (the last held if fewer than N);
        limits may be inf (unconstrained); the disturbance is the moment the vehicle feels beyond M (body)."""
        s = self.settings
        N, Nc, ts = s.horizon, s.control_horizon, s.sample_time_s
        flat = self._flat(
            q, omega_b_rad_s, x_des_ned, inertia_kg_m2, moment_limit_b_n_m, moment_rate_limit_b_n_m_s, disturbance_b_n_m
        )
        ahead: np.ndarray = _NO_AHEAD
        if x_des_ahead_ned is not None:
            try:
                ahead = np.ascontiguousarray(x_des_ahead_ned, dtype=float)
            except (TypeError, ValueError):
                flat = None
            if flat is not None and not self._ahead_ok(ahead):
                flat = None
        work = self._work
        answer = _REFUSED
        if flat is not None:
            # Linearisation about the current rate, with the known disturbance. The Jacobian's blocks (in A, or
            # in the condensed Hessian) are rewritten, and OSQP refactorises, only when K Ts moved by more than
            # relin_tol since they were; the affine terms (c0, the disturbance, the reference) are exact at every
            # call.
            Ed, F1, F2 = self._phi
            answer = _prepare(
                flat, ahead, ts, N, Nc, s.relin_tol, self._linearised, s.condensed, self._w_stage, self._w_term,
                self._w_accel, self._w_jerk, self._held, self._P_vv, self._last_moment_n_m, self._K_used, Ed, F1, F2,
                self._G, self._R, self._Px, self._l, self._u, self._q, self._first, self._free, self._q_condensed,
                work,
            )  # fmt: skip
        if answer == _REFUSED:
            self.rejected += 1
            return MpcOutput((0.0, 0.0, 0.0), math.nan, math.nan, 0.0, 0, "rejected", False, False)
        if answer == _RELINEARISED:
            self._linearised = True
            self.relinearisations += 1
            if s.condensed:
                self._solver.update(Px=self._Px)
            else:
                self._solver.update(Ax=self._a_source(self._phi)[self._slots])
        pointing = float(work[_N_INPUTS])
        inertia = work[6:9].copy()
        first = self._first
        if s.condensed:
            self._solver.update_clamped(q=self._q_condensed, l=self._l[self._rows :], u=self._u[self._rows :])
        else:
            self._solver.update_clamped(q=self._q, l=self._l, u=self._u)
        result = self._solver.solve()
        self.solves += 1
        x = result.x
        solved = result.status_val == _SOLVED or (
            result.status_val == _SOLVED_INACCURATE and result.prim_res <= s.max_prim_res
        )
        moment = np.empty(3)
        end_error = (
            math.nan
            if x is None
            else _plan_of(x, self._iv, first, inertia, self._free, self._G, s.condensed, moment, self._trial_x)
        )
        finite = not math.isnan(end_error)
        if not (solved and result.run_time_s <= s.solve_budget_s and finite):
            self.fallbacks += 1
            # An unfinished iterate (late, out of iterations) is a good start for the next call; a non-finite or
            # infeasible one is not reused.
            if result.status_val not in _UNFINISHED or not finite:
                self._solver.warm_start(x=np.zeros(self.n_var), y=np.zeros(self.n_con))
            return MpcOutput(
                (0.0, 0.0, 0.0), pointing, math.nan, result.run_time_s, result.iterations, result.status, True, True
            )
        assert x is not None
        self._last_moment_n_m = moment
        self._plan_x, self._trial_x = self._trial_x, self._plan_x
        self._plan_solution = x  # a fresh array (OsqpSession.solve)
        self._plan_inertia = inertia  # a copy of this call's
        return MpcOutput(
            (float(moment[0]), float(moment[1]), float(moment[2])),
            pointing,
            end_error,
            result.run_time_s,
            result.iterations,
            result.status,
            False,
            True,
        )
