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

from booster.frames import Quat, Vec3, rotation_matrix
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
            e0, e1, e2 = (float(c) for c in self.estimate)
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


def pointing_error_b(q: Quat, x_des_ned: Vec3) -> tuple[np.ndarray, float]:
    """Rotation (body axes, rad) that takes the stage axis onto x_des, and its angle."""
    r0, r1, r2 = rotation_matrix(q)
    xn, xe, xd = float(x_des_ned[0]), float(x_des_ned[1]), float(x_des_ned[2])
    # d = R^T x_des, normalised (in floats: numpy's per-call cost on 3-vectors was most of the controller's)
    dx = r0[0] * xn + r1[0] * xe + r2[0] * xd
    dy = r0[1] * xn + r1[1] * xe + r2[1] * xd
    dz = r0[2] * xn + r1[2] * xe + r2[2] * xd
    size = math.sqrt(dx * dx + dy * dy + dz * dz)
    dx, dy, dz = dx / size, dy / size, dz / size
    s = math.sqrt(dz * dz + dy * dy)  # |x_b cross d|, the axis being (0, -dz, dy)
    angle = math.atan2(s, dx)
    if s < 1e-9:
        # Aligned, or exactly opposite: then any axis will do; pitch is the one the flip uses.
        return (np.array([0.0, angle, 0.0]) if dx < 0.0 else np.zeros(3)), angle
    return np.array([0.0, -dz / s * angle, dy / s * angle]), angle


class AttitudeController:
    def __init__(self, gains: AttitudeGains) -> None:
        self.gains = gains
        self._integral: tuple[float, ...] = (0.0, 0.0, 0.0)
        self.rejected = 0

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
        # Per axis in floats, as pointing_error_b.
        w = (float(omega_b_rad_s[0]), float(omega_b_rad_s[1]), float(omega_b_rad_s[2]))
        inputs = (*q, *w, *x_des_ned, *inertia_kg_m2, *accel_limit_rad_s2, dt)
        x_size = math.sqrt(sum(float(c) * float(c) for c in x_des_ned))
        if not all(math.isfinite(v) for v in inputs) or dt <= 0.0 or x_size < 1e-9:
            self.rejected += 1
            return AttitudeOutput((0.0, 0.0, 0.0), math.nan, (0.0, 0.0, 0.0), False)
        g = self.gains
        theta, angle = pointing_error_b(q, x_des_ned)
        rate_cmd = [0.0, 0.0, 0.0]
        for axis in (1, 2):
            err = float(theta[axis])
            # Never ask for a rate the available authority could not stop within the remaining angle.
            stop = math.sqrt(2.0 * g.stop_margin * max(accel_limit_rad_s2[axis], 1e-9) * abs(err))
            rate_cmd[axis] = math.copysign(min(g.kp_per_s * abs(err), stop, g.rate_max_rad_s), err)
        rate_err = (0.0, rate_cmd[1] - w[1], rate_cmd[2] - w[2])
        # Anti-windup: the integral term alone never exceeds i_max, nor half of what the actuators can do on
        # that axis (an integrator wound past the authority keeps pushing long after the error has turned).
        if g.ki_per_s2 > 0.0:
            bounds = [min(g.i_max_rad_s2, 0.5 * float(a)) / g.ki_per_s2 for a in accel_limit_rad_s2]
            self._integral = tuple(
                min(max(i + e * dt, -b), b) for i, e, b in zip(self._integral, rate_err, bounds, strict=True)
            )
        else:
            self._integral = (0.0, 0.0, 0.0)
        alpha = [g.kr_per_s * e + g.ki_per_s2 * i for e, i in zip(rate_err, self._integral, strict=True)]
        alpha[0] = -g.roll_kd_per_s * w[0]
        ix, iy, iz = (float(i) for i in inertia_kg_m2)
        hx, hy, hz = ix * w[0], iy * w[1], iz * w[2]  # I omega
        moment = (
            ix * alpha[0] + (w[1] * hz - w[2] * hy),
            iy * alpha[1] + (w[2] * hx - w[0] * hz),
            iz * alpha[2] + (w[0] * hy - w[1] * hx),
        )
        return AttitudeOutput(moment, angle, (rate_cmd[0], rate_cmd[1], rate_cmd[2]), True)
