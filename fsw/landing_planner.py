"""The landing burn's horizontal plan: a convex QP solved by OSQP over the time left to touchdown.

The vertical channel follows the guidance's speed-against-height profile; along it the time to go, the
thrust's vertical share, the dynamic pressure and the mass are known in advance, and the horizontal motion is
linear in the thrust's horizontal specific force `a` (per axis, NED north and east, relative to the target):

    p' = v,   v' = c(t) a - k(t) v + d,   a' = (a_cmd - a) / tau

- `c` is the net effect of leaning: the thrust's horizontal share minus the body's aerodynamic force across the
  flow that the lean itself causes. High in the burn the air wins (`c < 0`: leaning east pushes the stage west),
  near the deck thrust does; a plan over the whole burn uses both, where a feedback law has to guess the sign.
- `k` is the crossflow's damping of horizontal speed, `d` what the accelerometers say the model misses (wind).
- `tau` is the lag of the lean the stage has behind the lean commanded (the attitude loop's time constant):
  planning with it is what keeps the last seconds from overshooting.

Each step is discretised exactly (the chain's closed form, the command and `d` held over the step).

Shrinking horizon: the horizon always ends at touchdown (N steps of t_go / N), so the plan is re-solved as the
burn goes on without postponing the landing. Constraints: the lean inside a polygon (the tilt limit, shrinking
near the deck), its rate of change (the attitude loop's pace), and a glide-slope cone over the target (soft:
a slack keeps the problem feasible from any state). Terminal position and speed are weighted heavily rather
than imposed, for the same reason. The sparsity pattern is fixed: each solve only updates values and warm
starts.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import osqp

from fsw.qp_build import TripletPattern, lag_chain_terms, landing_solver

N_STATE = 6  # p_n, p_e, v_n, v_e, a_n, a_e (a: the lean's horizontal specific force the stage has)
N_INPUT = 2  # the lean commanded, north and east
_P, _V, _A = 0, 2, 4  # offsets of the position, speed and lean pairs in a state
PLAN_MIN_TIME_TO_GO_S = 1.0  # below this a plan is not re-solved (its steps would shrink to nothing)
POLYGON_SIDES = 8  # four directions, both signs: inscribed in the circle of the tilt limit
_DIRECTIONS = np.array([(math.cos(k * math.pi / 4), math.sin(k * math.pi / 4)) for k in range(4)])
_INSCRIBED = math.cos(math.pi / POLYGON_SIDES)  # the octagon inside the circle, not around it
_DIRECTION_PAIRS = tuple((float(d[0]), float(d[1])) for d in _DIRECTIONS)
_DYN_VALUES = 12  # A's entries of one axis's dynamics rows in a step: p (5), v (4), a (3)
# Only a solved plan is flown: an inaccurate one may be far from its own limits; the feedback law stands in.
_SOLVED = frozenset({int(osqp.SolverStatus.OSQP_SOLVED)})


@dataclass(frozen=True, slots=True)
class PlannerWeights:
    accel: float  # per step, on |a|^2 (m/s^2)^2: effort
    untrusted: float  # extra effort weight, times (1 - c / trusted)^2, where the lean acts weakly or backwards
    trusted: float  # lean effectiveness c above which the model is trusted (thrust clearly wins over the air)
    accel_change: float  # per step, on |a_k - a_k-1|^2: smoothness for the attitude loop
    position: float  # per step, on |p|^2: be over the target early
    terminal_position: float  # on |p_N|^2
    terminal_velocity: float  # on |v_N|^2
    terminal_lean: float  # on the lean at the end, |a_N - a_hold|^2: the lean that holds the stage there
    settle_s: float  # the last seconds before touchdown are weighted as touchdown itself: settled, not arriving
    glide_slack: float  # per metre outside the glide cone (linear) and its square


@dataclass(frozen=True, slots=True)
class DescentReference:
    """The vertical plan the horizontal one rides on, step k = 0..N-1 (heights at k = 0..N)."""

    dt_s: float
    height_m: np.ndarray  # feet above the deck, N+1
    lean_effectiveness: np.ndarray  # c, N
    damping_per_s: np.ndarray  # k, N
    lean_max_m_s2: np.ndarray  # largest |a| (tilt limit times the thrust's vertical specific force), N
    lean_rate_m_s3: np.ndarray  # largest |da/dt|, N
    lean_lag_s: float  # tau
    glide_cot: float  # horizontal distance allowed per metre of height
    glide_floor_m: float  # the cone's radius at the deck


@dataclass(frozen=True, slots=True)
class DescentNodes:
    """The vertical plan at the middle of each of a plan's steps: where the stage is, how fast it falls, and
    its mass (for the push the wind gives it there)."""

    alt_m: np.ndarray
    descent_m_s: np.ndarray
    mass_kg: np.ndarray


@dataclass(frozen=True, slots=True)
class LateralPlan:
    t0_s: float
    dt_s: float
    accel_m_s2: np.ndarray  # N x 2, the thrust's horizontal specific force commanded
    pos_m: np.ndarray  # (N+1) x 2, relative to the target
    vel_m_s: np.ndarray  # (N+1) x 2
    solve_time_s: float
    iterations: int
    status: str
    ok: bool

    def accel_at(self, t_s: float) -> np.ndarray:
        """The plan's input at this time (zero-order hold), the last one past the end."""
        k = int((t_s - self.t0_s) / self.dt_s) if self.dt_s > 0.0 else 0
        return self.accel_m_s2[min(max(k, 0), len(self.accel_m_s2) - 1)]


class LateralPlanner:
    """Builds the QP once for N steps; `solve` fills in the values of this instant and warm-starts."""

    def __init__(self, steps: int, weights: PlannerWeights, max_iter: int = 4000) -> None:
        if steps < 2:
            raise ValueError(f"the landing plan needs at least 2 steps, got {steps}")
        self.steps = steps
        self.weights = weights
        n = steps
        self.n_x = N_STATE * (n + 1)
        self.n_u = N_INPUT * n
        self.n_s = n  # one glide slack per step k = 1..N
        self.n_z = self.n_x + self.n_u + self.n_s
        self._build(n)
        P0, A0 = self._values_for(_neutral_reference(n))
        self._solver = landing_solver(self._p_pattern.csc(P0), self._a_pattern.csc(A0), max_iter)
        self.failures = 0

    # --- indices ----------------------------------------------------------------------------------------
    def _x(self, k: int, i: int) -> int:
        return N_STATE * k + i

    def _u(self, k: int, i: int) -> int:
        return self.n_x + N_INPUT * k + i

    def _s(self, k: int) -> int:  # k = 1..N
        return self.n_x + self.n_u + (k - 1)

    def _build(self, n: int) -> None:
        # Cost: diagonal on states, slack, and a tridiagonal (per axis) on the inputs: effort plus changes.
        p_rows: list[int] = []
        p_cols: list[int] = []
        for k in range(n + 1):
            for i in range(N_STATE):
                p_rows.append(self._x(k, i))
                p_cols.append(self._x(k, i))
        for k in range(n):
            for i in range(N_INPUT):
                if k > 0:  # upper triangle: (k-1, k)
                    p_rows.append(self._u(k - 1, i))
                    p_cols.append(self._u(k, i))
                p_rows.append(self._u(k, i))
                p_cols.append(self._u(k, i))
        for k in range(1, n + 1):
            p_rows.append(self._s(k))
            p_cols.append(self._s(k))
        self._p_pattern = TripletPattern(p_rows, p_cols, (self.n_z, self.n_z))

        rows: list[int] = []
        cols: list[int] = []
        row = 0
        self._row_init = row
        for i in range(N_STATE):  # x_0 = the estimate
            rows.append(row + i)
            cols.append(self._x(0, i))
        row += N_STATE
        self._row_dyn = row
        for k in range(n):  # x_k+1 = Ad x_k + Bd u_k + e_k, per axis; Ad is upper triangular (p <- v <- a)
            for axis in range(2):
                p_, v_, a_ = (self._x(k, off + axis) for off in (_P, _V, _A))
                pr, vr, ar = row + _P + axis, row + _V + axis, row + _A + axis
                rows += [pr] * 5 + [vr] * 4 + [ar] * 3
                cols += [p_, v_, a_, self._u(k, axis), self._x(k + 1, _P + axis)]
                cols += [v_, a_, self._u(k, axis), self._x(k + 1, _V + axis)]
                cols += [a_, self._u(k, axis), self._x(k + 1, _A + axis)]
            row += N_STATE
        self._row_lean = row
        for k in range(n):  # the lean polygon
            for _ in range(len(_DIRECTIONS)):
                rows += [row, row]
                cols += [self._u(k, 0), self._u(k, 1)]
                row += 1
        self._row_rate = row
        for k in range(n):  # the lean's rate (k = 0 against the command in force)
            for i in range(N_INPUT):
                rows.append(row)
                cols.append(self._u(k, i))
                if k > 0:
                    rows.append(row)
                    cols.append(self._u(k - 1, i))
                row += 1
        self._row_glide = row
        for k in range(1, n + 1):  # |dir . p_k| - s_k <= cone radius, as two one-sided rows per direction
            for _ in range(len(_DIRECTIONS)):
                for _ in range(2):  # dir . p - s <= r, then dir . p + s >= -r
                    rows += [row, row, row]
                    cols += [self._x(k, _P), self._x(k, _P + 1), self._s(k)]
                    row += 1
        self._row_slack = row
        for k in range(1, n + 1):
            rows.append(row)
            cols.append(self._s(k))
            row += 1
        self._n_rows = row
        self._a_pattern = TripletPattern(rows, cols, (row, self.n_z))
        self._a_template = self._constant_a_values(n)

    def _constant_a_values(self, n: int) -> np.ndarray:
        """A's values in `_build`'s order, the dynamics' left at zero: all but those are the same every solve."""
        av: list[float] = [1.0] * N_STATE
        av += [0.0] * (_DYN_VALUES * 2 * n)
        for _ in range(n):
            for d in _DIRECTIONS:
                av += [float(d[0]), float(d[1])]
        for k in range(n):
            for _ in range(N_INPUT):
                av.append(1.0)
                if k > 0:
                    av.append(-1.0)
        for _ in range(1, n + 1):
            for d in _DIRECTIONS:
                av += [float(d[0]), float(d[1]), -1.0]  # dir . p - s <= r
                av += [float(d[0]), float(d[1]), 1.0]  # dir . p + s >= -r
        av += [1.0] * n
        return np.asarray(av)

    def _values_for(self, ref: DescentReference) -> tuple[np.ndarray, np.ndarray]:
        """P (upper triangle) and A values in `_build`'s order. Whole arrays, not lists grown a value at a
        time (half a millisecond of each 10 Hz solve): the same products, so the same values to the bit."""
        n, w, dt = self.steps, self.weights, ref.dt_s
        # P, as OSQP's 1/2 z'Pz: twice the weights. States: (p, p, v, v, a, a) per step.
        settle_from, share = self._settled(dt)
        settled = np.arange(n + 1) > settle_from
        wp = np.where(settled, share * w.terminal_position, w.position)
        if settle_from >= 0:
            wp[0] = 0.0  # the first state is the estimate: no position weight, unless all of it is settled
        wv = np.where(settled, share * w.terminal_velocity, 0.0)
        wa = np.where(settled, share * w.terminal_lean, 0.0)
        states = np.repeat(np.stack((2.0 * wp, 2.0 * wv, 2.0 * wa), axis=1), 2, axis=1)
        # Inputs: per step and axis the change term with the one before (from k = 1), then the diagonal: effort
        # plus the two change terms it sits in (the last input in one).
        c = np.asarray(ref.lean_effectiveness, dtype=float)
        if w.trusted > 0.0:
            shortfall = np.maximum(0.0, 1.0 - c / w.trusted)
            effort = w.accel * (1.0 + w.untrusted * shortfall * shortfall)
        else:
            effort = np.full(n, w.accel * (1.0 + w.untrusted * 0.0 * 0.0))
        changes = np.full(n, 2.0)
        changes[-1] = 1.0
        diagonal = 2.0 * (effort + w.accel_change * changes)
        later = np.empty((n - 1, 2 * N_INPUT))
        later[:, 0::2] = -2.0 * w.accel_change
        later[:, 1::2] = diagonal[1:, None]
        first = np.full(N_INPUT, diagonal[0])
        pv = np.concatenate((states.ravel(), first, later.ravel(), np.full(n, 2.0 * w.glide_slack * 1e-2)))
        # A: the dynamics' entries per step (both axes alike) into the constant rest.
        dynamics = np.empty((n, _DYN_VALUES))
        self._disturbance_gain = np.empty((n, 3))
        damping = np.asarray(ref.damping_per_s, dtype=float).tolist()
        for k, (c_k, k_k) in enumerate(zip(c.tolist(), damping, strict=True)):
            t = lag_chain_terms(c_k, k_k, ref.lean_lag_s, dt)
            self._disturbance_gain[k] = (t.big_phi_k, t.phi_k, 0.0)  # Bd's disturbance column
            # Per axis, the p, v and a rows: Ad's upper triangle, Bd's command column, -1 on x_k+1.
            dynamics[k] = (1.0, t.phi_k, t.c_big_psi, t.a_cmd_p, -1.0, t.e_k, t.c_psi, t.a_cmd_v, -1.0,
                           t.e_lam, t.a_cmd_a, -1.0)  # fmt: skip
        av = self._a_template.copy()
        av[N_STATE : N_STATE + 2 * _DYN_VALUES * n] = np.tile(dynamics, (1, 2)).ravel()
        return pv, av

    def _settled(self, dt: float) -> tuple[int, float]:
        """The last state before the settled part, and each settled state's share of the end's weights."""
        n = self.steps
        settle_from = n - max(1, math.ceil(self.weights.settle_s / dt)) if dt > 0.0 else n - 1
        return settle_from, 1.0 / (n - settle_from)

    def _hold_lean_m_s2(self, ref: DescentReference, disturbance_m_s2: np.ndarray) -> np.ndarray:
        """Per step, the lean that holds the stage still against the push: c a = -d. Where the lean is not
        trusted to act (c under `trusted`) nothing is asked. The plan ends at the gate, not on the deck, and the
        terminal hold below it starts from this lean: handed over upright in a crosswind, seed 14's stage took
        3 s to lean back into it (from the gate at 36 m to 9.6 deg at 10 m)."""
        n = self.steps
        d = np.broadcast_to(np.asarray(disturbance_m_s2, dtype=float), (n, 2))
        c = np.asarray(ref.lean_effectiveness, dtype=float)
        trusted = c >= max(self.weights.trusted, 1e-6)
        hold = np.where(trusted[:, None], -d / np.where(trusted, c, 1.0)[:, None], 0.0)
        # Inside the step's polygon: the plan's lean cannot go further.
        reach = np.asarray(ref.lean_max_m_s2, dtype=float) * _INSCRIBED
        size = np.max(np.abs(hold @ _DIRECTIONS.T), axis=1)
        scale = np.where(size > reach, reach / np.maximum(size, 1e-12), 1.0)
        result: np.ndarray = hold * scale[:, None]
        return result

    def _effort_weight(self, c: float) -> float:
        """Where the air's share of the lean is large, its model (lift slopes, wind) is least sure and its sign
        may be wrong: the plan does its steering where thrust wins."""
        w = self.weights
        shortfall = max(0.0, 1.0 - c / w.trusted) if w.trusted > 0.0 else 0.0
        return w.accel * (1.0 + w.untrusted * shortfall * shortfall)

    def _bounds(
        self,
        ref: DescentReference,
        x0: np.ndarray,
        a_prev: np.ndarray,
        disturbance_m_s2: np.ndarray,
    ) -> tuple[np.ndarray, np.ndarray]:
        """The rows' bounds in `_build`'s order, block by block (the same products as row by row)."""
        n, dt = self.steps, ref.dt_s
        low = np.empty(self._n_rows)
        high = np.empty(self._n_rows)
        low[:N_STATE] = high[:N_STATE] = x0
        # x_k+1 - Ad x_k - Bd u_k = e_k: the disturbance's share of each step, per state (p, p, v, v, a, a).
        per_step = np.broadcast_to(disturbance_m_s2, (n, 2))
        e = np.repeat(self._disturbance_gain, 2, axis=1) * np.tile(per_step, (1, 3))
        r, size = self._row_dyn, N_STATE * n
        low[r : r + size] = high[r : r + size] = -e.ravel()
        r, size = self._row_lean, len(_DIRECTIONS) * n
        reach = np.repeat(np.asarray(ref.lean_max_m_s2, dtype=float) * _INSCRIBED, len(_DIRECTIONS))
        low[r : r + size], high[r : r + size] = -reach, reach
        # The lean's rate: the first step's change from the command in force, the others' from the one before.
        r, size = self._row_rate, N_INPUT * n
        step = np.repeat(np.asarray(ref.lean_rate_m_s3, dtype=float) * dt, N_INPUT)
        centre = np.zeros(size)
        centre[:N_INPUT] = a_prev[:N_INPUT]
        low[r : r + size], high[r : r + size] = centre - step, centre + step
        # The glide cone, two one-sided rows per direction: dir . p - s <= radius, dir . p + s >= -radius.
        r, size = self._row_glide, 2 * len(_DIRECTIONS) * n
        radius = np.maximum(np.asarray(ref.height_m[1:], dtype=float) * ref.glide_cot, ref.glide_floor_m)[:, None]
        glide_low = np.empty((n, 2 * len(_DIRECTIONS)))
        glide_high = np.empty((n, 2 * len(_DIRECTIONS)))
        glide_low[:, 0::2], glide_low[:, 1::2] = -np.inf, -radius
        glide_high[:, 0::2], glide_high[:, 1::2] = radius, np.inf
        low[r : r + size], high[r : r + size] = glide_low.ravel(), glide_high.ravel()
        r = self._row_slack
        low[r : r + n], high[r : r + n] = 0.0, np.inf
        return low, high

    def solve(
        self,
        t_s: float,
        pos_rel_m: np.ndarray,
        vel_m_s: np.ndarray,
        lean_m_s2: np.ndarray,
        a_prev_m_s2: np.ndarray,
        disturbance_m_s2: np.ndarray,
        ref: DescentReference,
        end_pos_m: np.ndarray | None = None,
        end_vel_m_s: np.ndarray | None = None,
    ) -> LateralPlan:
        """From the state relative to the target, the lean the stage has and the one commanded last. The push
        the model misses is one pair for the whole horizon, or one per step (N x 2). The plan ends at
        `end_pos_m` (relative to the target) moving at `end_vel_m_s`, both zero unless given: its settled part
        is weighted towards that motion, on the line through the end at the end's speed."""
        n = self.steps
        x0 = np.array([*pos_rel_m[:2], *vel_m_s[:2], *lean_m_s2[:2]], dtype=float)
        end_p = np.zeros(2) if end_pos_m is None else np.asarray(end_pos_m, dtype=float)[:2]
        end_v = np.zeros(2) if end_vel_m_s is None else np.asarray(end_vel_m_s, dtype=float)[:2]
        limits = (ref.lean_effectiveness, ref.lean_max_m_s2, ref.height_m)
        inputs = (x0, a_prev_m_s2, disturbance_m_s2, *limits, end_p, end_v)
        if not all(np.all(np.isfinite(v)) for v in inputs) or not (ref.dt_s > 0.0 and math.isfinite(ref.dt_s)):
            self.failures += 1
            return _hold(t_s, ref.dt_s, n, a_prev_m_s2, "non-finite input")
        # The previous input may sit outside this instant's polygon (the limit shrinks): start from inside it.
        a_prev = np.asarray(a_prev_m_s2, dtype=float)
        reach0 = float(ref.lean_max_m_s2[0]) * _INSCRIBED
        size = float(np.max(np.abs(_DIRECTIONS @ a_prev))) if a_prev.any() else 0.0
        if size > reach0 > 0.0:
            a_prev = a_prev * (reach0 / size)
        P, A = self._values_for(ref)  # before the bounds: it sets the disturbance's gains
        low, high = self._bounds(ref, x0, a_prev, np.asarray(disturbance_m_s2, dtype=float))
        q = np.zeros(self.n_z)
        for i in range(N_INPUT):
            q[self._u(0, i)] = -2.0 * self.weights.accel_change * float(a_prev[i])
        q[self._s(1) : self._s(n) + 1] = self.weights.glide_slack
        # The settled part's lean weight pulls towards the holding lean, not upright: wa |a - a_hold|^2.
        settle_from, share = self._settled(ref.dt_s)
        hold = self._hold_lean_m_s2(ref, np.asarray(disturbance_m_s2, dtype=float))
        wa = share * self.weights.terminal_lean
        wp, wv = share * self.weights.terminal_position, share * self.weights.terminal_velocity
        for k in range(max(settle_from + 1, 1), n + 1):  # the first state is fixed: no weight acts on it
            p_ref = end_p - end_v * ((n - k) * ref.dt_s)
            for i in range(N_INPUT):
                q[self._x(k, _A + i)] = -2.0 * wa * float(hold[k - 1, i])
                q[self._x(k, _P + i)] = -2.0 * wp * float(p_ref[i])
                q[self._x(k, _V + i)] = -2.0 * wv * float(end_v[i])
        self._solver.update(Px=self._p_pattern.data(P), Ax=self._a_pattern.data(A), q=q, l=low, u=high)
        result = self._solver.solve()
        if result.status_val not in _SOLVED or result.x is None or not np.all(np.isfinite(result.x)):
            self.failures += 1
            return _hold(t_s, ref.dt_s, n, a_prev, result.status)
        z = np.asarray(result.x, dtype=float)
        states = z[: self.n_x].reshape(n + 1, N_STATE)
        accel = _within_limits(z[self.n_x : self.n_x + self.n_u].reshape(n, N_INPUT), a_prev, ref)
        return LateralPlan(
            t0_s=t_s,
            dt_s=ref.dt_s,
            accel_m_s2=accel,
            pos_m=states[:, _P : _P + 2].copy(),
            vel_m_s=states[:, _V : _V + 2].copy(),
            solve_time_s=result.run_time_s,
            iterations=result.iterations,
            status=result.status,
            ok=True,
        )


def _within_limits(accel: np.ndarray, a_prev: np.ndarray, ref: DescentReference) -> np.ndarray:
    """ADMM meets the constraints to its tolerance only: the inputs flown are put exactly inside the rate
    limit and the polygon (a few mm/s^2 at most). From the previous input, which is inside both, towards the
    rate-clipped one as far as the polygon allows: a point of both sets. In floats, not 2-vectors (0.7 ms a
    solve): numpy's dot of two 2-vectors is the same two products and sum; its matrix-vector product is not
    always (116,005 of 800,000 random products differed in the last bit), so the polygon's check keeps it."""
    out = accel.copy()
    last_n, last_e = (float(v) for v in np.asarray(a_prev, dtype=float)[:N_INPUT])
    steps = (np.asarray(ref.lean_rate_m_s3, dtype=float) * ref.dt_s).tolist()
    reaches = (np.asarray(ref.lean_max_m_s2, dtype=float) * _INSCRIBED).tolist()
    for k, (want_n, want_e) in enumerate(accel.tolist()):
        step, reach = steps[k], reaches[k]
        delta_n = min(max(want_n, last_n - step), last_n + step) - last_n
        delta_e = min(max(want_e, last_e - step), last_e + step) - last_e
        t = 1.0
        for d_n, d_e in _DIRECTION_PAIRS:
            start, move = d_n * last_n + d_e * last_e, d_n * delta_n + d_e * delta_e
            limit = reach if move > 0.0 else -reach
            if move != 0.0 and abs(start + move) > reach:
                t = min(t, max(0.0, (limit - start) / move))
        last_n, last_e = last_n + t * delta_n, last_e + t * delta_e
        # The polygon's check in floats first: they differ from the fused products by an ulp or two, so
        # well inside the limit neither can fail it, and only near the limit is the matrix product needed.
        inside = max(abs(d_n * last_n + d_e * last_e) for d_n, d_e in _DIRECTION_PAIRS)
        if inside + 1e-12 * (abs(last_n) + abs(last_e)) >= reach:
            size = float(np.max(np.abs(_DIRECTIONS @ np.array((last_n, last_e)))))
            if size > reach:  # the limit itself shrank below the last input
                scale = reach / size
                last_n, last_e = last_n * scale, last_e * scale
        out[k, 0], out[k, 1] = last_n, last_e
    return out


def _hold(t_s: float, dt_s: float, n: int, a_prev: np.ndarray, status: str) -> LateralPlan:
    """No plan: hold the lean in force (the caller falls back on its feedback law)."""
    held = np.tile(np.nan_to_num(np.asarray(a_prev, dtype=float)), (n, 1))
    nan = np.full((n + 1, 2), np.nan)
    return LateralPlan(t_s, dt_s if dt_s > 0.0 else 1.0, held, nan, nan, 0.0, 0, status, False)


def _neutral_reference(n: int) -> DescentReference:
    """Any well-formed values: the factorisation's pattern is what setup needs."""
    return DescentReference(
        dt_s=0.5,
        height_m=np.linspace(500.0, 0.0, n + 1),
        lean_effectiveness=np.ones(n),
        damping_per_s=np.full(n, 0.1),
        lean_max_m_s2=np.full(n, 3.0),
        lean_rate_m_s3=np.full(n, 1.0),
        glide_cot=0.5,
        glide_floor_m=2.0,
        lean_lag_s=0.5,
    )
