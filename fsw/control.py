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


def _finite(values: np.ndarray) -> bool:
    return bool(np.all(np.isfinite(values)))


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
        self.estimate = np.zeros(3)
        self._last_omega: np.ndarray | None = None
        self._last_applied = np.zeros(3)
        self.rejected = 0

    def reset(self) -> None:
        self.estimate = np.zeros(3)
        self._last_omega = None
        self._last_applied = np.zeros(3)

    def update(self, omega_b_rad_s: np.ndarray, inertia_kg_m2: tuple[float, float, float], dt: float) -> np.ndarray:
        omega = np.asarray(omega_b_rad_s, dtype=float)
        if not _finite(omega) or not math.isfinite(dt) or dt <= 0.0:
            self.rejected += 1
            self._last_omega = None  # the next good sample starts the difference afresh
            return self.estimate
        if self._last_omega is not None:
            inertia = np.array(inertia_kg_m2)
            felt = inertia * (omega - self._last_omega) / dt + cross3(omega, inertia * omega)
            alpha = dt / (self.tau_s + dt)
            self.estimate = self.estimate + alpha * (felt - self._last_applied - self.estimate)
        self._last_omega = omega.copy()
        return self.estimate

    def applied(self, moment_n_m: np.ndarray) -> None:
        """The moment the allocator says it produced this cycle (acts over the coming frame)."""
        if _finite(moment_n_m):
            self._last_applied = np.asarray(moment_n_m, dtype=float).copy()


def pointing_error_b(q: Quat, x_des_ned: Vec3) -> tuple[np.ndarray, float]:
    """Rotation (body axes, rad) that takes the stage axis onto x_des, and its angle."""
    R = np.array(rotation_matrix(q))
    d = R.T @ np.array(x_des_ned)
    d /= np.linalg.norm(d)
    axis = np.array([0.0, -d[2], d[1]])  # x_b cross d
    s = float(np.linalg.norm(axis))
    angle = math.atan2(s, float(d[0]))
    if s < 1e-9:
        # Aligned, or exactly opposite: then any axis will do; pitch is the one the flip uses.
        return (np.array([0.0, angle, 0.0]) if d[0] < 0.0 else np.zeros(3)), angle
    return axis / s * angle, angle


class AttitudeController:
    def __init__(self, gains: AttitudeGains) -> None:
        self.gains = gains
        self._integral = np.zeros(3)
        self.rejected = 0

    def reset(self) -> None:
        self._integral = np.zeros(3)

    def update(
        self,
        q: Quat,
        omega_b_rad_s: np.ndarray,
        x_des_ned: Vec3,
        inertia_kg_m2: tuple[float, float, float],
        accel_limit_rad_s2: tuple[float, float, float],
        dt: float,
    ) -> AttitudeOutput:
        inputs = np.array([*q, *omega_b_rad_s, *x_des_ned, *inertia_kg_m2, *accel_limit_rad_s2, dt])
        if not _finite(inputs) or dt <= 0.0 or np.linalg.norm(x_des_ned) < 1e-9:
            self.rejected += 1
            return AttitudeOutput((0.0, 0.0, 0.0), math.nan, (0.0, 0.0, 0.0), False)
        g = self.gains
        theta, angle = pointing_error_b(q, x_des_ned)
        rate_cmd = np.zeros(3)
        for axis in (1, 2):
            err = float(theta[axis])
            # Never ask for a rate the available authority could not stop within the remaining angle.
            stop = math.sqrt(2.0 * g.stop_margin * max(accel_limit_rad_s2[axis], 1e-9) * abs(err))
            rate_cmd[axis] = math.copysign(min(g.kp_per_s * abs(err), stop, g.rate_max_rad_s), err)
        rate_err = rate_cmd - omega_b_rad_s
        rate_err[0] = 0.0
        # Anti-windup: the integral term alone never exceeds i_max, nor half of what the actuators can do on
        # that axis (an integrator wound past the authority keeps pushing long after the error has turned).
        if g.ki_per_s2 > 0.0:
            bound = np.minimum(g.i_max_rad_s2, 0.5 * np.array(accel_limit_rad_s2)) / g.ki_per_s2
            self._integral = np.clip(self._integral + rate_err * dt, -bound, bound)
        else:
            self._integral = np.zeros(3)
        alpha = g.kr_per_s * rate_err + g.ki_per_s2 * self._integral
        alpha[0] = -g.roll_kd_per_s * float(omega_b_rad_s[0])
        inertia = np.array(inertia_kg_m2)
        moment = inertia * alpha + cross3(omega_b_rad_s, inertia * omega_b_rad_s)
        return AttitudeOutput(
            (float(moment[0]), float(moment[1]), float(moment[2])),
            angle,
            (float(rate_cmd[0]), float(rate_cmd[1]), float(rate_cmd[2])),
            True,
        )
