"""RK4 convergence at the missions' physics rates: the stiffest flight condition the FSW meets (dense air,
fins deflected, one engine gimbaled, cold gas firing) integrated at 200 Hz and at 2 kHz agrees to a
centimetre and two hundredths of a degree over 5 s. Actuator lags are discretised exactly elsewhere."""

from __future__ import annotations

import math

from booster.frames import quat_from_euler_rad, thesis_pitch_rad
from plant import dynamics as dx
from plant.dynamics import RigidBodyModel, StepInputs, rk4_step
from tests.conftest import make_mission

INPUTS = StepInputs(
    thrust_n=600_000.0,
    gimbal_pitch_rad=math.radians(2.0),
    gimbal_yaw_rad=math.radians(-1.0),
    fins_rad=(0.1, -0.05, 0.08, 0.0),
    fins_deployed=1.0,
    cold_gas=(0.5, 0.0, -0.2, 0.3),
    wrench_b=(0.0,) * 6,
    wind_ned_m_s=(5.0, 3.0, 0.0),
    disturbance_b_n_m=(0.0, 0.0, 0.0),
)


def _fly(rate_hz: float) -> list[float]:
    model = RigidBodyModel(make_mission("f9_downrange"))
    y = [0.0] * dx.STATE_SIZE
    y[dx.POS_D] = -3000.0
    y[dx.VEL_N], y[dx.VEL_D] = 20.0, 250.0
    y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z] = quat_from_euler_rad(0.0, math.radians(85.0), 0.0)
    y[dx.MASS] = 30_000.0
    h = 1.0 / rate_hz
    for _ in range(round(5.0 * rate_hz)):
        y = rk4_step(model, y, INPUTS, h)
    return y


def test_200_hz_matches_2_khz() -> None:
    coarse, fine = _fly(200.0), _fly(2000.0)
    assert math.dist(coarse[:3], fine[:3]) < 0.05  # 1.0 cm measured, over ~900 m flown: 5 cm allows 5e-5
    pitch = [math.degrees(thesis_pitch_rad((s[dx.Q_W], s[dx.Q_X], s[dx.Q_Y], s[dx.Q_Z]), 0.0)) for s in (coarse, fine)]
    assert abs(pitch[0] - pitch[1]) < 0.05  # 0.017 deg measured
    assert abs(coarse[dx.MASS] - fine[dx.MASS]) < 1e-6
