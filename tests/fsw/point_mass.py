"""A point mass that cannot hover, flown on the 3-D landing problem (fsw/powered_descent.py) without a plant:
its model, weights and reference, shared by tests/fsw/test_powered_descent.py and benchmarks/bench_landing.py."""

from __future__ import annotations

import math

import numpy as np

from fsw.powered_descent import BurnReference, BurnWeights

G = 9.8
LAG_S = 0.5
FLOOR, FULL = 12.0, 30.0  # m/s^2: a stage that cannot hover (its floor is above gravity)
WEIGHTS = BurnWeights(
    fuel=1.0,
    up_effort=1.0,
    up_change=0.05,
    lean_effort=1.0,
    lean_change=20.0,
    end_linear=(0.0, 0.0, 1000.0, 0.0, 0.0, 1000.0),
    end_quadratic=(0.0, 0.0, 1000.0, 0.0, 0.0, 1000.0),
    end_lean=300.0,
    end_up=0.0,
    glide_slack=1000.0,
    position=0.02,
    settle_s=2.0,
    settle_position=3000.0,
    settle_velocity=3000.0,
)


def reference(
    t_go_s: float, steps: int, unlit_s: float = 0.0, tilt_deg: float = 10.0, damping_d: float = 0.0
) -> BurnReference:
    """Steps of t_go / steps; the engine lights after `unlit_s` (no throttle rate across the step it does)."""
    dt = t_go_s / steps
    lit = (np.arange(steps) + 0.5) * dt >= unlit_s
    started = np.array([(k > 0 and (k - 0.5) * dt >= unlit_s) or (k == 0 and unlit_s <= 0.0) for k in range(steps)])
    return BurnReference(
        dt_s=dt,
        gravity_m_s2=G,
        lean_effectiveness=np.ones(steps),
        damping_h_per_s=np.zeros(steps),
        damping_d_per_s=np.full(steps, damping_d),
        up_min_m_s2=np.where(lit, FLOOR, 0.0),
        up_max_m_s2=np.where(lit, FULL, 0.0),
        tilt_tan=np.full(steps, math.tan(math.radians(tilt_deg))),
        lean_rate_m_s3=np.full(steps, 3.0),
        up_rate_m_s3=np.where(started, 15.0, np.inf),
        lean_lag_s=LAG_S,
        glide_cot=0.5,
        glide_floor_m=5.0,
        end_vel_ned_m_s=np.zeros(3),
        end_up_m_s2=G,
    )


def model(x: np.ndarray, u: np.ndarray, damping_d: float = 0.0) -> np.ndarray:
    """The continuous model the plan is made of: p' = v, v_h' = a_h, v_d' = g - w - k v_d, a_h' = (u_h - a_h)/tau."""
    return np.concatenate((x[3:6], [x[6], x[7], G - u[2] - damping_d * x[5]], (u[:2] - x[6:8]) / LAG_S))


def rk4(x: np.ndarray, u: np.ndarray, dt: float, damping_d: float = 0.0) -> np.ndarray:
    k1 = model(x, u, damping_d)
    k2 = model(x + 0.5 * dt * k1, u, damping_d)
    k3 = model(x + 0.5 * dt * k2, u, damping_d)
    k4 = model(x + dt * k3, u, damping_d)
    return x + dt / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
