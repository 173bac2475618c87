"""The landing burn as one convex problem in three dimensions, solved by OSQP.

State per node, NED relative to the aim point (over the target at the end height), and the lean the stage has:
x = (p_n, p_e, p_d, v_n, v_e, v_d, a_n, a_e). Inputs: the thrust's horizontal specific force commanded u_h and
its upward one w. Along the burn

    p' = v
    v_h' = c a_h - k_h v_h + d_h        the lean's net effect (thrust less the body lift it causes), the
                                        crossflow's damping, the push the model misses
    v_d' = g - w - k_d v_d + d_d        the axial drag as a damping, linearised about the reference speed
    a_h' = (u_h - a_h) / tau            the lean lags the command (the attitude loop)

discretised exactly per step with the inputs held. Every constraint is linear:

- thrust magnitude: w_min <= w <= w_max. `w_min` is the throttle floor over the mass (a floor on the upward
  part is a floor on the magnitude), `w_max` full thrust times the cosine of the cone; both 0 while the
  engine starts.
- pointing cone: |u_h| <= tan(theta) w, an inscribed octagon; theta shrinks near the deck.
- glide slope: |p_h| <= cot(gamma) h + r0, an octagon, and h >= 0; soft, one slack per node.
- the lean's rate (the attitude loop's pace) and the throttle's.
- the end: position and velocity off the aim carry penalties on slacks, so the problem is feasible from any
  state. Vertically an exact (L1) one, met to the solver's tolerance where it can be; horizontally quadratic
  weights shared over the last seconds, as fsw/landing_planner.py (an exact horizontal aim steers hard where
  the air's share of the lean, and its sign, are least sure).

Ignition from the problem. With fuel as the cost, a stage that cannot hover burns as late as it can: it
coasts, then burns at the ceiling. `braking_curve` is that burn backwards from the aim, so the ignition is
where the falling stage meets it (searching the QP itself over the time to go, G-FOLD's line search, was
tried: ADMM is slow and degenerate at the shortest time, where the answer lies). Once lit, the time to go is
the even burn's (`even_burn`), the one the effort weight prefers, fixed at ignition and re-found only when the
plan can no longer meet the aim: the horizon shrinks as the burn goes on and is not postponed.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import osqp

from booster.jit import kernel
from fsw.qp_build import TripletPattern, lag_chain_step, landing_solver, phi, phi_integral

N_STATE = 8
N_INPUT = 3  # u_n, u_e (the lean commanded, as the thrust's horizontal specific force), w (upward)
_P, _V, _A = 0, 3, 6
_W = 2  # the upward input's offset in an input
_DIRECTIONS = np.array([(math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)) for k in range(4)])
_INSCRIBED = math.cos(math.pi / 8)  # an octagon inside the circle, not around it
_SOLVED = frozenset({int(osqp.SolverStatus.OSQP_SOLVED)})
_OUT_OF_ITERATIONS = int(osqp.SolverStatus.OSQP_MAX_ITER_REACHED)
MAX_ITER = 1500  # per solve: a bound on a bad call (warm-started solves take tens: benchmarks/bench_landing.py)
# How OSQP ends, measured on bench_landing.py's 20 plant-free descents (1,941-2,256 solves, N 25):
# - OSQP 1.x also waits for the duality gap to close; with this problem's exact (L1) penalties it closes far
#   slower than the residuals: 112 solves ran out of iterations or ended inaccurate with it, 5 without.
# - The residuals are judged on the equilibrated problem, where every row counts alike. Unscaled, the
#   kilometre of height at ignition sets the tolerance of every row (1e-3 of it is a metre of horizontal
#   slack). Scaled, to OSQP's default 1e-3, none failed and the iterations' p99 was 325 (825 unscaled at 1e-4).
CHECK_DUALGAP = False
SCALED_TERMINATION = True
EPS_REL = 1e-3
N_END = 6  # the end's position and velocity, one slack each


@dataclass(frozen=True, slots=True)
class BurnWeights:
    fuel: float  # per m/s of the thrust's velocity change (linear in w dt)
    up_effort: float  # per (m/s^2)^2 s of w: once lit, an even burn keeps margin on both sides
    up_change: float  # per (m/s^2)^2 of step-to-step change of w
    lean_effort: float  # per (m/s^2)^2 of |u_h|, per step
    lean_change: float  # per (m/s^2)^2 of step-to-step change of u_h
    end_linear: tuple[float, ...]  # per m, m/s off the aim at the end (p_n, p_e, p_d, v_n, v_e, v_d): exact if large
    end_quadratic: tuple[float, ...]  # per m^2, (m/s)^2 off the aim, the same order
    end_lean: float  # per (m/s^2)^2 of lean left at the end (shared over the settling steps)
    end_up: float  # per (m/s^2)^2 of the last step's upward force off the aim's: the law after it takes over smoothly
    glide_slack: float  # per m outside the glide cone (linear, and a hundredth of it squared)
    position: float = 0.0  # per m^2 off the target, horizontally, per node: be over it early
    settle_s: float = 0.0  # the last seconds that carry the horizontal touchdown weights
    settle_position: float = 0.0  # per m^2 off the target, shared over those nodes
    settle_velocity: float = 0.0  # per (m/s)^2 of horizontal speed, shared over those nodes
    lean_untrusted: float = 0.0  # extra lean effort, times (1 - c / trusted)^2, where the lean acts weakly or backwards
    trusted: float = 0.0  # lean effectiveness c above which the model is trusted
    regularise: float = 0.1  # per (m/s)^2 on every speed and lean, a hundredth per m^2 on positions


@dataclass(frozen=True, slots=True)
class BurnReference:
    """What the plan linearises about, per step k = 0..N-1; the end as the aim's state."""

    dt_s: float
    gravity_m_s2: float
    lean_effectiveness: np.ndarray  # c
    damping_h_per_s: np.ndarray  # k_h
    damping_d_per_s: np.ndarray  # k_d
    up_min_m_s2: np.ndarray  # w's floor (0: the engine may coast, or is starting)
    up_max_m_s2: np.ndarray  # w's ceiling (0 while starting)
    tilt_tan: np.ndarray  # tan of the tilt limit
    lean_rate_m_s3: np.ndarray
    up_rate_m_s3: np.ndarray  # the throttle's pace (inf where the engine starts: the step it lights)
    lean_lag_s: float
    glide_cot: float
    glide_floor_m: float
    end_vel_ned_m_s: np.ndarray  # the velocity aimed for at the end (the position is the origin)
    end_up_m_s2: float  # the upward specific force the law after the plan starts from


@dataclass(frozen=True, slots=True)
class BurnPlan:
    t0_s: float
    dt_s: float
    inputs: np.ndarray  # N x 3: u_n, u_e, w
    states: np.ndarray  # (N+1) x 8
    cost: float
    end_miss: float  # sum of the end's slacks (m and m/s): 0 when the aim is met
    vertical_miss: float  # the height's and the downward speed's share of it
    solve_time_s: float
    iterations: int
    status: str
    ok: bool

    @property
    def end_time_s(self) -> float:
        return self.t0_s + self.dt_s * len(self.inputs)

    def input_at(self, t_s: float) -> np.ndarray:
        """The plan's input at this time (zero-order hold), the last one past the end."""
        k = int((t_s - self.t0_s) / self.dt_s) if self.dt_s > 0.0 else 0
        return self.inputs[min(max(k, 0), len(self.inputs) - 1)]

    def velocity_at_height(self, height_m: float) -> float:
        """The plan's downward speed where its path passes this height above the aim (heights fall along it)."""
        h = -self.states[:, _P + 2]
        v = self.states[:, _V + 2]
        order = np.argsort(h)
        return float(np.interp(height_m, h[order], v[order]))


class PoweredDescentQP:
    """The QP built once for N steps; `solve` fills in this instant's values and warm-starts."""

    def __init__(self, steps: int, weights: BurnWeights, max_iter: int = MAX_ITER, eps_rel: float = EPS_REL) -> None:
        if steps < 2:
            raise ValueError(f"the powered descent needs at least 2 steps, got {steps}")
        self.steps = steps
        self.weights = weights
        n = steps
        # The kernel loaded (compiled, on a first run) now, not in the burn's first solve (in real time, a
        # missed deadline).
        zeros = np.zeros(n)
        _within_limits_kernel(np.zeros((n, N_INPUT)), np.zeros(N_INPUT), zeros, zeros, zeros, zeros, zeros, _DIRECTIONS)
        self.n_x = N_STATE * (n + 1)
        self.n_u = N_INPUT * n
        self.n_z = self.n_x + self.n_u + n + N_END  # states, inputs, one glide slack per node 1..N, the end's
        self._build(n)
        P0, A0 = self._values(neutral_reference(n))
        self._solver = landing_solver(
            self._p.csc(P0), self._a.csc(A0), max_iter, eps_rel, CHECK_DUALGAP, SCALED_TERMINATION
        )
        self.failures = 0
        self._restart = False  # the next solve starts afresh (after an infeasible or non-finite answer)
        self._last: tuple[float, float, np.ndarray] | None = None  # the last iterate worth going on from: t0, dt, z

    # --- indices ------------------------------------------------------------------------------------------
    def _x(self, k: int, i: int) -> int:
        return N_STATE * k + i

    def _u(self, k: int, i: int) -> int:
        return self.n_x + N_INPUT * k + i

    def _s(self, k: int) -> int:  # k = 1..N
        return self.n_x + self.n_u + (k - 1)

    def _e(self, i: int) -> int:
        return self.n_x + self.n_u + self.steps + i

    def _build(self, n: int) -> None:
        pr: list[int] = []
        pc: list[int] = []
        for k in range(n + 1):
            for i in range(N_STATE):  # a small regulariser everywhere (ADMM's pace), the lean left at the end
                pr.append(self._x(k, i))
                pc.append(self._x(k, i))
        for k in range(n):
            for i in range(N_INPUT):
                if k > 0:
                    pr.append(self._u(k - 1, i))
                    pc.append(self._u(k, i))
                pr.append(self._u(k, i))
                pc.append(self._u(k, i))
        for k in range(1, n + 1):
            pr.append(self._s(k))
            pc.append(self._s(k))
        for i in range(N_END):
            pr.append(self._e(i))
            pc.append(self._e(i))
        self._p = TripletPattern(pr, pc, (self.n_z, self.n_z))

        rows: list[int] = []
        cols: list[int] = []
        row = 0
        for i in range(N_STATE):  # x_0 = the estimate
            rows.append(row + i)
            cols.append(self._x(0, i))
        row += N_STATE
        self._row_dyn = row
        for k in range(n):
            for axis in range(2):  # horizontal: (p, v, a) chains, as fsw/landing_planner.py
                p_, v_, a_ = (self._x(k, off + axis) for off in (_P, _V, _A))
                u_ = self._u(k, axis)
                rows += [row + _P + axis] * 5 + [row + _V + axis] * 4 + [row + _A + axis] * 3
                cols += [p_, v_, a_, u_, self._x(k + 1, _P + axis)]
                cols += [v_, a_, u_, self._x(k + 1, _V + axis)]
                cols += [a_, u_, self._x(k + 1, _A + axis)]
            p_, v_, w_ = self._x(k, _P + 2), self._x(k, _V + 2), self._u(k, _W)
            rows += [row + _P + 2] * 4 + [row + _V + 2] * 3
            cols += [p_, v_, w_, self._x(k + 1, _P + 2), v_, w_, self._x(k + 1, _V + 2)]
            row += N_STATE
        self._row_thrust = row
        for k in range(n):
            rows.append(row)
            cols.append(self._u(k, _W))
            row += 1
        self._row_cone = row
        for k in range(n):  # |d . u_h| <= t w, as two rows per direction
            for _ in range(len(_DIRECTIONS)):
                for _ in range(2):
                    rows += [row] * 3
                    cols += [self._u(k, 0), self._u(k, 1), self._u(k, _W)]
                    row += 1
        self._row_rate = row
        for k in range(n):
            for i in range(N_INPUT):  # the lean's and the throttle's pace
                rows.append(row)
                cols.append(self._u(k, i))
                if k > 0:
                    rows.append(row)
                    cols.append(self._u(k - 1, i))
                row += 1
        self._row_glide = row
        for k in range(1, n + 1):  # +-d . p_h + cot p_d - s <= r0, and p_d - s <= 0 (not below the aim)
            for _ in range(len(_DIRECTIONS)):
                for _ in range(2):
                    rows += [row] * 4
                    cols += [self._x(k, _P), self._x(k, _P + 1), self._x(k, _P + 2), self._s(k)]
                    row += 1
            rows += [row] * 2
            cols += [self._x(k, _P + 2), self._s(k)]
            row += 1
        self._row_slack = row
        for k in range(1, n + 1):
            rows.append(row)
            cols.append(self._s(k))
            row += 1
        self._row_end = row
        for i in range(N_END):  # x_i - e_i <= aim, x_i + e_i >= aim
            state = self._x(n, _P + i)  # position then velocity: offsets 0..5
            for _ in range(2):
                rows += [row, row]
                cols += [state, self._e(i)]
                row += 1
        self._row_end_slack = row
        for i in range(N_END):
            rows.append(row)
            cols.append(self._e(i))
            row += 1
        self._n_rows = row
        self._a = TripletPattern(rows, cols, (row, self.n_z))

    def _values(self, ref: BurnReference) -> tuple[np.ndarray, np.ndarray]:
        """P's and A's values in their patterns' triplet order (see `_build`), assembled per block as arrays."""
        n, w, dt = self.steps, self.weights, ref.dt_s
        reg = 2.0 * w.regularise
        # The last settle_s seconds carry the horizontal touchdown weights, shared out (settled, not arriving:
        # as fsw/landing_planner.py); before them a light weight on being off the target.
        settle_from = n - max(1, math.ceil(w.settle_s / dt)) if dt > 0.0 else n - 1
        share = 1.0 / (n - settle_from)
        settling = np.arange(n + 1) > settle_from
        wp = np.where(settling, share * w.settle_position, w.position)
        if not settling[0]:
            wp[0] = 0.0  # the first node is the estimate
        wv = np.where(settling, share * w.settle_velocity, 0.0)
        wa = np.where(settling, share * w.end_lean, 0.0)
        p_h, v_h, a_h = 2.0 * wp + reg * 1e-2, 2.0 * wv + reg, 2.0 * wa + reg
        nodes = np.column_stack((p_h, p_h, np.full(n + 1, reg * 1e-2), v_h, v_h, np.full(n + 1, reg), a_h, a_h))
        change = np.array([w.lean_change, w.lean_change, w.up_change])
        lean = w.lean_effort * np.array([self._untrusted(float(c)) for c in ref.lean_effectiveness])  # per step
        effort = np.column_stack((lean, lean, np.full(n, w.up_effort * dt)))
        # Each input sits in two change terms (the first with the last command), the final one in one.
        terms = np.where(np.arange(n) < n - 1, 2.0, 1.0)[:, None]
        diagonal = effort + change * terms
        diagonal[n - 1, _W] += w.end_up
        inputs = np.empty((n, 2 * N_INPUT))  # per step: (-2 change, 2 diagonal) per input, the first step no change
        inputs[:, 0::2] = -2.0 * change
        inputs[:, 1::2] = 2.0 * diagonal
        pv = np.concatenate(
            (
                nodes.ravel(),
                inputs[0, 1::2],
                inputs[1:].ravel(),
                np.full(n, 2.0 * w.glide_slack * 1e-2),
                2.0 * np.asarray(w.end_quadratic, dtype=float),
            )
        )

        dynamics = np.empty((n, 31))
        self._drive = np.empty((n, 4))  # per step: the horizontal disturbance's gains on (p, v) and the vertical's
        for k in range(n):
            ad, bd = lag_chain_step(float(ref.lean_effectiveness[k]), float(ref.damping_h_per_s[k]), ref.lean_lag_s, dt)
            # One horizontal axis's rows p, v, a: (A's row, B's input column, -1 on the next state), both axes alike.
            axis = np.concatenate(
                (ad[0], bd[0, :1], [-1.0], ad[1, 1:], bd[1, :1], [-1.0], ad[2, 2:], bd[2, :1], [-1.0])
            )
            kd = max(float(ref.damping_d_per_s[k]), 0.0)
            e_d, f_v, f_p = math.exp(-kd * dt), phi(kd, dt), phi_integral(kd, dt)
            dynamics[k, :12] = dynamics[k, 12:24] = axis
            dynamics[k, 24:] = (1.0, f_v, -f_p, -1.0, e_d, -f_v, -1.0)
            self._drive[k] = (bd[0, 1], bd[1, 1], f_p, f_v)
        t = np.asarray(ref.tilt_tan, dtype=float) * _INSCRIBED
        cone = np.empty((n, len(_DIRECTIONS), 6))  # d . u_h - t w <= 0 and d . u_h + t w >= 0
        cone[:, :, 0] = cone[:, :, 3] = _DIRECTIONS[:, 0]
        cone[:, :, 1] = cone[:, :, 4] = _DIRECTIONS[:, 1]
        cone[:, :, 2] = -t[:, None]
        cone[:, :, 5] = t[:, None]
        glide = np.empty((len(_DIRECTIONS), 8))
        glide[:, 0:2], glide[:, 4:6] = _DIRECTIONS, -_DIRECTIONS
        glide[:, 2] = glide[:, 6] = ref.glide_cot
        glide[:, 3] = glide[:, 7] = -1.0
        glide_node = np.concatenate((glide.ravel(), [1.0, -1.0]))
        av = np.concatenate(
            (
                np.ones(N_STATE),
                dynamics.ravel(),
                np.ones(n),
                cone.ravel(),
                np.ones(N_INPUT),
                np.tile([1.0, -1.0], N_INPUT * (n - 1)),
                np.tile(glide_node, n),
                np.ones(n),
                np.tile([1.0, -1.0, 1.0, 1.0], N_END),
                np.ones(N_END),
            )
        )
        return pv, av

    def _untrusted(self, c: float) -> float:
        """Where the air's share of the lean is large its model is least sure, and its sign may be wrong: the
        plan steers where thrust wins (as fsw/landing_planner.py)."""
        w = self.weights
        shortfall = max(0.0, 1.0 - c / w.trusted) if w.trusted > 0.0 else 0.0
        return 1.0 + w.lean_untrusted * shortfall * shortfall

    def _bounds(
        self, ref: BurnReference, x0: np.ndarray, u_prev: np.ndarray, disturbance: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rows' lower and upper bounds, in `_build`'s order, assembled per block as arrays."""
        n, dt = self.steps, ref.dt_s
        drive = self._drive
        d = np.asarray(disturbance, dtype=float)
        e = np.empty((n, N_STATE))  # each step's known drive: the push the model misses, gravity
        e[:, _P : _P + 2] = drive[:, 0:1] * d[:, :2]
        e[:, _V : _V + 2] = drive[:, 1:2] * d[:, :2]
        down = ref.gravity_m_s2 + d[:, 2]
        e[:, _P + 2] = drive[:, 2] * down
        e[:, _V + 2] = drive[:, 3] * down
        e[:, _A : _A + 2] = 0.0
        steps = np.empty((n, N_INPUT))
        steps[:, 0] = steps[:, 1] = np.asarray(ref.lean_rate_m_s3, dtype=float) * dt
        steps[:, 2] = np.asarray(ref.up_rate_m_s3, dtype=float) * dt
        centre = np.zeros((n, N_INPUT))
        centre[0] = u_prev[:N_INPUT]
        n_glide = 2 * len(_DIRECTIONS) + 1
        cone_lo = np.tile([-np.inf, 0.0], n * len(_DIRECTIONS))
        cone_hi = np.tile([0.0, np.inf], n * len(_DIRECTIONS))
        glide_hi = np.tile(np.append(np.full(n_glide - 1, ref.glide_floor_m), 0.0), n)
        aim = np.concatenate((np.zeros(3), np.asarray(ref.end_vel_ned_m_s, dtype=float)))
        end_lo = np.column_stack((np.full(N_END, -np.inf), aim)).ravel()
        end_hi = np.column_stack((aim, np.full(N_END, np.inf))).ravel()
        lo = np.concatenate(
            (
                x0,
                -e.ravel(),
                np.asarray(ref.up_min_m_s2, dtype=float),
                cone_lo,
                (centre - steps).ravel(),
                np.full(n * n_glide, -np.inf),
                np.zeros(n),
                end_lo,
                np.zeros(N_END),
            )
        )
        hi = np.concatenate(
            (
                x0,
                -e.ravel(),
                np.asarray(ref.up_max_m_s2, dtype=float),
                cone_hi,
                (centre + steps).ravel(),
                glide_hi,
                np.full(n, np.inf),
                end_hi,
                np.full(N_END, np.inf),
            )
        )
        return lo, hi

    def _shifted_start(self, t_s: float, dt_s: float) -> np.ndarray | None:
        """The last solution moved onto this solve's nodes: each solve starts a tenth of a second later over a
        horizon that has shrunk, so node k of the last plan is not node k of this one. States and slacks are
        interpolated at the new node times, inputs at the new steps' middles (held past either end); the end's
        slacks are kept. The duals OSQP holds are kept as they are."""
        if self._last is None:
            return None
        t_old, dt_old, z_old = self._last
        n = self.steps
        nodes_old = t_old + dt_old * np.arange(n + 1)
        nodes_new = t_s + dt_s * np.arange(n + 1)
        z = z_old.copy()
        z[: self.n_x] = _interp_rows(nodes_new, nodes_old, z_old[: self.n_x].reshape(n + 1, N_STATE)).ravel()
        u0, s0 = self.n_x, self.n_x + self.n_u
        mids_old, mids_new = nodes_old[:-1] + 0.5 * dt_old, nodes_new[:-1] + 0.5 * dt_s
        z[u0:s0] = _interp_rows(mids_new, mids_old, z_old[u0:s0].reshape(n, N_INPUT)).ravel()
        z[s0 : s0 + n] = np.interp(nodes_new[1:], nodes_old[1:], z_old[s0 : s0 + n])
        return z

    def solve(
        self,
        t_s: float,
        pos_rel_ned_m: np.ndarray,
        vel_ned_m_s: np.ndarray,
        lean_m_s2: np.ndarray,
        u_prev: np.ndarray,
        ref: BurnReference,
        disturbance_m_s2: np.ndarray | None = None,
        guess: tuple[np.ndarray, np.ndarray] | None = None,
    ) -> BurnPlan:
        """From the state relative to the aim point, the lean the stage has (horizontal specific force) and the
        input commanded last (u_n, u_e, w). The push the model misses: N x 3, or none. `guess` ((N+1) x 8 states,
        N x 3 inputs) starts the solver afresh, as after a failure: ADMM from a failed iterate rarely recovers."""
        n = self.steps
        x0 = np.array([*pos_rel_ned_m[:3], *vel_ned_m_s[:3], *lean_m_s2[:2]], dtype=float)
        d = np.zeros((n, 3)) if disturbance_m_s2 is None else np.broadcast_to(disturbance_m_s2, (n, 3))
        finite = all(np.all(np.isfinite(v)) for v in (x0, u_prev, d, ref.up_max_m_s2, ref.tilt_tan))
        if not finite or not (ref.dt_s > 0.0 and math.isfinite(ref.dt_s)):
            self.failures += 1
            return _held(t_s, ref.dt_s, n, u_prev, "non-finite input")
        # The last lean may lie outside this instant's cone (it shrinks, or the engine is still starting): the
        # rate limit starts from inside it, or the problem would be infeasible.
        u_prev = np.asarray(u_prev, dtype=float).copy()
        reach0 = float(ref.tilt_tan[0]) * _INSCRIBED * float(ref.up_max_m_s2[0])
        size = float(np.max(np.abs(_DIRECTIONS @ u_prev[:2])))
        if size > reach0:
            u_prev[:2] *= reach0 / size
        P, A = self._values(ref)
        lo, hi = self._bounds(ref, x0, u_prev, d)
        w = self.weights
        q = np.zeros(self.n_z)
        for i in range(N_INPUT):
            change = w.up_change if i == _W else w.lean_change
            q[self._u(0, i)] = -2.0 * change * float(u_prev[i])
        for k in range(n):
            q[self._u(k, _W)] = w.fuel * ref.dt_s
        q[self._u(n - 1, _W)] -= 2.0 * w.end_up * ref.end_up_m_s2
        for k in range(1, n + 1):
            q[self._s(k)] = w.glide_slack
        for i in range(N_END):
            q[self._e(i)] = float(w.end_linear[i])
        self._solver.update(Px=self._p.data(P), Ax=self._a.data(A), q=q, l=lo, u=hi)
        if guess is not None or self._restart:
            z0 = np.zeros(self.n_z)
            if guess is not None:
                z0[: self.n_x] = np.asarray(guess[0], dtype=float).ravel()
                z0[self.n_x : self.n_x + self.n_u] = np.asarray(guess[1], dtype=float).ravel()
            self._solver.warm_start(x=z0, y=np.zeros(self._n_rows))
        else:
            shifted = self._shifted_start(t_s, ref.dt_s)
            if shifted is not None:
                self._solver.warm_start(x=shifted)
        result = self._solver.solve()
        failed = result.status_val not in _SOLVED or result.x is None or not np.all(np.isfinite(result.x))
        # Out of iterations, the iterate is kept: the next solve, a frame or a tenth of a second on, goes on from
        # it, so each call is bounded and a hard start converges over a few. Anything else starts afresh.
        self._restart = failed and result.status_val != _OUT_OF_ITERATIONS
        if self._restart:
            self._last = None
        elif result.x is not None:
            self._last = (t_s, ref.dt_s, np.asarray(result.x, dtype=float))
        if failed:
            self.failures += 1
            return _held(t_s, ref.dt_s, n, u_prev, result.status)
        z = np.asarray(result.x, dtype=float)
        states = z[: self.n_x].reshape(n + 1, N_STATE)
        inputs = _within_limits(z[self.n_x : self.n_x + self.n_u].reshape(n, N_INPUT), np.asarray(u_prev), ref)
        return BurnPlan(
            t0_s=t_s,
            dt_s=ref.dt_s,
            inputs=inputs,
            states=states.copy(),
            cost=result.obj_val,
            end_miss=float(np.sum(z[self._e(0) : self._e(0) + N_END])),
            vertical_miss=float(z[self._e(2)] + z[self._e(5)]),
            solve_time_s=result.run_time_s,
            iterations=result.iterations,
            status=result.status,
            ok=True,
        )


def _interp_rows(t_new: np.ndarray, t_old: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Each column of `values` (one row per time in t_old) at the times t_new, held past either end."""
    out = np.empty((len(t_new), values.shape[1]))
    for j in range(values.shape[1]):
        out[:, j] = np.interp(t_new, t_old, values[:, j])
    return out


def _within_limits(inputs: np.ndarray, u_prev: np.ndarray, ref: BurnReference) -> np.ndarray:
    """ADMM meets the constraints to its tolerance only: the inputs flown are put exactly inside the thrust
    bounds, the lean's rate and the cone (a few mm/s^2 at most)."""
    as_floats = lambda v: np.asarray(v, dtype=float)  # noqa: E731
    out = np.array(inputs, dtype=float, order="C")  # a new copy, clipped in place
    _within_limits_kernel(
        out,
        as_floats(u_prev),
        as_floats(ref.up_rate_m_s3) * ref.dt_s,
        as_floats(ref.up_min_m_s2),
        as_floats(ref.up_max_m_s2),
        as_floats(ref.tilt_tan) * _INSCRIBED,
        as_floats(ref.lean_rate_m_s3) * ref.dt_s,
        _DIRECTIONS,
    )
    return out


@kernel(signature="void(f8[:, ::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[::1], f8[:, ::1])")
def _within_limits_kernel(
    out: np.ndarray,
    u_prev: np.ndarray,
    up_step: np.ndarray,
    up_min: np.ndarray,
    up_max: np.ndarray,
    reach_per_up: np.ndarray,
    lean_step: np.ndarray,
    directions: np.ndarray,
) -> None:
    """Step by step along the plan (each limit is on the change from the step before, as flown): the upward
    force within its rate and bounds, then the lean from the last one towards the rate-clipped plan's, as far
    as the cone (an octagon, `directions` its half-set of normals) allows. In place on `out`."""
    last_n, last_e, last_up = u_prev[0], u_prev[1], u_prev[2]
    for k in range(out.shape[0]):
        w = min(max(out[k, 2], last_up - up_step[k]), last_up + up_step[k])
        w = min(max(w, up_min[k]), up_max[k])
        last_up = w
        reach = reach_per_up[k] * w
        size = 0.0
        for j in range(directions.shape[0]):
            size = max(size, abs(directions[j, 0] * last_n + directions[j, 1] * last_e))
        start_n, start_e = last_n, last_e
        if size > reach and size > 0.0:  # the cone shrank below the last lean (a tolerance's worth, as solved)
            start_n, start_e = start_n * (reach / size), start_e * (reach / size)
        step = lean_step[k]
        move_n = min(max(out[k, 0], last_n - step), last_n + step) - start_n
        move_e = min(max(out[k, 1], last_e - step), last_e + step) - start_e
        share = 1.0
        for j in range(directions.shape[0]):
            a = directions[j, 0] * start_n + directions[j, 1] * start_e
            b = directions[j, 0] * move_n + directions[j, 1] * move_e
            if b != 0.0 and abs(a + b) > reach:
                share = min(share, max(0.0, ((reach if b > 0.0 else -reach) - a) / b))
        last_n, last_e = start_n + share * move_n, start_e + share * move_e
        out[k, 0], out[k, 1], out[k, 2] = last_n, last_e, w


def _held(t_s: float, dt_s: float, n: int, u_prev: np.ndarray, status: str) -> BurnPlan:
    """No plan: hold the input in force (the caller falls back on its feedback law)."""
    held = np.tile(np.nan_to_num(np.asarray(u_prev, dtype=float)), (n, 1))
    nan = np.full((n + 1, N_STATE), np.nan)
    return BurnPlan(t_s, dt_s if dt_s > 0.0 else 1.0, held, nan, math.inf, math.inf, math.inf, 0.0, 0, status, False)


def neutral_reference(n: int, dt_s: float = 1.0) -> BurnReference:
    """Any well-formed values: the factorisation's pattern is what setup needs."""
    return BurnReference(
        dt_s=dt_s,
        gravity_m_s2=9.8,
        lean_effectiveness=np.ones(n),
        damping_h_per_s=np.full(n, 0.05),
        damping_d_per_s=np.full(n, 0.05),
        up_min_m_s2=np.zeros(n),
        up_max_m_s2=np.full(n, 25.0),
        tilt_tan=np.full(n, 0.25),
        lean_rate_m_s3=np.full(n, 2.0),
        up_rate_m_s3=np.full(n, 10.0),
        lean_lag_s=0.5,
        glide_cot=0.5,
        glide_floor_m=3.0,
        end_vel_ned_m_s=np.zeros(3),
        end_up_m_s2=9.8,
    )


@dataclass(frozen=True, slots=True)
class BrakingCurve:
    """The problem's ceiling burn backwards from the aim: the downward speed at each height above it from which
    the ceiling stops the stage on the aim, and the time it takes. Heights ascend from 0 (the aim)."""

    height_m: np.ndarray
    speed_m_s: np.ndarray
    time_to_aim_s: np.ndarray

    def speed_at(self, height_m: float) -> float:
        """Between the bands the energy is interpolated (linear in height where drag is slight)."""
        return math.sqrt(float(np.interp(height_m, self.height_m, self.speed_m_s**2)))

    def time_at(self, height_m: float) -> float:
        return float(np.interp(height_m, self.height_m, self.time_to_aim_s))


def braking_curve(
    aim_speed_m_s: float,
    top_m: float,
    up_m_s2: float,
    gravity_m_s2: float,
    drag_per_m: Callable[[float], float],
    bands: int = 64,
) -> BrakingCurve:
    """Burning at the ceiling `up_m_s2` (the upward specific force) with the axial drag `drag_per_m(h) v^2`,
    the energy per unit mass E = v^2 / 2 obeys dE/dx = g - w - 2 k E per metre descended: linear in E, so
    each band, its drag taken at the band's middle, is exact. Integrated upwards from the aim. The fuel-
    optimal burn of a stage that cannot hover is this one (coast, then the ceiling), so a falling stage must
    light when its speed reaches the curve at the height where its engine will have lit: that is the problem's
    ignition, not a height or a deceleration chosen by hand."""
    if not up_m_s2 > gravity_m_s2:
        raise ValueError(f"the ceiling ({up_m_s2:.2f} m/s^2) must exceed gravity ({gravity_m_s2:.2f}) to stop")
    heights = np.linspace(0.0, max(top_m, 1.0), bands + 1)
    energy = np.empty(bands + 1)
    times = np.empty(bands + 1)
    energy[0], times[0] = 0.5 * aim_speed_m_s * aim_speed_m_s, 0.0
    net = up_m_s2 - gravity_m_s2
    for i in range(bands):
        span = float(heights[i + 1] - heights[i])
        k = drag_per_m(0.5 * float(heights[i] + heights[i + 1]))
        if k * span > 1e-9:
            steady = -net / (2.0 * k)  # E the band would settle to (negative: the ceiling always brakes)
            energy[i + 1] = steady + (energy[i] - steady) * math.exp(2.0 * k * span)
        else:
            energy[i + 1] = energy[i] + net * span
        v0, v1 = math.sqrt(2.0 * energy[i]), math.sqrt(2.0 * energy[i + 1])
        times[i + 1] = times[i] + 2.0 * span / max(v0 + v1, 1e-6)
    return BrakingCurve(heights, np.sqrt(2.0 * energy), times)


@dataclass(frozen=True, slots=True)
class EvenBurn:
    up_m_s2: float  # the constant upward specific force that stops on the aim (clipped to the bounds)
    time_s: float  # how long that burn takes
    within_bounds: bool


def even_burn(
    height_m: float,
    v_down_m_s: float,
    aim_speed_m_s: float,
    gravity_m_s2: float,
    drag_per_m: Callable[[float], float],
    up_bounds_m_s2: tuple[float, float],
    bands: int = 32,
    candidates: int = 24,
) -> EvenBurn:
    """The constant thrust that takes the stage from this height and downward speed to the aim's speed at the
    aim, and the time it takes: the burn the vertical channel's effort weight prefers, and so the time to go
    the 3-D problem is posed over. Its energy in height, as `braking_curve`, for many thrusts at once; the
    bracket found is searched once more, finer, and the time taken at the thrust found."""
    edges = np.linspace(max(height_m, 0.0), 0.0, bands + 1)
    spans = edges[:-1] - edges[1:]
    drag = np.array([drag_per_m(0.5 * float(edges[i] + edges[i + 1])) for i in range(bands)])
    e0 = 0.5 * max(v_down_m_s, 0.0) ** 2
    e_aim = 0.5 * aim_speed_m_s * aim_speed_m_s

    def fly(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Energy over the aim's at the aim, per thrust, and the time. The energy is carried through zero (a
        smooth, falling function of the thrust to find the root of); the time is only meaningful where it
        stays positive."""
        energy = np.full(len(w), e0)
        time = np.zeros(len(w))
        for span, k in zip(spans, drag, strict=True):
            drive = gravity_m_s2 - w
            if k * span > 1e-9:
                steady = drive / (2.0 * k)
                after = steady + (energy - steady) * math.exp(-2.0 * k * span)
            else:
                after = energy + drive * span
            time += 2.0 * span / (np.sqrt(2.0 * np.maximum(energy, 0.0)) + np.sqrt(2.0 * np.maximum(after, 0.0)) + 1e-9)
            energy = after
        return energy - e_aim, time

    low, high = up_bounds_m_s2
    # Out of the bounds the time is the mean speed's (the burn at the bound does not end on the aim).
    mean_speed_time = 2.0 * max(height_m, 0.0) / max(v_down_m_s + aim_speed_m_s, 1e-3)
    for _ in range(2):
        w = np.linspace(low, high, candidates)
        left, time = fly(w)  # falls as the thrust grows
        if left[0] <= 0.0:  # even the floor stops it early
            return EvenBurn(float(w[0]), mean_speed_time, False)
        if left[-1] > 0.0:  # even the ceiling arrives too fast
            return EvenBurn(float(w[-1]), mean_speed_time, False)
        j = int(np.argmax(left <= 0.0))
        low, high = float(w[j - 1]), float(w[j])
    share = float(left[j - 1] / (left[j - 1] - left[j]))
    up = low + share * (high - low)
    _, time = fly(np.array([up]))
    return EvenBurn(up, float(time[0]), True)
