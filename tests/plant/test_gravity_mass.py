"""Gravity (eq. 17-18), centre of mass and inertia (eq. 37-39, errata end points), mass flow (eq. 11)."""

from __future__ import annotations

import math

import pytest

from booster.mission import Mission
from plant import dynamics as dx
from plant.gravity import gravity_m_s2, gravity_potential_j_kg
from plant.mass_properties import MassModel
from plant.simulation import Plant
from tests.conftest import make_mission

G0 = 9.80665
R = 6_371_000.0


def test_gravity_surface_and_80_km() -> None:
    # Errata: 9.807 m/s^2 at the surface and 9.568 at 80 km (quoted to 3 decimals, so +-0.0005).
    assert gravity_m_s2(0.0, G0, R) == pytest.approx(9.807, abs=5e-4)
    assert gravity_m_s2(80_000.0, G0, R) == pytest.approx(9.568, abs=5e-4)


def test_gravity_is_eq_17_18_written_out() -> None:
    for z in (0.0, 1_000.0, 33_333.0, 150_000.0):
        h = R * z / (R + z)  # eq. 18
        expected = G0 * R**2 / (R + h) ** 2  # eq. 16-17 with GM = g0 R^2
        assert gravity_m_s2(z, G0, R) == pytest.approx(expected, rel=1e-14)


def test_potential_is_the_integral_of_gravity() -> None:
    # Its derivative must be the field (central difference, error ~1e-9 relative at this step).
    for z in (10.0, 40_000.0, 80_000.0):
        dz = 0.5
        slope = (gravity_potential_j_kg(z + dz, G0, R) - gravity_potential_j_kg(z - dz, G0, R)) / (2 * dz)
        assert slope == pytest.approx(gravity_m_s2(z, G0, R), rel=1e-8)


@pytest.fixture
def thesis() -> Mission:
    return make_mission("thesis_openloop")


def test_centre_of_mass_end_points(thesis: Mission) -> None:
    # Errata eq. 37: 16.62 m at m0 = 228,000 kg and 14.90 m at the dry 22,200 kg; the corrected line
    # x_cm = 14.71446064 + 43 / 5,145,000 m.
    model = MassModel(thesis.vehicle)
    assert model.x_cm_m(228_000.0) == pytest.approx(16.62, abs=1e-9)
    assert model.x_cm_m(22_200.0) == pytest.approx(14.90, abs=1e-9)
    for m in (50_000.0, 120_000.0):
        assert model.x_cm_m(m) == pytest.approx(14.71446064 + 43.0 / 5_145_000.0 * m, abs=1e-6)


def test_inertia_at_m0(thesis: Mission) -> None:
    # Errata eq. 39 at m0: I_yy = 3.147e7 kg m^2, I_xx = 3.818e5 kg m^2 (4 significant figures).
    props = MassModel(thesis.vehicle).at(228_000.0)
    assert props.iyy_kg_m2 == pytest.approx(3.147e7, rel=5e-4)
    assert props.ixx_kg_m2 == pytest.approx(3.818e5, rel=5e-4)


def test_mass_flow_follows_isp() -> None:
    # One engine held at full throttle in vacuum-like conditions for 1 s: dm = T / (g0 Isp) = 308.8 kg.
    mission = make_mission(
        "terminal_descent",
        environment__aerodynamics=False,
        environment__wind_profile=[],
        environment__turbulence__w20_m_s=0.0,
        vehicle__engines__ignition_delay_s=0.0,
        vehicle__engines__throttle_rate_per_s=1000.0,
        vehicle__engines__throttle_time_constant_s=1e-4,
    )
    from plant.actuators import ActuatorCommand

    plant = Plant(mission, seed=1)
    cmd = ActuatorCommand(
        throttle=1.0,
        gimbal_pitch_rad=0.0,
        gimbal_yaw_rad=0.0,
        fins_rad=(0.0,) * 4,
        cold_gas=(0.0,) * 4,
        engines=1,
        fins_deploy=False,
        legs_deploy=False,
        separate=True,
        wrench=(0.0,) * 6,
    )
    plant.step_frame(cmd)  # light and spool to full (throttle lag 0.1 ms)
    m0 = plant.state[dx.MASS]
    for _ in range(100):
        plant.step_frame(cmd)
    burnt = m0 - plant.state[dx.MASS]
    expected = 854_000.0 / (G0 * 282.0)
    assert expected == pytest.approx(308.81, abs=0.01)
    assert burnt == pytest.approx(expected, rel=1e-9)
    assert math.isclose(plant.thrust_n(), 854_000.0, rel_tol=1e-9)
