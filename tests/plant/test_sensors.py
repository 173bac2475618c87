"""Tests for plant.sensors: geodetic mapping, ISA pressure altitude, IMU/baro/GPS/radar models, scheduling."""

from __future__ import annotations

import itertools
import math
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.frames import geodetic_to_ned, ned_to_geodetic, quat_multiply
from booster.mission import Barometer, GeoReference, Gps, Imu, RadarAltimeter, Sensors
from plant.sensors import (
    EARTH_RADIUS_M,
    SensorFrame,
    SensorSuite,
    SensorTruth,
    Vec3,
    pressure_altitude_m,
)

Quat = tuple[float, float, float, float]
FRAME_HZ = 100.0
REF = GeoReference(lat_deg=28.5, lon_deg=-80.6, alt_m=3.0)
IDENTITY: Quat = (1.0, 0.0, 0.0, 0.0)


def _q_axis_angle(axis: Vec3, angle_rad: float) -> Quat:
    ax, ay, az = axis
    norm = math.sqrt(ax * ax + ay * ay + az * az)
    s = math.sin(0.5 * angle_rad) / norm
    return (math.cos(0.5 * angle_rad), s * ax, s * ay, s * az)


NOSE_UP: Quat = _q_axis_angle((0.0, 1.0, 0.0), math.pi / 2)  # pitch +90 deg: engines (body -x) point down


def _tilted(tilt_rad: float, azimuth_rad: float) -> Quat:
    """Nose-up attitude tilted by `tilt_rad` about the horizontal NED axis at `azimuth_rad` from north."""
    return quat_multiply(_q_axis_angle((math.cos(azimuth_rad), math.sin(azimuth_rad), 0.0), tilt_rad), NOSE_UP)


def _config(
    imu: dict[str, Any] | None = None,
    gps: dict[str, Any] | None = None,
    baro: dict[str, Any] | None = None,
    radar: dict[str, Any] | None = None,
    magnetic_field_ned_gauss: Vec3 = (0.22, 0.0, 0.42),
) -> Sensors:
    """Noise-free sensors at modest rates, with fields overridden per test."""
    imu_fields: dict[str, Any] = {
        "accel_noise_m_s2": 0.0,
        "accel_bias_m_s2": 0.0,
        "accel_bias_walk_m_s2_sqrt_s": 0.0,
        "gyro_noise_rad_s": 0.0,
        "gyro_bias_rad_s": 0.0,
        "gyro_bias_walk_rad_s_sqrt_s": 0.0,
    }
    gps_fields: dict[str, Any] = {
        "rate_hz": 10.0,
        "pos_noise_h_m": 0.0,
        "pos_noise_v_m": 0.0,
        "vel_noise_m_s": 0.0,
        "latency_s": 0.0,
    }
    baro_fields: dict[str, Any] = {"rate_hz": 25.0, "noise_pa": 0.0, "bias_pa": 0.0, "latency_s": 0.0}
    radar_fields: dict[str, Any] = {
        "rate_hz": 100.0,
        "noise_m": 0.0,
        "max_range_m": 600.0,
        "max_tilt_deg": 30.0,
        "latency_s": 0.0,
    }
    return Sensors(
        imu=Imu(**(imu_fields | (imu or {}))),
        gps=Gps(**(gps_fields | (gps or {}))),
        barometer=Barometer(**(baro_fields | (baro or {}))),
        radar_altimeter=RadarAltimeter(**(radar_fields | (radar or {}))),
        reference=REF,
        magnetic_field_ned_gauss=magnetic_field_ned_gauss,
    )


def _noisy_config() -> Sensors:
    return _config(
        imu={
            "accel_noise_m_s2": 0.05,
            "accel_bias_m_s2": 0.02,
            "accel_bias_walk_m_s2_sqrt_s": 0.001,
            "gyro_noise_rad_s": 0.001,
            "gyro_bias_rad_s": 0.0005,
            "gyro_bias_walk_rad_s_sqrt_s": 1e-5,
            "latency_s": 0.01,
        },
        gps={"pos_noise_h_m": 1.5, "pos_noise_v_m": 3.0, "vel_noise_m_s": 0.1, "latency_s": 0.1},
        baro={"rate_hz": 50.0, "noise_pa": 2.0, "bias_pa": 20.0, "latency_s": 0.02},
        radar={"rate_hz": 20.0, "noise_m": 0.1, "latency_s": 0.01},
    )


def _truth(
    t_s: float,
    pos_ned_m: Vec3 = (0.0, 0.0, -100.0),
    vel_ned_m_s: Vec3 = (0.0, 0.0, 0.0),
    q_wxyz: Quat = NOSE_UP,
    omega_b_rad_s: Vec3 = (0.0, 0.0, 0.0),
    specific_force_b_m_s2: Vec3 = (9.80665, 0.0, 0.0),
    pressure_pa: float = 100_000.0,
    temperature_k: float = 288.0,
) -> SensorTruth:
    return SensorTruth(
        t_s, pos_ned_m, vel_ned_m_s, q_wxyz, omega_b_rad_s, specific_force_b_m_s2, pressure_pa, temperature_k
    )


def _suite(config: Sensors, seed: int = 7) -> SensorSuite:
    return SensorSuite(config, FRAME_HZ, np.random.default_rng(seed))


def _run(suite: SensorSuite, n_frames: int, **truth: Any) -> list[SensorFrame]:
    return [suite.sample(_truth(k / FRAME_HZ, **truth)) for k in range(n_frames)]


# ---------------------------------------------------------------------------------------------
# Geodetic mapping
# ---------------------------------------------------------------------------------------------

_OFFSET_M = st.floats(-1.0e6, 1.0e6, allow_nan=False)


@settings(max_examples=300, deadline=None)
@given(
    n_m=_OFFSET_M,
    e_m=_OFFSET_M,
    d_m=_OFFSET_M,
    lat0=st.floats(-80.0, 80.0),
    lon0=st.floats(-180.0, 180.0),
    alt0=st.floats(-500.0, 5000.0),
)
def test_geodetic_round_trip(n_m: float, e_m: float, d_m: float, lat0: float, lon0: float, alt0: float) -> None:
    ref = GeoReference(lat_deg=lat0, lon_deg=lon0, alt_m=alt0)
    lat, lon, alt = ned_to_geodetic((n_m, e_m, d_m), ref)
    assert -180.0 <= lon < 180.0  # wrapped, also across the antimeridian
    back = geodetic_to_ned(lat, lon, alt, ref)
    # Degrees near 90 carry ~1e-14 deg of rounding = ~1e-9 m; 1e-6 m leaves room but catches any
    # formula mismatch (a wrong cos(lat) factor alone is metres off).
    for got, want in zip(back, (n_m, e_m, d_m), strict=True):
        assert abs(got - want) < 1e-6


@pytest.mark.parametrize("lat0", [-60.0, 0.0, 28.5, 75.0])
def test_one_degree_of_latitude_is_r_pi_over_180_north(lat0: float) -> None:
    ref = GeoReference(lat_deg=lat0, lon_deg=10.0, alt_m=0.0)
    metres_per_deg = EARTH_RADIUS_M * math.pi / 180.0  # 111_194.9 m
    n_m, e_m, d_m = geodetic_to_ned(lat0 + 1.0, 10.0, 0.0, ref)
    assert abs(n_m - metres_per_deg) < 1e-6
    assert abs(e_m) < 1e-9 and abs(d_m) < 1e-9
    lat, lon, alt = ned_to_geodetic((metres_per_deg, 0.0, 0.0), ref)
    assert abs(lat - (lat0 + 1.0)) < 1e-11 and abs(lon - 10.0) < 1e-11 and alt == 0.0


def test_longitude_scales_with_cos_latitude_and_radius_is_used() -> None:
    ref = GeoReference(lat_deg=60.0, lon_deg=0.0, alt_m=0.0)
    radius_m = 6_378_137.0
    _, e_m, _ = geodetic_to_ned(60.0, 1.0, 0.0, ref, earth_radius_m=radius_m)
    # cos(60 deg) = 0.5: a degree of longitude is half a degree of latitude there.
    assert abs(e_m - 0.5 * radius_m * math.pi / 180.0) < 1e-6


def test_altitude_is_reference_minus_down_and_longitude_wraps() -> None:
    ref = GeoReference(lat_deg=10.0, lon_deg=179.9, alt_m=12.0)
    lat, lon, alt = ned_to_geodetic((0.0, 50_000.0, -100.0), ref)
    assert alt == 112.0
    assert lat == 10.0
    # 50 km east at lat 10 is ~0.4566 deg: past the antimeridian, so about -179.64.
    expected_lon = 179.9 + math.degrees(50_000.0 / (EARTH_RADIUS_M * math.cos(math.radians(10.0)))) - 360.0
    assert abs(lon - expected_lon) < 1e-9


# ---------------------------------------------------------------------------------------------
# Pressure altitude
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("pressure_pa", "alt_m"),
    [(101_325.0, 0.0), (22_632.0, 11_000.0), (5_474.9, 20_000.0), (868.02, 32_000.0)],
)
def test_pressure_altitude_table_points(pressure_pa: float, alt_m: float) -> None:
    # US76 table pressures are rounded to ~5 significant digits here; near 11 km dh/dp = -H/p
    # ~ -0.28 m/Pa, so 0.06 Pa of rounding is < 0.02 m. 1 m is the brief's tolerance.
    assert abs(pressure_altitude_m(pressure_pa) - alt_m) < 1.0


def _isa_pressure_pa(h_m: float) -> float:
    """Independent forward ISA (geopotential), with the published US76 base pressures."""
    g, r = 9.80665, 287.05287
    layers = [  # base altitude, base temperature, base pressure, lapse
        (32_000.0, 228.65, 868.0187, 0.0028),
        (20_000.0, 216.65, 5474.889, 0.001),
        (11_000.0, 216.65, 22632.06, 0.0),
        (-math.inf, 288.15, 101325.0, -0.0065),
    ]
    for h_b, t_b, p_b, lapse in layers:
        if h_m >= h_b:
            if h_b == -math.inf:
                h_b = 0.0
            if lapse == 0.0:
                return p_b * math.exp(-g * (h_m - h_b) / (r * t_b))
            return p_b * (1.0 + lapse * (h_m - h_b) / t_b) ** (-g / (r * lapse))
    raise AssertionError("unreachable")


@settings(max_examples=300, deadline=None)
@given(h_m=st.floats(-1000.0, 47_000.0))
def test_pressure_altitude_inverts_forward_isa(h_m: float) -> None:
    # The published base pressures have 7 significant digits (relative 1e-7 -> ~1 mm of altitude at
    # a 7 km scale height); 0.05 m is far below any layer mistake (a wrong lapse is tens of metres).
    assert abs(pressure_altitude_m(_isa_pressure_pa(h_m)) - h_m) < 0.05


def test_pressure_altitude_is_monotonic_and_rejects_nonpositive() -> None:
    pressures = np.geomspace(120_000.0, 10.0, 2000).tolist()
    alts = [pressure_altitude_m(p) for p in pressures]
    assert all(b > a for a, b in itertools.pairwise(alts))
    for bad in (0.0, -1.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="pressure_pa"):
            pressure_altitude_m(bad)


# ---------------------------------------------------------------------------------------------
# IMU
# ---------------------------------------------------------------------------------------------

N_STATS = 20_000


def test_accel_and_gyro_white_noise_statistics() -> None:
    sigma_a, sigma_g = 0.05, 0.002
    suite = _suite(_config(imu={"accel_noise_m_s2": sigma_a, "gyro_noise_rad_s": sigma_g}), seed=11)
    sf: Vec3 = (1.0, 2.0, -9.8)
    omega: Vec3 = (0.1, -0.2, 0.3)
    frames = _run(suite, N_STATS, specific_force_b_m_s2=sf, omega_b_rad_s=omega)
    accel_err = np.array([f.imu.accel_b_m_s2 for f in frames]) - np.array(sf)
    gyro_err = np.array([f.imu.gyro_b_rad_s for f in frames]) - np.array(omega)
    for err, sigma in ((accel_err, sigma_a), (gyro_err, sigma_g)):
        # Mean: standard error sigma / sqrt(N) (0.7 % of sigma); 5 of them is a ~6e-7 false-alarm
        # chance per axis for an unlucky seed, yet catches a bias of 4 % of sigma.
        assert np.all(np.abs(err.mean(axis=0)) < 5.0 * sigma / math.sqrt(N_STATS))
        # Std: standard error ~ sigma / sqrt(2N) (0.5 %); 3 % is 6 of them and still catches
        # sigma * sqrt(dt), variance-for-sigma or a doubled draw.
        assert np.all(np.abs(err.std(axis=0, ddof=1) / sigma - 1.0) < 0.03)
        # White: lag-1 autocorrelation and cross-axis correlation have standard error 1 / sqrt(N).
        for axis in range(3):
            x = err[:, axis]
            assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 5.0 / math.sqrt(N_STATS)
        corr = np.corrcoef(err.T)
        assert np.all(np.abs(corr[np.triu_indices(3, 1)]) < 5.0 / math.sqrt(N_STATS))
    # Accel and gyro noise must not reuse the same draws.
    assert abs(np.corrcoef(accel_err[:, 0], gyro_err[:, 0])[0, 1]) < 5.0 / math.sqrt(N_STATS)


def test_bias_is_constant_without_walk() -> None:
    suite = _suite(_config(imu={"accel_bias_m_s2": 0.1, "gyro_bias_rad_s": 0.01}), seed=3)
    sf: Vec3 = (9.8, 0.0, 0.0)
    frames = _run(suite, 1000, specific_force_b_m_s2=sf, omega_b_rad_s=(0.0, 0.0, 0.0))
    accel_bias = [tuple(a - s for a, s in zip(f.imu.accel_b_m_s2, sf, strict=True)) for f in frames]
    gyro_bias = [f.imu.gyro_b_rad_s for f in frames]
    assert all(b == accel_bias[0] for b in accel_bias)  # exactly: nothing is added when walk and noise are 0
    assert all(b == gyro_bias[0] for b in gyro_bias)
    assert all(b != 0.0 for b in accel_bias[0] + gyro_bias[0])
    assert len(set(accel_bias[0])) == 3  # drawn per axis


def test_turn_on_bias_sigma_across_seeds() -> None:
    sigma = 0.1
    config = _config(imu={"accel_bias_m_s2": sigma})
    biases = [
        _suite(config, seed).sample(_truth(0.0, specific_force_b_m_s2=(0.0, 0.0, 0.0))).imu.accel_b_m_s2
        for seed in range(400)
    ]
    # 1200 draws: standard error of the std ~ 2 %, so 10 % (5 of them) still catches a wrong scale.
    assert abs(float(np.std(biases, ddof=1)) / sigma - 1.0) < 0.10


def test_bias_random_walk_scales_with_sqrt_dt() -> None:
    walk = 0.01  # m/s^2/sqrt(s)
    suite = _suite(_config(imu={"accel_bias_walk_m_s2_sqrt_s": walk}), seed=5)
    frames = _run(suite, N_STATS, specific_force_b_m_s2=(0.0, 0.0, 0.0))
    accel = np.array([f.imu.accel_b_m_s2 for f in frames])
    assert np.all(accel[0] == 0.0)  # zero turn-on bias: the walk starts after the first sample
    steps = np.diff(accel, axis=0)
    # 60,000 steps: standard error of the std ~ 0.3 %; 2 % catches walk * dt or walk alone (10x).
    assert abs(float(steps.std()) / (walk * math.sqrt(1.0 / FRAME_HZ)) - 1.0) < 0.02


@pytest.mark.parametrize(
    ("q_wxyz", "expected_gauss"),
    [
        (IDENTITY, (0.22, 0.0, 0.42)),
        # Yaw +90: nose east, right wing south, so north is body -y.
        (_q_axis_angle((0.0, 0.0, 1.0), math.pi / 2), (0.0, -0.22, 0.42)),
        # Pitch +90: nose up (field's down part is along -x), belly north.
        (NOSE_UP, (-0.42, 0.0, 0.22)),
        # Same yaw with a non-unit quaternion: the rotation must not scale the field.
        (tuple(2.0 * c for c in _q_axis_angle((0.0, 0.0, 1.0), math.pi / 2)), (0.0, -0.22, 0.42)),
    ],
)
def test_magnetometer_rotates_with_attitude(q_wxyz: Quat, expected_gauss: Vec3) -> None:
    suite = _suite(_config())
    for frame in _run(suite, 50, q_wxyz=q_wxyz):
        # Noise is 0.002 gauss per axis: 0.01 is 5 sigma, while a sign or axis error is >= 0.2.
        for got, want in zip(frame.imu.mag_b_gauss, expected_gauss, strict=True):
            assert abs(got - want) < 0.01


_UNIT_QUATS = st.tuples(*(st.floats(-1.0, 1.0) for _ in range(4))).filter(lambda q: sum(c * c for c in q) > 0.01)


@settings(max_examples=100, deadline=None)
@given(q_raw=_UNIT_QUATS)
def test_magnetometer_matches_quaternion_conjugation(q_raw: Quat) -> None:
    # Independent rotation: v_b = q* (0, v_n) q for the body-to-NED q, on a field with all three parts.
    norm = math.sqrt(sum(c * c for c in q_raw))
    q = (q_raw[0] / norm, q_raw[1] / norm, q_raw[2] / norm, q_raw[3] / norm)
    field_ned: Vec3 = (0.2, -0.15, 0.4)
    config = _config(magnetic_field_ned_gauss=field_ned)
    mag = _suite(config).sample(_truth(0.0, q_wxyz=q_raw)).imu.mag_b_gauss
    conj = (q[0], -q[1], -q[2], -q[3])
    expected = quat_multiply(quat_multiply(conj, (0.0, *field_ned)), q)[1:]
    for got, want in zip(mag, expected, strict=True):
        assert abs(got - want) < 0.01  # 5 sigma of the 0.002 gauss noise


# ---------------------------------------------------------------------------------------------
# Barometer and GPS noise
# ---------------------------------------------------------------------------------------------


def test_baro_bias_is_constant_and_noise_has_its_sigma() -> None:
    truth_pa = 90_000.0
    biased = _run(_suite(_config(baro={"rate_hz": FRAME_HZ, "bias_pa": 20.0}), seed=1), 200, pressure_pa=truth_pa)
    errors = {f.baro.pressure_pa - truth_pa for f in biased if f.baro is not None}
    assert len(errors) == 1  # one turn-on draw, no walk
    assert 0.0 < abs(errors.pop()) < 100.0  # non-zero, within 5 sigma of 20 Pa
    sigma = 2.0
    noisy = _run(_suite(_config(baro={"rate_hz": FRAME_HZ, "noise_pa": sigma}), seed=2), 4000, pressure_pa=truth_pa)
    pressures = np.array([f.baro.pressure_pa for f in noisy if f.baro is not None])
    assert len(pressures) == 4000
    # 4000 draws: standard errors 0.032 Pa (mean) and 1.1 % (std); 5 and 9 of them.
    assert abs(float(pressures.mean()) - truth_pa) < 5.0 * sigma / math.sqrt(4000)
    assert abs(float(pressures.std(ddof=1)) / sigma - 1.0) < 0.10
    for f in noisy[:50]:
        assert f.baro is not None
        assert f.baro.pressure_alt_m == pressure_altitude_m(f.baro.pressure_pa)  # of the measured pressure


def test_gps_noise_per_axis_and_reported_accuracies() -> None:
    sigma_h, sigma_v, sigma_vel = 1.5, 3.0, 0.1
    config = _config(
        gps={
            "rate_hz": FRAME_HZ,
            "pos_noise_h_m": sigma_h,
            "pos_noise_v_m": sigma_v,
            "vel_noise_m_s": sigma_vel,
        }
    )
    pos: Vec3 = (100.0, -50.0, -200.0)
    vel: Vec3 = (1.0, 2.0, 30.0)
    frames = _run(_suite(config, seed=4), 4000, pos_ned_m=pos, vel_ned_m_s=vel)
    fixes = [f.gps for f in frames if f.gps is not None]
    assert len(fixes) == 4000
    pos_err = np.array([geodetic_to_ned(g.lat_deg, g.lon_deg, g.alt_m, REF) for g in fixes]) - np.array(pos)
    vel_err = np.array([g.vel_ned_m_s for g in fixes]) - np.array(vel)
    # 4000 draws per axis: the std's standard error is 1.1 %, so 10 % still separates h from v (2x).
    for err, sigmas in ((pos_err, (sigma_h, sigma_h, sigma_v)), (vel_err, (sigma_vel,) * 3)):
        assert np.all(np.abs(err.std(axis=0, ddof=1) / np.array(sigmas) - 1.0) < 0.10)
        assert np.all(np.abs(err.mean(axis=0)) < 5.0 * np.array(sigmas) / math.sqrt(4000))
        assert abs(np.corrcoef(err[:-1, 0], err[1:, 0])[0, 1]) < 5.0 / math.sqrt(4000)  # white
    # Independent axes: no two of the six error channels may share draws (standard error 1/sqrt(N)).
    corr = np.corrcoef(np.hstack((pos_err, vel_err)).T)
    assert np.all(np.abs(corr[np.triu_indices(6, 1)]) < 5.0 / math.sqrt(4000))
    assert all((g.eph_m, g.epv_m, g.speed_accuracy_m_s) == (sigma_h, sigma_v, sigma_vel) for g in fixes)


# ---------------------------------------------------------------------------------------------
# Rates and latency
# ---------------------------------------------------------------------------------------------


def test_gps_rate_and_latency() -> None:
    suite = _suite(_config(gps={"rate_hz": 10.0, "latency_s": 0.05}))
    delivered = []
    for k in range(100):
        t_s = k / FRAME_HZ
        frame = suite.sample(_truth(t_s, pos_ned_m=(10.0 * t_s, 0.0, -100.0), vel_ned_m_s=(10.0, 0.0, 0.0)))
        if frame.gps is not None:
            delivered.append((k, frame.gps))
    # Measured at frames 0, 10, ..., 90; delivered 5 frames later (the one at 95 lands at 95).
    assert [k for k, _ in delivered] == list(range(5, 100, 10))
    for k, gps in delivered:
        assert gps.t_s == (k - 5) / FRAME_HZ
        n_m, _, _ = geodetic_to_ned(gps.lat_deg, gps.lon_deg, gps.alt_m, REF)
        assert abs(n_m - 10.0 * gps.t_s) < 1e-6  # the position at validity, not at delivery
        assert gps.satellites == 12


def test_baro_rate_and_latency() -> None:
    suite = _suite(_config(baro={"rate_hz": 25.0, "latency_s": 0.02}))
    delivered = []
    for k in range(40):
        t_s = k / FRAME_HZ
        frame = suite.sample(_truth(t_s, pressure_pa=100_000.0 - 100.0 * t_s, temperature_k=280.0 + t_s))
        if frame.baro is not None:
            delivered.append((k, frame.baro))
    assert [k for k, _ in delivered] == list(range(2, 40, 4))
    for k, baro in delivered:
        assert baro.t_s == (k - 2) / FRAME_HZ
        assert baro.pressure_pa == 100_000.0 - 100.0 * baro.t_s
        assert baro.temperature_k == 280.0 + baro.t_s
        assert baro.pressure_alt_m == pressure_altitude_m(baro.pressure_pa)


def test_radar_and_imu_latency() -> None:
    suite = _suite(_config(imu={"latency_s": 0.03}, radar={"rate_hz": 20.0, "latency_s": 0.0}))
    frames = _run(suite, 30)
    radar_frames = [k for k, f in enumerate(frames) if f.radar is not None]
    assert radar_frames == list(range(0, 30, 5))  # zero latency: delivered in the frame measured
    assert all(frames[k].radar.t_s == k / FRAME_HZ for k in radar_frames)  # type: ignore[union-attr]
    # IMU every frame, 3 frames late; the first measurement stands in until then.
    assert [f.imu.t_s for f in frames] == [max(0, k - 3) / FRAME_HZ for k in range(30)]


def test_rates_and_latencies_round_to_whole_frames() -> None:
    # 30 Hz at 100 Hz frames: every 3.33 -> 3 frames (33.3 Hz effective); 60 Hz: 1.67 -> 2 frames.
    frames = _run(_suite(_config(gps={"rate_hz": 30.0})), 30)
    assert [k for k, f in enumerate(frames) if f.gps is not None] == list(range(0, 30, 3))
    frames = _run(_suite(_config(gps={"rate_hz": 60.0}, baro={"rate_hz": 40.0, "latency_s": 0.047})), 30)
    assert [k for k, f in enumerate(frames) if f.gps is not None] == list(range(0, 30, 2))
    # 40 Hz: 2.5 frames rounds half up to 3; 47 ms of latency is 4.7 -> 5 frames.
    assert [k for k, f in enumerate(frames) if f.baro is not None] == list(range(5, 30, 3))
    # Equal to the frame rate: every frame.
    frames = _run(_suite(_config(baro={"rate_hz": FRAME_HZ})), 10)
    assert all(f.baro is not None for f in frames)


@pytest.mark.parametrize("name", ["gps", "barometer", "radar_altimeter"])
def test_rate_above_frame_rate_is_an_error(name: str) -> None:
    too_fast = {"rate_hz": 100.5}  # just above the 100 Hz frame rate
    config = {
        "gps": _config(gps=too_fast),
        "barometer": _config(baro=too_fast),
        "radar_altimeter": _config(radar=too_fast),
    }[name]
    with pytest.raises(ValueError, match=name):
        _suite(config)


# ---------------------------------------------------------------------------------------------
# Radar altimeter
# ---------------------------------------------------------------------------------------------


def _radar_once(config: Sensors, alt_m: float, q_wxyz: Quat) -> Any:
    return _suite(config).sample(_truth(0.0, pos_ned_m=(3.0, -4.0, -alt_m), q_wxyz=q_wxyz)).radar


@settings(max_examples=200, deadline=None)
@given(
    tilt_deg=st.floats(0.0, 29.9),
    azimuth_deg=st.floats(0.0, 360.0),
    alt_m=st.floats(0.0, 500.0),
)
def test_radar_slant_range_geometry(tilt_deg: float, azimuth_deg: float, alt_m: float) -> None:
    radar = _radar_once(_config(), alt_m, _tilted(math.radians(tilt_deg), math.radians(azimuth_deg)))
    assert radar is not None  # <= 500 / cos(29.9 deg) = 577 m < 600 m max range
    # Noise-free: only rounding in the quaternion products, relative ~1e-15.
    assert abs(radar.range_m - alt_m / math.cos(math.radians(tilt_deg))) < 1e-9
    assert radar.max_range_m == 600.0


def test_radar_none_beyond_tilt() -> None:
    config = _config()  # max tilt 30 deg
    assert _radar_once(config, 100.0, _tilted(math.radians(29.0), 1.0)) is not None
    assert _radar_once(config, 100.0, _tilted(math.radians(31.0), 1.0)) is None
    assert _radar_once(config, 100.0, IDENTITY) is None  # horizontal
    assert _radar_once(config, 100.0, _tilted(math.pi, 0.0)) is None  # nose down: looks at the sky


def test_radar_none_beyond_range() -> None:
    config = _config()  # max range 600 m
    assert _radar_once(config, 599.0, NOSE_UP) is not None
    assert _radar_once(config, 601.0, NOSE_UP) is None
    # 550 m altitude at 29 deg is a 629 m slant range: out of range although the altitude is not.
    assert _radar_once(config, 550.0, _tilted(math.radians(29.0), 0.0)) is None
    assert _radar_once(config, -1.0, NOSE_UP) is None  # below the ground plane


def test_radar_noise_when_in_range() -> None:
    sigma = 0.1
    tilt = math.radians(20.0)
    suite = _suite(_config(radar={"noise_m": sigma}), seed=13)
    frames = _run(suite, 2000, pos_ned_m=(0.0, 0.0, -100.0), q_wxyz=_tilted(tilt, 2.0))
    ranges = np.array([f.radar.range_m for f in frames if f.radar is not None])
    assert len(ranges) == 2000
    expected = 100.0 / math.cos(tilt)
    assert np.all(np.abs(ranges - expected) < 5.0 * sigma)  # any single reading within 5 sigma
    # Mean: standard error sigma / sqrt(2000) = 0.0022 m, 5 of them; std within 10 % (6.3 SE).
    assert abs(float(ranges.mean()) - expected) < 5.0 * sigma / math.sqrt(2000)
    assert abs(float(ranges.std(ddof=1)) / sigma - 1.0) < 0.10


# ---------------------------------------------------------------------------------------------
# Determinism
# ---------------------------------------------------------------------------------------------


def _moving_truth(k: int) -> SensorTruth:
    """A descending, slowly tilting vehicle at frame k, so every sensor delivers."""
    return _truth(
        k / FRAME_HZ,
        pos_ned_m=(5.0, -2.0, -300.0 + 0.2 * k),
        vel_ned_m_s=(0.5, 0.1, 20.0),
        q_wxyz=_tilted(0.01 * k % 0.6, 0.3),
        pressure_pa=97_000.0 + 2.0 * k,
    )


def _noisy_run(suite: SensorSuite, n_frames: int = 1000) -> list[SensorFrame]:
    return [suite.sample(_moving_truth(k)) for k in range(n_frames)]


def test_same_seed_gives_identical_frames() -> None:
    config = _noisy_config()
    a = _noisy_run(SensorSuite(config, FRAME_HZ, np.random.default_rng(2024)))
    b = _noisy_run(SensorSuite(config, FRAME_HZ, np.random.default_rng(2024)))
    assert a == b  # exact float equality, field by field
    assert any(f.gps is not None for f in a) and any(f.baro is not None for f in a)
    assert any(f.radar is not None for f in a)
    c = _noisy_run(SensorSuite(config, FRAME_HZ, np.random.default_rng(2025)))
    assert c != a


def test_passed_generator_is_only_used_at_construction() -> None:
    config = _noisy_config()
    reference = _noisy_run(SensorSuite(config, FRAME_HZ, np.random.default_rng(9)), 300)
    rng = np.random.default_rng(9)
    suite = SensorSuite(config, FRAME_HZ, rng)
    frames = []
    for k in range(300):
        rng.standard_normal(7)  # another consumer of the same generator between frames
        frames.append(suite.sample(_moving_truth(k)))
    assert frames == reference
