"""The stage's state at separation, from the mission file and its seeded dispersions."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from booster.frames import quat_from_euler_rad, quat_from_rotation_vector, quat_multiply, rotation_matrix
from booster.mission import Mission, WindPoint
from plant import dynamics as dx


@dataclass(frozen=True, slots=True)
class Dispersed:
    state: list[float]
    wind_profile: tuple[WindPoint, ...]


def initial_state(mission: Mission, rng: np.random.Generator) -> Dispersed:
    init, disp = mission.initial_state, mission.dispersions
    roll, pitch, yaw = (math.radians(a) for a in init.euler_deg)
    q = quat_from_euler_rad(roll, pitch, yaw)
    if init.vel_ned_m_s is not None:
        vel_ned = init.vel_ned_m_s
    else:
        if init.vel_body_m_s is not None:
            vel_b = init.vel_body_m_s
        else:
            assert init.speed_m_s is not None and init.alpha_deg is not None  # the schema guarantees it
            alpha = math.radians(init.alpha_deg)
            vel_b = (init.speed_m_s * math.cos(alpha), 0.0, init.speed_m_s * math.sin(alpha))
        rows = rotation_matrix(q)
        vel_ned = (
            sum(rows[0][i] * vel_b[i] for i in range(3)),
            sum(rows[1][i] * vel_b[i] for i in range(3)),
            sum(rows[2][i] * vel_b[i] for i in range(3)),
        )
    # Draw every dispersion, even zero ones, so that one knob does not shift the others' random streams.
    d_pos = rng.normal(0.0, 1.0, 3) * disp.initial_pos_m
    d_vel = rng.normal(0.0, 1.0, 3) * disp.initial_vel_m_s
    d_mass = float(rng.normal(0.0, 1.0)) * disp.initial_mass_kg
    d_wind = float(rng.normal(0.0, 1.0)) * disp.wind_speed_m_s
    d_att_rad = rng.normal(0.0, 1.0, 3) * math.radians(disp.initial_attitude_deg)  # drawn last: the others keep theirs
    mass = max(init.mass_kg + d_mass, mission.vehicle.dry_mass_kg * 1.001)
    state = [0.0] * dx.STATE_SIZE
    state[dx.POS_N] = init.pos_n_m + float(d_pos[0])
    state[dx.POS_E] = init.pos_e_m + float(d_pos[1])
    state[dx.POS_D] = -init.alt_m + float(d_pos[2])
    state[dx.VEL_N] = vel_ned[0] + float(d_vel[0])
    state[dx.VEL_E] = vel_ned[1] + float(d_vel[1])
    state[dx.VEL_D] = vel_ned[2] + float(d_vel[2])
    # The velocity above is the handover's; the stage's real attitude is off it by its small rotation.
    state[dx.Q_W], state[dx.Q_X], state[dx.Q_Y], state[dx.Q_Z] = quat_multiply(q, quat_from_rotation_vector(d_att_rad))
    state[dx.RATE_P], state[dx.RATE_Q], state[dx.RATE_R] = (math.radians(w) for w in init.omega_b_deg_s)
    state[dx.MASS] = mass
    wind = tuple(
        WindPoint(
            alt_m=point.alt_m,
            speed_m_s=max(0.0, point.speed_m_s + d_wind),
            from_direction_deg=point.from_direction_deg,
        )
        for point in mission.environment.wind_profile
    )
    return Dispersed(state=state, wind_profile=wind)
