"""Control allocation: the desired body moment to engine gimbal, grid fins and cold-gas pods.

Effectiveness comes from the FSW's model of the flight condition (thrust, dynamic pressure, Mach, flow
direction, centre of mass): a 3 x 10 matrix B, moment per unit of each normalised actuator. Two strategies
behind one interface, as PX4's allocators are:

- `QpAllocator`: min |B u - m|^2 + sum_i w_i u_i^2 + w_r |u - u_prev|^2 subject to each actuator's range and
  the change its rate limit allows in one frame, solved by OSQP, warm-started from the last solution. The
  gimbal's effort weighs more than the fins' and the pods': a gimballed engine pushes the stage sideways, away
  from the lean the guidance asked for, where a fin's deflection costs nothing but air.
- `PinvAllocator`: the pseudo-inverse, clipped to the same bounds; the baseline.

Both report the moment they achieved and what they could not allocate.
"""

from __future__ import annotations

import functools
import math
import time
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import osqp
import scipy.sparse as sp

from booster.jit import kernel
from fsw.osqp_session import OsqpSession
from fsw.vehicle_model import FINS, VehicleModel

_SOLVED = frozenset({int(osqp.SolverStatus.OSQP_SOLVED), int(osqp.SolverStatus.OSQP_SOLVED_INACCURATE)})
# The fins are used while the air past them has a direction the FSW can tell (their effect reverses with the
# axial flow): an axial airspeed well beyond the wind estimate's error along a near-vertical axis, and enough
# dynamic pressure that they still move the stage (at 50 Pa the four give about a quarter of the gimbal's
# moment at the throttle floor). Parked instead, at 20-40 deg of crossflow near the deck, they weathervane the stage
# with up to three times the gimbal's moment (seed 19: 1.75 MN m against 0.44).
FIN_MIN_QBAR_PA = 50.0
FIN_MIN_AXIAL_AIRSPEED_M_S = 3.0
# Variable layout: gimbal pitch, gimbal yaw, fins 1-4, cold gas 1z, 1y, 2z, 2y (all normalised -1..1)
N_U = 10
GIMBAL = slice(0, 2)
FIN = slice(2, 6)
GAS = slice(6, 10)


@dataclass(frozen=True, slots=True)
class FlightCondition:
    thrust_n: float  # of the lit engines (0 when off)
    dynamic_pressure_pa: float
    mach: float
    flow_sign: float  # sign of the body-axial airflow component u (-1 tail-first)
    axial_airspeed_m_s: float  # |u|, the air-relative speed along the body axis
    x_cm_m: float
    fins_deployed: bool
    cold_gas: bool


@dataclass(frozen=True, slots=True)
class Effectiveness:
    B: np.ndarray  # (3, N_U): body moment (N m) per unit normalised command
    available: np.ndarray  # (N_U,) bool
    rate_per_s: np.ndarray  # (N_U,) normalised rate limit


# The fins' normal directions (e_n_y, e_n_z), for their four columns of B at once.
_FIN_N_Y = tuple(fin.e_n[0] for fin in FINS)
_FIN_N_Z = tuple(fin.e_n[1] for fin in FINS)


# What of a flight condition enters B: the thrust when the engine gimbals, (dynamic pressure, Mach, flow sign)
# when the fins work, the centre of mass, and whether the pods are on. None: that actuator has no effect.
BTerms = tuple[float | None, tuple[float, float, float] | None, float, bool]


def b_terms(fc: FlightCondition) -> BTerms:
    gimbal = fc.thrust_n > 1.0  # a newton is no engine: keeps the pseudo-inverse away from subnormal numbers
    fins = (
        fc.fins_deployed
        and fc.dynamic_pressure_pa > FIN_MIN_QBAR_PA
        and fc.axial_airspeed_m_s > FIN_MIN_AXIAL_AIRSPEED_M_S
    )
    return (
        fc.thrust_n if gimbal else None,
        (fc.dynamic_pressure_pa, fc.mach, fc.flow_sign) if fins else None,
        fc.x_cm_m,
        fc.cold_gas,
    )


def effectiveness(model: VehicleModel, fc: FlightCondition) -> Effectiveness:
    thrust_n, air, x_cm_m, cold_gas = b_terms(fc)
    return _with_fins(model, _rest_of_b(model, thrust_n, x_cm_m, cold_gas), air)


class _RestOfB(NamedTuple):
    """B but for the air on the fins: the terms it is made of, the effectiveness with the fins at rest, and
    the fins' four columns per newton of their normal force (rows roll, pitch, yaw)."""

    terms: tuple[float | None, float, bool]  # thrust (None: no gimbal), centre of mass, pods
    without_fins: Effectiveness
    fin_columns: np.ndarray
    fins_available: np.ndarray  # `available` once the fins work too


def _rest_of_b(model: VehicleModel, thrust_n: float | None, x_cm_m: float, cold_gas: bool) -> _RestOfB:
    # The entries as floats, made an array once (zeros and slice assignments were most of this).
    g_pitch = g_yaw = 0.0
    lever = x_cm_m - model.x_engine_m
    if thrust_n is not None:
        # Small-angle gimbal moments: T L delta (see plant/dynamics.py for the sign convention).
        g_pitch = thrust_n * lever * model.gimbal_max_rad
        g_yaw = thrust_n * lever * model.gimbal_max_rad
    gas_roll = gas_pitch = gas_yaw = (0.0, 0.0, 0.0, 0.0)
    if cold_gas:
        t = model.gas_thrust_n
        d, r = model.gas_x_m - x_cm_m, model.gas_r_m
        # Pods 1z, 1y, 2z, 2y.
        gas_roll = (r * t, 0.0, -r * t, 0.0)
        gas_pitch = (-d * t, 0.0, -d * t, 0.0)
        gas_yaw = (0.0, d * t, 0.0, d * t)
    rest = (0.0, 0.0, 0.0, 0.0)
    B = np.array(
        (
            (0.0, 0.0, *rest, *gas_roll),
            (g_pitch, 0.0, *rest, *gas_pitch),
            (0.0, g_yaw, *rest, *gas_yaw),
        )
    )
    gimbal = thrust_n is not None
    available = np.array((gimbal, gimbal, *(False,) * 4, *(bool(cold_gas),) * 4), dtype=bool)
    fins_available = available.copy()
    fins_available[FIN] = True
    # Fin i's column: (r, -d n_z, d n_y) per newton, the moment of its normal force about the centre of mass.
    d = model.fin_x_m - x_cm_m
    fin_columns = np.array(((model.fin_r_m,) * 4, [-d * n_z for n_z in _FIN_N_Z], [d * n_y for n_y in _FIN_N_Y]))
    without_fins = Effectiveness(B=B, available=available, rate_per_s=model_rates(model))
    return _RestOfB((thrust_n, x_cm_m, cold_gas), without_fins, fin_columns, fins_available)


def _with_fins(model: VehicleModel, rest: _RestOfB, air: tuple[float, float, float] | None) -> Effectiveness:
    """The effectiveness with the air on the fins: (dynamic pressure, Mach, flow sign), None when they do
    nothing."""
    if air is None:
        return rest.without_fins
    qbar, mach, flow_sign = air
    per_rad = qbar * model.fin_area_m2 * model.fin_slope_per_rad(mach) * flow_sign
    B = rest.without_fins.B.copy()
    np.multiply(rest.fin_columns, per_rad * model.fin_max_rad, out=B[:, FIN])
    return Effectiveness(B=B, available=rest.fins_available, rate_per_s=rest.without_fins.rate_per_s)


class EffectivenessCache:
    """The last frame's effectiveness and reach (each axis' summed |B|, N m), again while what enters B is the
    same: through the coast, half a flight's frames, only the pods act and nothing of theirs changes. In the
    aero descent only the air on the fins changes (no engine, no mass flow): the rest of B is kept and the
    fins' columns scaled afresh. The arrays are shared between frames, so no caller may write into them."""

    def __init__(self, model: VehicleModel) -> None:
        self.model = model
        self._terms: BTerms | None = None
        self._value: tuple[Effectiveness, np.ndarray] | None = None
        self._rest: _RestOfB | None = None

    def __call__(self, fc: FlightCondition) -> tuple[Effectiveness, np.ndarray]:
        terms = b_terms(fc)
        if self._value is None or terms != self._terms:
            thrust_n, air, x_cm_m, cold_gas = terms
            rest = self._rest
            if rest is None or rest.terms != (thrust_n, x_cm_m, cold_gas):
                rest = self._rest = _rest_of_b(self.model, thrust_n, x_cm_m, cold_gas)
            eff = _with_fins(self.model, rest, air)
            self._terms, self._value = terms, (eff, np.abs(eff.B).sum(axis=1))
        return self._value


@functools.lru_cache(maxsize=16)
def model_rates(model: VehicleModel) -> np.ndarray:
    """Each actuator's rate limit in normalised units per second: the model's, fixed when it is built, so one
    read-only array serves every frame."""
    rate = np.empty(N_U)
    rate[GIMBAL] = model.gimbal_rate_rad_s / model.gimbal_max_rad
    rate[FIN] = model.fin_rate_rad_s / model.fin_max_rad
    rate[GAS] = 50.0  # valves: effectively unlimited at 100 Hz
    rate.flags.writeable = False
    return rate


@dataclass(frozen=True, slots=True)
class AllocationResult:
    u: np.ndarray  # normalised commands
    achieved_n_m: np.ndarray
    unallocated_n_m: np.ndarray
    solve_time_s: float
    ok: bool  # False: a non-finite request, or the QP failed and the clipped pseudo-inverse stood in


@kernel(signature="void(f8[::1], f8[::1], b1[::1], f8[::1], f8[::1])")
def _bounds_kernel(
    u_prev: np.ndarray, step: np.ndarray, available: np.ndarray, low: np.ndarray, high: np.ndarray
) -> None:
    """Each actuator's range this frame, into `low` and `high`: its limits and what its rate allows; an
    unavailable one goes back to neutral at its rate limit (u_prev less itself clipped to the step). The
    kernels write into arrays the caller made: an array they return costs more to hand over than to compute."""
    n = u_prev.shape[0]
    for j in range(n):
        u, d = u_prev[j], step[j]
        if available[j]:
            low[j] = max(-1.0, u - d)
            high[j] = min(1.0, u + d)
        else:
            low[j] = high[j] = u - min(max(u, -d), d)


def _bounds(eff: Effectiveness, u_prev: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    low, high = np.empty(N_U), np.empty(N_U)
    _bounds_kernel(np.asarray(u_prev, dtype=float), eff.rate_per_s * dt, eff.available, low, high)
    return low, high


@kernel(signature="void(f8[:, ::1], f8[::1], f8[::1], f8[::1], f8, i8[::1], i8[::1], f8[::1], f8[::1])")
def _qp_terms(
    B: np.ndarray,
    moment: np.ndarray,
    u_prev: np.ndarray,
    regularisation: np.ndarray,
    w_rate: float,
    rows: np.ndarray,
    cols: np.ndarray,
    Px: np.ndarray,
    q: np.ndarray,
) -> None:
    """The QP's P (its upper triangle, in the set-up's CSC order) and q, into `Px` and `q`, for
    min |B u - m|^2 + sum_i r_i u_i^2 + w_r |u - u_prev|^2, scaled by the largest effectiveness so the solver
    sees numbers near one."""
    n_rows, n = B.shape
    scale = 1.0
    for i in range(n_rows):
        for j in range(n):
            scale = max(scale, abs(B[i, j]))
    Bn = B / scale
    for e in range(rows.shape[0]):
        r, c = rows[e], cols[e]
        acc = 0.0
        for i in range(n_rows):
            acc += Bn[i, r] * Bn[i, c]
        Px[e] = 2.0 * (acc + regularisation[r]) if r == c else 2.0 * acc
    for j in range(n):
        acc = 0.0
        for i in range(n_rows):
            acc += Bn[i, j] * (moment[i] / scale)
        q[j] = -2.0 * (acc + w_rate * u_prev[j])


@kernel(signature="b1(f8[::1], f8[::1], f8[::1], f8[:, ::1], f8[::1], f8[::1])")
def _clipped_and_achieved(
    x: np.ndarray, low: np.ndarray, high: np.ndarray, B: np.ndarray, u: np.ndarray, achieved: np.ndarray
) -> bool:
    """ADMM meets bounds to its tolerance only: the solution put inside them (into `u`), the moment it gives
    (into `achieved`), and whether it was finite."""
    n_rows, n = B.shape
    finite = True
    for j in range(n):
        finite = finite and math.isfinite(x[j])
        u[j] = min(max(x[j], low[j]), high[j])
    for i in range(n_rows):
        achieved[i] = 0.0
        for j in range(n):
            achieved[i] += B[i, j] * u[j]
    return finite


def _warm_up(rows: np.ndarray, cols: np.ndarray) -> None:
    """Load the kernels (compile them, on a first run) before the loop: left to the first cycle that allocates,
    loading took 35-40 ms of it (a missed deadline in real time), compiling 1.7 s."""
    zeros, low, high = np.zeros(N_U), np.empty(N_U), np.empty(N_U)
    _bounds_kernel(zeros, zeros, np.ones(N_U, dtype=bool), low, high)
    B = np.zeros((3, N_U))
    _qp_terms(B, np.zeros(3), zeros, zeros, 0.0, rows, cols, np.empty(len(rows)), np.empty(N_U))
    _clipped_and_achieved(zeros, low, high, B, np.empty(N_U), np.empty(3))


def _request(moment_n_m: np.ndarray) -> tuple[np.ndarray, bool]:
    """A non-finite request is refused: zero moment asked, and flagged."""
    mx, my, mz = float(moment_n_m[0]), float(moment_n_m[1]), float(moment_n_m[2])
    if math.isfinite(mx) and math.isfinite(my) and math.isfinite(mz):
        return np.asarray(moment_n_m, dtype=float), True
    return np.zeros(3), False


class PinvAllocator:
    def allocate(self, moment_n_m: np.ndarray, eff: Effectiveness, u_prev: np.ndarray, dt: float) -> AllocationResult:
        started = time.perf_counter()
        moment_n_m, valid = _request(moment_n_m)
        low, high = _bounds(eff, u_prev, dt)
        u = np.linalg.pinv(eff.B) @ moment_n_m
        u = np.clip(u, low, high) if np.all(np.isfinite(u)) else np.clip(np.zeros(N_U), low, high)
        achieved = eff.B @ u
        return AllocationResult(u, achieved, moment_n_m - achieved, time.perf_counter() - started, valid)


class QpAllocator:
    def __init__(self, w_effort: float, w_rate: float, w_gimbal: float | None = None) -> None:
        self.w_effort = w_effort
        self.w_rate = w_rate
        self.w_gimbal = w_effort if w_gimbal is None else w_gimbal  # the gimbal's effort weight
        rows, cols = np.triu_indices(N_U)
        order = np.lexsort((rows, cols))  # CSC order of the upper triangle: by column, then row
        self._rows, self._cols = rows[order], cols[order]
        pattern = sp.csc_matrix((np.ones(len(self._rows)), (self._rows, self._cols)), shape=(N_U, N_U))
        self._solver = OsqpSession(
            P=pattern,
            q=np.zeros(N_U),
            A=sp.identity(N_U, format="csc"),
            l=-np.ones(N_U),
            u=np.ones(N_U),
            verbose=False,
            warm_starting=True,
            polishing=False,
            eps_abs=1e-5,
            eps_rel=1e-5,
            max_iter=1000,  # warm-started it needs tens; a cold start on a saturated request may need more
            # Warm-started, a solve can converge well inside OSQP's default 25 iterations between convergence
            # checks; every 10 cut a flight's 9,000 replayed solves' p99 by a sixth, about the machine's noise.
            check_termination=10,
        )
        reg = np.full(N_U, self.w_effort + self.w_rate)
        reg[GIMBAL] = self.w_gimbal + self.w_rate
        self._regularisation = reg  # the diagonal of P's regularisation
        self._fallback = PinvAllocator()
        self.failures = 0
        _warm_up(self._rows, self._cols)

    def allocate(self, moment_n_m: np.ndarray, eff: Effectiveness, u_prev: np.ndarray, dt: float) -> AllocationResult:
        started = time.perf_counter()
        moment_n_m, valid = _request(moment_n_m)
        u_prev = np.asarray(u_prev, dtype=float)
        low, high = _bounds(eff, u_prev, dt)
        B = np.asarray(eff.B, dtype=float)
        Px, q = np.empty(len(self._rows)), np.empty(N_U)
        _qp_terms(B, moment_n_m, u_prev, self._regularisation, self.w_rate, self._rows, self._cols, Px, q)
        self._solver.update(Px=Px, q=q, l=low, u=high)
        result = self._solver.solve()  # a failed solve falls back, it does not raise
        x = result.x if result.status_val in _SOLVED else None
        u, achieved = np.empty(N_U), np.empty(B.shape[0])
        finite = x is not None and _clipped_and_achieved(x, low, high, B, u, achieved)
        if not finite:
            self.failures += 1
            fallback = self._fallback.allocate(moment_n_m, eff, u_prev, dt)
            return AllocationResult(
                fallback.u, fallback.achieved_n_m, fallback.unallocated_n_m, time.perf_counter() - started, False
            )
        return AllocationResult(u, achieved, moment_n_m - achieved, time.perf_counter() - started, valid)
