"""A rigid body for closed-loop attitude tests and benchmarks: Euler's equations and quaternion kinematics,
RK4, no forces. The plant is the truth for flights; this is the truth for a controller alone."""

from __future__ import annotations

import math

import numpy as np

from booster.frames import Quat, Vec3, quat_from_euler_rad, quat_multiply, thesis_pitch_rad


def pitch_axis(theta_rad: float) -> Vec3:
    """The stage axis at the thesis's pitch theta in the north-down plane."""
    return math.cos(theta_rad), 0.0, -math.sin(theta_rad)


def pitch_quat(theta_rad: float) -> Quat:
    return quat_from_euler_rad(0.0, theta_rad, 0.0)


class RigidBody:
    """Euler's equations and quaternion kinematics, RK4: the truth the closed-loop tests fly against."""

    def __init__(self, q: Quat, omega_b_rad_s: np.ndarray, inertia_kg_m2: tuple[float, float, float]) -> None:
        self.q = np.array(q, dtype=float)
        self.omega = np.array(omega_b_rad_s, dtype=float)
        self.inertia_kg_m2 = inertia_kg_m2
        self.inertia = np.array(inertia_kg_m2)

    def _derivative(self, q: np.ndarray, w: np.ndarray, moment: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        q_dot = 0.5 * np.array(quat_multiply((q[0], q[1], q[2], q[3]), (0.0, w[0], w[1], w[2])))
        w_dot = (moment - np.cross(w, self.inertia * w)) / self.inertia
        return q_dot, w_dot

    def step(self, moment_b_n_m: np.ndarray, dt: float) -> None:
        q, w = self.q, self.omega
        k1 = self._derivative(q, w, moment_b_n_m)
        k2 = self._derivative(q + 0.5 * dt * k1[0], w + 0.5 * dt * k1[1], moment_b_n_m)
        k3 = self._derivative(q + 0.5 * dt * k2[0], w + 0.5 * dt * k2[1], moment_b_n_m)
        k4 = self._derivative(q + dt * k3[0], w + dt * k3[1], moment_b_n_m)
        q = q + dt / 6.0 * (k1[0] + 2.0 * k2[0] + 2.0 * k3[0] + k4[0])
        self.omega = w + dt / 6.0 * (k1[1] + 2.0 * k2[1] + 2.0 * k3[1] + k4[1])
        self.q = q / np.linalg.norm(q)

    @property
    def quat(self) -> Quat:
        return float(self.q[0]), float(self.q[1]), float(self.q[2]), float(self.q[3])

    @property
    def pitch_rad(self) -> float:
        return thesis_pitch_rad(self.quat, 0.0)
