"""The estimate at separation: while attached, the second stage holds the booster at the handover state, so
every GPS fix measures the same state and the EKF starts from their mean, its sigma falling as 1/sqrt(n)."""

from __future__ import annotations

import math

import numpy as np

from booster.link import mavlink
from fsw.estimator import GpsReading, ImuReading
from fsw.flight_software import FlightSoftware
from fsw.params import ParamStore
from tests.conftest import make_mission

IMU = ImuReading(0.0, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.2, 0.0, 0.4))


def _fix(t_s: float, pos: tuple[float, float, float], vel: tuple[float, float, float]) -> GpsReading:
    return GpsReading(t_s, pos, vel, 1.5, 3.0, 0.05)


def test_attached_fixes_are_averaged_and_sigma_shrinks() -> None:
    fsw = FlightSoftware(make_mission("f9_downrange"), ParamStore())
    rng = np.random.default_rng(3)
    truth_pos = np.array([-340_000.0, 10.0, -80_000.0])
    truth_vel = np.array([1880.0, 0.0, -500.0])
    fixes = []
    for k in range(16):
        pos = truth_pos + rng.normal(0.0, [1.5, 1.5, 3.0])
        vel = truth_vel + rng.normal(0.0, 0.05, 3)
        fixes.append((pos, vel))
        fsw.on_gps(_fix(0.1 * k, (pos[0], pos[1], pos[2]), (vel[0], vel[1], vel[2])))
        fsw.on_imu(IMU, None)
        fsw.task_estimate()
    mean_pos = np.mean([f[0] for f in fixes], axis=0)
    mean_vel = np.mean([f[1] for f in fixes], axis=0)
    np.testing.assert_allclose(fsw.ekf.p, mean_pos, rtol=0, atol=1e-6)
    np.testing.assert_allclose(fsw.ekf.v, mean_vel, rtol=0, atol=1e-9)
    sigma = np.sqrt(np.diag(fsw.ekf.P)[:3])
    np.testing.assert_allclose(sigma, [1.5 / 4.0, 1.5 / 4.0, 3.0 / 4.0], rtol=1e-12)  # sqrt(16) = 4
    # The attitude comes from the upper stage, with its INS's sigma (EKF_HO_ATT_DEG), not from the fixes.
    attitude_sigma = np.sqrt(np.diag(fsw.ekf.P)[6:9])
    np.testing.assert_allclose(attitude_sigma, math.radians(ParamStore()["EKF_HO_ATT_DEG"]), rtol=1e-12)


def test_the_gyros_are_calibrated_against_the_upper_stages_rate_while_attached() -> None:
    """200 attached samples of gyros with a bias (the datasheet's 5e-5 rad/s, and a non-finite one): the filter
    starts from their mean, within 4 sigma of the bias, with the sigma of that mean, 1e-4 / sqrt(199); the
    non-finite sample is left out."""
    mission = make_mission("f9_downrange")
    fsw = FlightSoftware(mission, ParamStore())
    rng = np.random.default_rng(5)
    bias = np.array([5e-5, -3e-5, 4e-5])
    noise = mission.sensors.imu.gyro_noise_rad_s
    for k in range(200):
        gyro = bias + rng.normal(0.0, noise, 3) if k != 50 else np.array([math.nan, 0.0, 0.0])
        fsw.on_imu(ImuReading(0.01 * k, (0.0, 0.0, 0.0), (gyro[0], gyro[1], gyro[2]), (0.2, 0.0, 0.4)), None)
        if k % 10 == 9:  # the last fix comes with the last sample: the start counts all 199 good ones
            fsw.on_gps(_fix(0.01 * k, (-340_000.0, 0.0, -80_000.0), (1880.0, 0.0, -500.0)))
        fsw.task_estimate()
    sigma = noise / math.sqrt(199)
    np.testing.assert_allclose(np.sqrt(np.diag(fsw.ekf.P)[12:15]), sigma, rtol=1e-12)
    assert np.all(np.abs(fsw.ekf.bg - bias) < 4.0 * sigma)


def test_a_non_finite_attached_fix_is_rejected_and_counted() -> None:
    fsw = FlightSoftware(make_mission("f9_downrange"), ParamStore())
    fsw.on_gps(_fix(0.0, (1.0, 2.0, -80_000.0), (1880.0, 0.0, -500.0)))
    fsw.on_imu(IMU, None)
    fsw.task_estimate()
    fsw.on_gps(_fix(0.1, (math.nan, 2.0, -80_000.0), (1880.0, 0.0, -500.0)))
    fsw.on_imu(IMU, None)
    fsw.task_estimate()
    assert fsw.ekf.stats.bad_frames == 1
    np.testing.assert_allclose(fsw.ekf.p, [1.0, 2.0, -80_000.0])
    assert np.all(np.isfinite(fsw.ekf.P))


def test_arming_waits_for_the_handover_to_settle() -> None:
    """EKF_READY_POS_M 1 m against fixes of 3 m vertical sigma: ready at the ninth fix (3 / sqrt(9) = 1), and
    the arm command is answered TEMPORARILY_REJECTED before it."""
    params = ParamStore()
    assert params["EKF_READY_POS_M"] == 1.0
    fsw = FlightSoftware(make_mission("f9_downrange"), params)
    ready = []
    for k in range(10):
        fsw.on_gps(_fix(0.1 * k, (0.0, 0.0, -80_000.0), (1880.0, 0.0, -500.0)))
        fsw.on_imu(IMU, None)
        fsw.task_estimate()
        ready.append(fsw.nav_ready)
        if k == 0:
            assert fsw.arm(True, False).result == mavlink.MAV_RESULT_TEMPORARILY_REJECTED
    assert ready == [False] * 8 + [True, True]
    assert fsw.arm(True, False).result == mavlink.MAV_RESULT_ACCEPTED
