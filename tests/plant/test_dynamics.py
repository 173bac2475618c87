"""Equations of motion: energy with the atmosphere off, an independent integration, and the rotational
invariants with no forces (hypothesis over initial states)."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.integrate import solve_ivp

from booster.frames import quat_from_euler_rad, rotation_matrix
from plant import dynamics as dx
from plant.dynamics import RigidBodyModel, StepInputs, rk4_step
from plant.gravity import gravity_m_s2, gravity_potential_j_kg
from plant.simulation import Plant
from tests.conftest import make_mission

G0, R = 9.80665, 6_371_000.0
NO_INPUTS = StepInputs(
    thrust_n=0.0,
    gimbal_pitch_rad=0.0,
    gimbal_yaw_rad=0.0,
    fins_rad=(0.0,) * 4,
    fins_deployed=0.0,
    cold_gas=(0.0,) * 4,
    wrench_b=(0.0,) * 6,
    wind_ned_m_s=(0.0, 0.0, 0.0),
    disturbance_b_n_m=(0.0, 0.0, 0.0),
)
VACUUM = {
    "environment__aerodynamics": False,
    "initial_state__speed_m_s": None,
    "initial_state__alpha_deg": None,
    "initial_state__vel_ned_m_s": [2000.0, 300.0, -1000.0],
    "simulation__time_limit_s": 200.0,
}


def _energy(y: list[float]) -> float:
    speed_sq = y[dx.VEL_N] ** 2 + y[dx.VEL_E] ** 2 + y[dx.VEL_D] ** 2
    return 0.5 * speed_sq + gravity_potential_j_kg(-y[dx.POS_D], G0, R)


def _fly_vacuum() -> tuple[list[float], list[list[float]]]:
    plant = Plant(make_mission("thesis_openloop", **VACUUM), seed=3)
    from booster.protocol import validate_controls
    from plant.actuators import ActuatorCommand
    from plant.open_loop import scheduled_controls  # separation is commanded from t = 0

    cmd = ActuatorCommand.from_controls(
        validate_controls(scheduled_controls(plant.mission, 0.0), ideal_wrench=False), plant.scaling, False
    )
    start = list(plant.state)
    states = []
    while plant.mission_time_s < 200.0 - 1e-9:
        plant.step_frame(cmd)
        states.append(list(plant.state))
    return start, states


def test_energy_conserved_with_the_atmosphere_off() -> None:
    # A 200 s ballistic arc to 130 km and back; RK4 at 10 ms keeps the specific mechanical energy to
    # far better than the 1e-6 relative the issue asks for (the field varies on a ~1000 s time scale).
    start, states = _fly_vacuum()
    e0 = _energy(start)
    worst = max(abs(_energy(y) - e0) / abs(e0) for y in states)
    assert worst < 1e-6


def test_trajectory_matches_an_independent_integration() -> None:
    # The same point-mass problem (no aero, no thrust, the eq. 17-18 field) integrated by scipy's
    # DOP853 at rtol 1e-12: positions agree to a centimetre after 200 s.
    start, states = _fly_vacuum()

    def rhs(_t: float, s: np.ndarray) -> np.ndarray:
        g = gravity_m_s2(-s[2], G0, R)
        return np.array([s[3], s[4], s[5], 0.0, 0.0, g])

    s0 = np.array(start[:6])
    ref = solve_ivp(rhs, (0.0, 200.0), s0, method="DOP853", rtol=1e-12, atol=1e-9)
    end = states[-1]
    assert math.dist(end[:3], ref.y[:3, -1]) < 0.01
    assert math.dist(end[3:6], ref.y[3:6, -1]) < 1e-4
    # No lateral force at all: the east velocity stays what it was.
    assert end[dx.VEL_E] == 300.0


angles = st.floats(-math.pi, math.pi)
rates = st.floats(-1.0, 1.0)


@settings(max_examples=40, deadline=None)
@given(roll=angles, pitch=st.floats(-1.5, 1.5), yaw=angles, p=rates, q=rates, r=rates)
def test_no_forces_keeps_angular_momentum_and_unit_quaternion(
    roll: float, pitch: float, yaw: float, p: float, q: float, r: float
) -> None:
    # Torque-free rotation of the axisymmetric stage for 5 s at 1 kHz: the inertial angular momentum is
    # conserved to RK4 truncation (~1e-10 relative at these rates) and the quaternion stays unit.
    model = RigidBodyModel(make_mission("thesis_openloop", environment__aerodynamics=False))
    y = [0.0] * dx.STATE_SIZE
    y[dx.POS_D] = -80_000.0
    y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z] = quat_from_euler_rad(roll, pitch, yaw)
    y[dx.RATE_P], y[dx.RATE_Q], y[dx.RATE_R] = p, q, r
    y[dx.MASS] = 150_000.0
    props = model.mass_model.at(y[dx.MASS])
    inertia = (props.ixx_kg_m2, props.iyy_kg_m2, props.iyy_kg_m2)

    def momentum(s: list[float]) -> np.ndarray:
        rows = rotation_matrix((s[dx.Q_W], s[dx.Q_X], s[dx.Q_Y], s[dx.Q_Z]))
        h_b = np.array([inertia[i] * s[dx.RATE_P + i] for i in range(3)])
        return np.array(rows) @ h_b

    h0 = momentum(y)
    for _ in range(5000):
        y = rk4_step(model, y, NO_INPUTS, 1e-3)
    norm = math.sqrt(sum(y[i] ** 2 for i in (dx.Q_W, dx.Q_X, dx.Q_Y, dx.Q_Z)))
    assert abs(norm - 1.0) < 1e-12
    scale = max(float(np.linalg.norm(h0)), 1.0)
    assert float(np.linalg.norm(momentum(y) - h0)) / scale < 1e-8


@settings(max_examples=20, deadline=None)
@given(
    commands=st.lists(
        st.tuples(st.floats(-1.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.0, 1.0), st.booleans()),
        min_size=1,
        max_size=25,
    )
)
def test_the_truth_is_taken_with_the_inputs_the_last_step_held(
    commands: list[tuple[float, float, float, bool]],
) -> None:
    """The frame's truth (loads, specific force for the IMU) reuses the inputs of the frame's last physics step
    instead of building them again: they must be the very inputs a fresh build gives after the step, whatever
    the actuators were told (gimbal, fins, throttle, engines lit or not, separated or still attached)."""
    from booster import protocol as p
    from plant.actuators import ActuatorCommand

    plant = Plant(make_mission("terminal_descent"), seed=5)
    for gimbal, fin, throttle, lit in commands:
        controls = [0.0] * p.N_CHANNELS
        controls[p.Channel.SEPARATION] = 1.0 if lit else 0.0
        controls[p.Channel.GIMBAL_PITCH] = gimbal
        controls[p.Channel.FIN_1] = fin
        controls[p.Channel.THROTTLE] = throttle
        controls[p.Channel.ENGINES] = 1.0 if lit else 0.0
        plant.advance(ActuatorCommand.from_controls(controls, plant.scaling, plant.ideal_wrench))
        held = plant._held_inputs
        assert held is None or held == plant._inputs()
        if not plant.actuators.separated:
            assert held is None  # nothing stepped: the truth builds its own
        elif plant.finished is None:
            assert held is not None
        plant.observe()


@settings(max_examples=10, deadline=None)
@given(separate_at=st.integers(0, 12), fins=st.lists(st.floats(-1.0, 1.0), min_size=30, max_size=30))
def test_preparing_the_next_frames_wind_early_leaves_the_flight_the_same(separate_at: int, fins: list[float]) -> None:
    """A HIL server computes the next step's wind while it waits for the answer (`prepare_next_frame`): with
    turbulence on, through the separation, the states are the same to the bit as a plant that never does."""
    from booster import protocol as p
    from plant.actuators import ActuatorCommand

    mission = make_mission("terminal_descent")
    early, plain = Plant(mission, seed=7), Plant(mission, seed=7)
    winds = set()
    for frame, fin in enumerate(fins):
        controls = [0.0] * p.N_CHANNELS
        controls[p.Channel.SEPARATION] = 1.0 if frame >= separate_at else 0.0
        controls[p.Channel.FIN_1] = fin
        for plant in (early, plain):
            plant.advance(ActuatorCommand.from_controls(controls, plant.scaling, plant.ideal_wrench))
            plant.observe()
        early.prepare_next_frame()
        winds.add(early._next_wind)
        assert early.state == plain.state, frame
    assert len(winds - {None}) == len(fins) - separate_at  # turbulence on: each separated frame its own wind
