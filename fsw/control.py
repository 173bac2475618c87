"""PID control: a scalar PID with anti-windup, and the attitude controller built on it.

Attitude: the pointing error of the stage axis (a rotation about body y and z; roll is only damped, the
guidance never needs a roll angle) becomes a body-rate command, shaped so the rate can always be stopped with
the authority available (the sqrt law of a time-optimal stop), then a rate loop with integral gives the
angular acceleration, and the desired moment is I alpha + omega x I omega. Non-finite inputs are refused:
the controller holds zero moment and says so.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from booster.frames import Quat, Vec3
from booster.jit import kernel
from fsw.frame_kernels import rotation_matrix_kernel
from fsw.params import ParamStore


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors: numpy's general np.cross costs tens of microseconds a call."""
    return np.array((a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]))


@dataclass(slots=True)
class Pid:
    """u = kp e + ki int(e) + kd de/dt, the integral clamped (anti-windup) and frozen while the output saturates
    in the direction of the error."""

    kp: float
    ki: float
    kd: float
    output_limit: float
    integral_limit: float
    integral: float = 0.0
    _last_error: float | None = None
    rejected: int = 0

    def reset(self) -> None:
        self.integral = 0.0
        self._last_error = None

    def update(self, error: float, dt: float) -> float:
        if not math.isfinite(error) or not math.isfinite(dt) or dt <= 0.0:
            self.rejected += 1
            return 0.0
        derivative = 0.0 if self._last_error is None else (error - self._last_error) / dt
        self._last_error = error
        unsaturated = self.kp * error + self.ki * self.integral + self.kd * derivative
        saturated = max(-self.output_limit, min(self.output_limit, unsaturated))
        # Conditional integration: do not wind up against a saturated output.
        if saturated == unsaturated or (unsaturated > 0.0) != (error > 0.0):
            self.integral = max(-self.integral_limit, min(self.integral_limit, self.integral + error * dt))
        return saturated


@dataclass(frozen=True, slots=True)
class AttitudeGains:
    kp_per_s: float  # pointing error (rad) to rate command (rad/s)
    rate_max_rad_s: float
    kr_per_s: float  # rate error to angular acceleration
    ki_per_s2: float
    i_max_rad_s2: float
    roll_kd_per_s: float
    stop_margin: float  # share of the estimated authority the rate shaping counts on for stopping


def attitude_gains(params: ParamStore) -> AttitudeGains:
    """The attitude gains from the parameter table (the flight's, the tests' and the benchmarks' alike)."""
    return AttitudeGains(
        kp_per_s=params["ATT_KP"],
        rate_max_rad_s=math.radians(params["ATT_RATE_MAX"]),
        kr_per_s=params["ATT_KR"],
        ki_per_s2=params["ATT_KI"],
        i_max_rad_s2=params["ATT_I_MAX"],
        roll_kd_per_s=params["ATT_ROLL_KD"],
        stop_margin=params["ATT_STOP_MARGIN"],
    )


@dataclass(frozen=True, slots=True)
class AttitudeOutput:
    moment_b_n_m: tuple[float, float, float]
    pointing_error_rad: float
    rate_cmd_b_rad_s: tuple[float, float, float]
    valid: bool


class DisturbanceObserver:
    """The moment the vehicle felt beyond the one allocated: I omega_dot + omega x I omega - M_applied, through a
    first-order filter. Aerodynamic stiffness, wind and effectiveness errors all land here."""

    def __init__(self, tau_s: float) -> None:
        self.tau_s = tau_s
        self.estimate: np.ndarray = np.zeros(3)
        self._last_omega: tuple[float, float, float] | None = None
        self._last_applied = (0.0, 0.0, 0.0)
        self.rejected = 0

    def reset(self) -> None:
        self.estimate = np.zeros(3)
        self._last_omega = None
        self._last_applied = (0.0, 0.0, 0.0)

    def update(self, omega_b_rad_s: np.ndarray, inertia_kg_m2: tuple[float, float, float], dt: float) -> np.ndarray:
        # In floats, element by element as numpy would (the same IEEE operations): its per-call cost on 3-vectors
        # was most of this.
        w0, w1, w2 = float(omega_b_rad_s[0]), float(omega_b_rad_s[1]), float(omega_b_rad_s[2])
        if not (math.isfinite(w0) and math.isfinite(w1) and math.isfinite(w2)) or not math.isfinite(dt) or dt <= 0.0:
            self.rejected += 1
            self._last_omega = None  # the next good sample starts the difference afresh
            return self.estimate
        last = self._last_omega
        if last is not None:
            i0, i1, i2 = float(inertia_kg_m2[0]), float(inertia_kg_m2[1]), float(inertia_kg_m2[2])
            h0, h1, h2 = i0 * w0, i1 * w1, i2 * w2  # I omega
            felt = (
                i0 * (w0 - last[0]) / dt + (w1 * h2 - w2 * h1),
                i1 * (w1 - last[1]) / dt + (w2 * h0 - w0 * h2),
                i2 * (w2 - last[2]) / dt + (w0 * h1 - w1 * h0),
            )
            alpha = dt / (self.tau_s + dt)
            e0, e1, e2 = self.estimate.tolist()
            a0, a1, a2 = self._last_applied
            self.estimate = np.array(
                (
                    e0 + alpha * (felt[0] - a0 - e0),
                    e1 + alpha * (felt[1] - a1 - e1),
                    e2 + alpha * (felt[2] - a2 - e2),
                )
            )
        self._last_omega = (w0, w1, w2)
        return self.estimate

    def applied(self, moment_n_m: np.ndarray) -> None:
        """The moment the allocator says it produced this cycle (acts over the coming frame)."""
        m0, m1, m2 = float(moment_n_m[0]), float(moment_n_m[1]), float(moment_n_m[2])
        if math.isfinite(m0) and math.isfinite(m1) and math.isfinite(m2):
            self._last_applied = (m0, m1, m2)


@kernel(signature="UniTuple(f8, 3)(UniTuple(f8, 4), f8, f8, f8)")
def _pointing_error(q: Quat, xn: float, xe: float, xd: float) -> tuple[float, float, float]:
    """(theta_y, theta_z, angle) of `pointing_error_b` (theta_x is always 0), in floats."""
    r0, r1, r2 = rotation_matrix_kernel(q)
    # d = R^T x_des, normalised
    dx = r0[0] * xn + r1[0] * xe + r2[0] * xd
    dy = r0[1] * xn + r1[1] * xe + r2[1] * xd
    dz = r0[2] * xn + r1[2] * xe + r2[2] * xd
    size = math.sqrt(dx * dx + dy * dy + dz * dz)
    dx, dy, dz = dx / size, dy / size, dz / size
    s = math.sqrt(dz * dz + dy * dy)  # |x_b cross d|, the axis being (0, -dz, dy)
    angle = math.atan2(s, dx)
    if s < 1e-9:
        # Aligned, or exactly opposite: then any axis will do; pitch is the one the flip uses.
        return (angle, 0.0, angle) if dx < 0.0 else (0.0, 0.0, angle)
    return -dz / s * angle, dy / s * angle, angle


def pointing_error_b(q: Quat, x_des_ned: Vec3) -> tuple[np.ndarray, float]:
    """Rotation (body axes, rad) that takes the stage axis onto x_des, and its angle."""
    q_f = (float(q[0]), float(q[1]), float(q[2]), float(q[3]))
    theta_y, theta_z, angle = _pointing_error(q_f, float(x_des_ned[0]), float(x_des_ned[1]), float(x_des_ned[2]))
    return np.array([0.0, theta_y, theta_z]), angle


# (kp, rate_max, kr, ki, i_max, roll_kd, stop_margin): AttitudeGains in the kernel's order.
_GainTuple = tuple[float, float, float, float, float, float, float]
_Vec3 = tuple[float, float, float]


@kernel(
    signature="Tuple((b1, UniTuple(f8, 3), f8, UniTuple(f8, 3), UniTuple(f8, 3)))(UniTuple(f8, 4), UniTuple(f8, 3),"
    " UniTuple(f8, 3), UniTuple(f8, 3), UniTuple(f8, 3), f8, UniTuple(f8, 7), UniTuple(f8, 3))"
)
def _attitude_law(
    q: Quat,
    w: _Vec3,
    x_des: _Vec3,
    inertia: _Vec3,
    accel_limit: _Vec3,
    dt: float,
    gains: _GainTuple,
    integral: _Vec3,
) -> tuple[bool, _Vec3, float, _Vec3, _Vec3]:
    """`AttitudeController.update` on floats: (valid, moment, pointing error, rate command, new integral). Compiled:
    in CPython the per-axis arithmetic on Python floats cost more than the rest of the control task."""
    q0, q1, q2, q3 = q
    w0, w1, w2 = w
    x0, x1, x2 = x_des
    i0, i1, i2 = inertia
    a0, a1, a2 = accel_limit
    kp, rate_max, kr, ki, i_max, roll_kd, stop_margin = gains
    finite = True
    for v in (q0, q1, q2, q3, w0, w1, w2, x0, x1, x2, i0, i1, i2, a0, a1, a2, dt):
        finite = finite and math.isfinite(v)
    x_size = math.sqrt(x0 * x0 + x1 * x1 + x2 * x2)
    if not finite or dt <= 0.0 or x_size < 1e-9:
        return False, (0.0, 0.0, 0.0), math.nan, (0.0, 0.0, 0.0), integral
    theta_y, theta_z, angle = _pointing_error(q, x0, x1, x2)
    # Never ask for a rate the available authority could not stop within the remaining angle.
    stop_y = math.sqrt(2.0 * stop_margin * max(a1, 1e-9) * abs(theta_y))
    stop_z = math.sqrt(2.0 * stop_margin * max(a2, 1e-9) * abs(theta_z))
    rate_y = math.copysign(min(kp * abs(theta_y), stop_y, rate_max), theta_y)
    rate_z = math.copysign(min(kp * abs(theta_z), stop_z, rate_max), theta_z)
    e0, e1, e2 = 0.0, rate_y - w1, rate_z - w2
    # Anti-windup: the integral term alone never exceeds i_max, nor half of what the actuators can do on that
    # axis (an integrator wound past the authority keeps pushing long after the error has turned).
    if ki > 0.0:
        b0, b1, b2 = min(i_max, 0.5 * a0) / ki, min(i_max, 0.5 * a1) / ki, min(i_max, 0.5 * a2) / ki
        n0 = min(max(integral[0] + e0 * dt, -b0), b0)
        n1 = min(max(integral[1] + e1 * dt, -b1), b1)
        n2 = min(max(integral[2] + e2 * dt, -b2), b2)
    else:
        n0, n1, n2 = 0.0, 0.0, 0.0
    alpha0 = -roll_kd * w0
    alpha1 = kr * e1 + ki * n1
    alpha2 = kr * e2 + ki * n2
    hx, hy, hz = i0 * w0, i1 * w1, i2 * w2  # I omega
    moment = (
        i0 * alpha0 + (w1 * hz - w2 * hy),
        i1 * alpha1 + (w2 * hx - w0 * hz),
        i2 * alpha2 + (w0 * hy - w1 * hx),
    )
    return True, moment, angle, (0.0, rate_y, rate_z), (n0, n1, n2)


class AttitudeController:
    def __init__(self, gains: AttitudeGains) -> None:
        self.gains = gains
        self._integral: tuple[float, float, float] = (0.0, 0.0, 0.0)
        self.rejected = 0
        # The kernels loaded (compiled, on a first run) now, not in the first cycle that flies (in real time, a
        # missed deadline: tens of milliseconds to load, seconds to compile).
        self.update((1.0, 0.0, 0.0, 0.0), np.zeros(3), (1.0, 0.0, 0.0), (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), 0.01)
        pointing_error_b((1.0, 0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
        self.reset()

    def reset(self) -> None:
        self._integral = (0.0, 0.0, 0.0)

    def update(
        self,
        q: Quat,
        omega_b_rad_s: np.ndarray,
        x_des_ned: Vec3,
        inertia_kg_m2: tuple[float, float, float],
        accel_limit_rad_s2: tuple[float, float, float],
        dt: float,
    ) -> AttitudeOutput:
        g = self.gains
        valid, moment, angle, rate_cmd, integral = _attitude_law(
            (float(q[0]), float(q[1]), float(q[2]), float(q[3])),
            (float(omega_b_rad_s[0]), float(omega_b_rad_s[1]), float(omega_b_rad_s[2])),
            (float(x_des_ned[0]), float(x_des_ned[1]), float(x_des_ned[2])),
            (float(inertia_kg_m2[0]), float(inertia_kg_m2[1]), float(inertia_kg_m2[2])),
            (float(accel_limit_rad_s2[0]), float(accel_limit_rad_s2[1]), float(accel_limit_rad_s2[2])),
            float(dt),
            (g.kp_per_s, g.rate_max_rad_s, g.kr_per_s, g.ki_per_s2, g.i_max_rad_s2, g.roll_kd_per_s, g.stop_margin),
            self._integral,
        )
        if not valid:
            self.rejected += 1
            return AttitudeOutput((0.0, 0.0, 0.0), math.nan, (0.0, 0.0, 0.0), False)
        self._integral = integral
        return AttitudeOutput(moment, angle, rate_cmd, True)
