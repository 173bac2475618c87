"""The state at separation: the handover attitude's dispersion, and the rotation-vector quaternion it uses."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.frames import quat_from_euler_rad, quat_from_rotation_vector, quat_multiply, rotation_matrix
from plant import dynamics as dx
from plant.initial_state import initial_state
from tests.conftest import make_mission

AXIS = st.floats(-1.0, 1.0)


@settings(max_examples=100, deadline=None)
@given(x=AXIS, y=AXIS, z=AXIS, angle=st.floats(0.0, 3.0))
def test_rotation_vector_quaternion_turns_about_its_axis(x: float, y: float, z: float, angle: float) -> None:
    """Unit norm; its rotation matrix leaves the axis alone and turns a perpendicular vector by the angle."""
    axis = np.array([x, y, z])
    if np.linalg.norm(axis) < 1e-3:
        axis = np.array([0.0, 0.0, 1.0])
    axis /= np.linalg.norm(axis)
    q = quat_from_rotation_vector(axis * angle)
    assert math.isclose(sum(c * c for c in q), 1.0, abs_tol=1e-12)
    R = np.array(rotation_matrix(q))
    np.testing.assert_allclose(R @ axis, axis, atol=1e-12)
    perpendicular = np.cross(axis, [1.0, 0.0, 0.0] if abs(axis[0]) < 0.9 else [0.0, 1.0, 0.0])
    perpendicular /= np.linalg.norm(perpendicular)
    assert math.isclose(float(perpendicular @ R @ perpendicular), math.cos(angle), abs_tol=1e-12)


def _attitude_offsets_deg(sigma_deg: float, seeds: range) -> np.ndarray:
    """Per seed, the rotation (body axes, deg) from the handover attitude to the stage's."""
    mission = make_mission("f9_downrange", dispersions__initial_attitude_deg=sigma_deg)
    roll, pitch, yaw = (math.radians(a) for a in mission.initial_state.euler_deg)
    handover = quat_from_euler_rad(roll, pitch, yaw)
    inverse = (handover[0], -handover[1], -handover[2], -handover[3])
    offsets = []
    for seed in seeds:
        y = initial_state(mission, np.random.default_rng(seed)).state
        w, qx, qy, qz = quat_multiply(inverse, (y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z]))
        half = math.atan2(math.sqrt(qx * qx + qy * qy + qz * qz), w)
        scale = 2.0 * half / math.sin(half) if half > 1e-12 else 2.0
        offsets.append(np.degrees(np.array([qx, qy, qz]) * scale))
    return np.array(offsets)


def test_the_attitude_disperses_about_the_handover_with_its_sigma() -> None:
    """Over 400 seeds each body axis is off by about the configured 1-sigma: the sample deviation of 400 normal
    draws lies within 10 % of sigma with odds better than 99 %, the mean within 3 sigma / sqrt(400)."""
    offsets = _attitude_offsets_deg(0.1, range(400))
    np.testing.assert_allclose(offsets.std(axis=0), 0.1, rtol=0.1)
    assert np.all(np.abs(offsets.mean(axis=0)) < 3.0 * 0.1 / math.sqrt(400))


def test_no_attitude_dispersion_keeps_the_handover_and_the_other_draws() -> None:
    """Zero sigma is the handover attitude exactly; the attitude is drawn last, so position, velocity and mass
    draw the same numbers whatever its sigma."""
    np.testing.assert_allclose(_attitude_offsets_deg(0.0, range(5)), 0.0, atol=1e-12)
    still = make_mission("f9_downrange", dispersions__initial_attitude_deg=0.0)
    moved = make_mission("f9_downrange", dispersions__initial_attitude_deg=0.5)
    a = initial_state(still, np.random.default_rng(7)).state
    b = initial_state(moved, np.random.default_rng(7)).state
    for index in (dx.POS_N, dx.POS_E, dx.POS_D, dx.VEL_N, dx.VEL_E, dx.VEL_D, dx.MASS):
        assert a[index] == b[index]
