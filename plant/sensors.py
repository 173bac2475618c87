"""Sensor models for the plant: IMU (accelerometer, gyro, magnetometer), barometer, GPS and radar altimeter.

Frames: local flat-Earth NED with the origin at the landing target on the surface (altitude = -pos_d);
body axes FRD (x nose, y right, z down); quaternions body-to-NED, scalar first (w, x, y, z). SI units,
except latitude/longitude in degrees and the magnetic field in gauss.

Pure computation: no I/O, no clocks, no global random state. `SensorSuite` takes a seeded
``numpy.random.Generator`` and, at construction only, draws seeds from it for one private stream per
sensor. After that the passed generator is never touched, and each sensor's noise is independent of the
other sensors' rates and latencies (changing the GPS rate does not change the IMU noise realisation).

Scheduling counts `SensorSuite.sample` calls (frames), not `t_s`: rates and latencies are rounded to
whole frames (half up). A sample's `t_s` is its time of validity, taken from the truth at the frame it
was measured; it is delivered `latency` frames later.

`SensorSuite.sample` runs once per FSW frame in a pure-Python loop, so the per-frame path uses `math`
scalars and takes its normals in blocks of about 4096 from the generator, never one numpy call per value.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from booster.frames import EARTH_RADIUS_M, ned_to_geodetic
from booster.mission import Sensors

Vec3 = tuple[float, float, float]
Quat = tuple[float, float, float, float]

MAG_NOISE_GAUSS = 0.002  # 1-sigma white noise per magnetometer axis (typical MEMS, e.g. HMC5883L ~2 mG)
GPS_SATELLITES = 12

_NORMALS_PER_BLOCK = 4096

# US Standard Atmosphere 1976 (= ISA up to 32 km); altitudes are geopotential.
_G0_M_S2 = 9.80665
_R_AIR_J_KG_K = 8.31432 / 0.0289644  # R* / M0 as US76 defines them (287.053 J/(kg K))
_P0_PA = 101_325.0
_T0_K = 288.15
_L0_K_M = -0.0065  # 0-11 km
_H11_M = 11_000.0
_T11_K = _T0_K + _L0_K_M * _H11_M  # 216.65 K, isothermal 11-20 km
_H20_M = 20_000.0
_L20_K_M = 0.001  # 20-32 km
_H32_M = 32_000.0
_T32_K = _T11_K + _L20_K_M * (_H32_M - _H20_M)  # 228.65 K
_L32_K_M = 0.0028  # 32-47 km, also used above 47 km (see pressure_altitude_m)
# Layer base pressures from the layer formulas themselves, so the inversion is continuous at the joins.
_P11_PA = _P0_PA * (_T11_K / _T0_K) ** (-_G0_M_S2 / (_R_AIR_J_KG_K * _L0_K_M))  # 22632.06 Pa
_P20_PA = _P11_PA * math.exp(-_G0_M_S2 * (_H20_M - _H11_M) / (_R_AIR_J_KG_K * _T11_K))  # 5474.89 Pa
_P32_PA = _P20_PA * (_T32_K / _T11_K) ** (-_G0_M_S2 / (_R_AIR_J_KG_K * _L20_K_M))  # 868.02 Pa
# A real barometer saturates; flooring the measured pressure keeps the reported altitude finite.
_BARO_MIN_PRESSURE_PA = 1.0


# ---------------------------------------------------------------------------------------------
# Samples
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, slots=True)
class SensorTruth:
    """What the plant knows at the sample instant."""

    t_s: float
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    q_wxyz: Quat  # body-to-NED, scalar first
    omega_b_rad_s: Vec3
    specific_force_b_m_s2: Vec3  # non-gravitational acceleration in body axes (what an accelerometer feels)
    pressure_pa: float
    temperature_k: float


@dataclass(frozen=True, slots=True)
class ImuSample:
    t_s: float  # time of validity
    accel_b_m_s2: Vec3
    gyro_b_rad_s: Vec3
    mag_b_gauss: Vec3


@dataclass(frozen=True, slots=True)
class BaroSample:
    t_s: float  # time of validity
    pressure_pa: float
    pressure_alt_m: float  # ISA pressure altitude (geopotential) of pressure_pa
    temperature_k: float


@dataclass(frozen=True, slots=True)
class GpsSample:
    t_s: float  # time of validity
    lat_deg: float
    lon_deg: float
    alt_m: float  # above the sphere the reference altitude is measured from (ref.alt_m - pos_d)
    vel_ned_m_s: Vec3
    eph_m: float  # configured 1-sigma per horizontal axis
    epv_m: float  # configured 1-sigma vertical
    speed_accuracy_m_s: float  # configured 1-sigma per velocity axis
    satellites: int


@dataclass(frozen=True, slots=True)
class RadarSample:
    t_s: float  # time of validity
    range_m: float  # slant range along body -x to the ground
    max_range_m: float


@dataclass(frozen=True, slots=True)
class SensorFrame:
    """What became available at one frame; None where a sensor delivered nothing."""

    imu: ImuSample
    baro: BaroSample | None
    gps: GpsSample | None
    radar: RadarSample | None


# ---------------------------------------------------------------------------------------------
# Pure conversions
# ---------------------------------------------------------------------------------------------


def pressure_altitude_m(pressure_pa: float) -> float:
    """ISA pressure altitude (geopotential metres) of a static pressure: what a baro's firmware reports.

    Hypsometric inversion layer by layer: 0-11 km lapse -6.5 K/km from 101325 Pa / 288.15 K (also used
    for pressures above 101325 Pa, i.e. negative altitudes), 11-20 km isothermal at 216.65 K, 20-32 km
    +1 K/km, and the 32-47 km layer (+2.8 K/km) for any lower pressure.
    """
    if not (math.isfinite(pressure_pa) and pressure_pa > 0.0):
        raise ValueError(f"pressure_pa must be finite and > 0, got {pressure_pa}")
    if pressure_pa >= _P11_PA:
        h_b, t_b, p_b, lapse = 0.0, _T0_K, _P0_PA, _L0_K_M
    elif pressure_pa >= _P20_PA:
        return _H11_M - _R_AIR_J_KG_K * _T11_K / _G0_M_S2 * math.log(pressure_pa / _P11_PA)
    elif pressure_pa >= _P32_PA:
        h_b, t_b, p_b, lapse = _H20_M, _T11_K, _P20_PA, _L20_K_M
    else:
        h_b, t_b, p_b, lapse = _H32_M, _T32_K, _P32_PA, _L32_K_M
    return h_b + t_b / lapse * ((pressure_pa / p_b) ** (-_R_AIR_J_KG_K * lapse / _G0_M_S2) - 1.0)


# ---------------------------------------------------------------------------------------------
# Suite
# ---------------------------------------------------------------------------------------------


class _Normals:
    """Standard normals from one generator, handed out in rows of `width`, drawn ~4096 at a time."""

    __slots__ = ("_next", "_rng", "_rows", "_rows_per_block", "_width")

    def __init__(self, rng: np.random.Generator, width: int) -> None:
        self._rng = rng
        self._width = width
        self._rows_per_block = max(1, _NORMALS_PER_BLOCK // width)
        self._rows: list[list[float]] = []
        self._next = 0

    def row(self) -> list[float]:
        if self._next >= len(self._rows):
            self._rows = self._rng.standard_normal((self._rows_per_block, self._width)).tolist()
            self._next = 0
        row = self._rows[self._next]
        self._next += 1
        return row


def _whole_frames(x: float) -> int:
    # Half up, not Python's half-to-even: 0.5 frames of latency is one frame.
    return math.floor(x + 0.5)


def _period_frames(name: str, rate_hz: float, frame_rate_hz: float) -> int:
    # Relative slack so that rate == frame rate survives float noise from the mission file.
    if rate_hz > frame_rate_hz * (1.0 + 1e-9):
        raise ValueError(f"sensors.{name}.rate_hz ({rate_hz}) exceeds the frame rate ({frame_rate_hz} Hz)")
    return max(1, _whole_frames(frame_rate_hz / rate_hz))


class SensorSuite:
    """All sensors of the vehicle, sampled once per FSW frame.

    The IMU measures every frame; GPS, barometer and radar every `frame_rate / rate_hz` frames (rounded
    half up) starting at the first frame. Each measurement is delivered `latency_s * frame_rate` frames
    (rounded half up) later with `t_s` = its time of validity. An IMU with latency L frames delivers the
    first frame's measurement during the first L frames too (the FSW always gets an `ImuSample`; its
    `t_s` shows it).

    Noise (all 1-sigma, Gaussian):
      IMU accel/gyro: turn-on bias per axis, random walk of walk * sqrt(dt) per frame, white noise.
      Magnetometer: configured NED field rotated into body, white MAG_NOISE_GAUSS, no bias.
      Barometer: turn-on bias + white noise on pressure; temperature is the truth.
      GPS: white noise on position (pos_noise_h_m per horizontal axis, pos_noise_v_m down) and velocity
        (per axis); no correlated drift, so successive fixes are independent, unlike a real receiver.
      Radar: white noise on the slant range; no sample while beyond max tilt or range.

    `earth_radius_m` (keyword) should match the FSW's inverse mapping (mission `environment.earth_radius_m`).
    """

    __slots__ = (
        "_accel_bias",
        "_accel_noise",
        "_accel_walk",
        "_baro_bias_pa",
        "_baro_latency",
        "_baro_noise",
        "_baro_noise_pa",
        "_baro_pending",
        "_baro_period",
        "_cfg",
        "_cos_max_tilt",
        "_earth_radius_m",
        "_frame",
        "_gps_latency",
        "_gps_noise",
        "_gps_pending",
        "_gps_period",
        "_gyro_bias",
        "_gyro_noise",
        "_gyro_walk",
        "_imu_latency",
        "_imu_noise",
        "_imu_pending",
        "_mag_n",
        "_radar_latency",
        "_radar_max_range_m",
        "_radar_noise",
        "_radar_noise_m",
        "_radar_pending",
        "_radar_period",
    )

    def __init__(
        self,
        config: Sensors,
        frame_rate_hz: float,
        rng: np.random.Generator,
        *,
        earth_radius_m: float = EARTH_RADIUS_M,
    ) -> None:
        if not (math.isfinite(frame_rate_hz) and frame_rate_hz > 0.0):
            raise ValueError(f"frame_rate_hz must be finite and > 0, got {frame_rate_hz}")
        if not (math.isfinite(earth_radius_m) and earth_radius_m > 0.0):
            raise ValueError(f"earth_radius_m must be finite and > 0, got {earth_radius_m}")
        self._cfg = config
        self._earth_radius_m = earth_radius_m
        dt_s = 1.0 / frame_rate_hz

        self._gps_period = _period_frames("gps", config.gps.rate_hz, frame_rate_hz)
        self._baro_period = _period_frames("barometer", config.barometer.rate_hz, frame_rate_hz)
        self._radar_period = _period_frames("radar_altimeter", config.radar_altimeter.rate_hz, frame_rate_hz)
        self._imu_latency = _whole_frames(config.imu.latency_s * frame_rate_hz)
        self._gps_latency = _whole_frames(config.gps.latency_s * frame_rate_hz)
        self._baro_latency = _whole_frames(config.barometer.latency_s * frame_rate_hz)
        self._radar_latency = _whole_frames(config.radar_altimeter.latency_s * frame_rate_hz)

        # One stream per sensor, seeded from the caller's generator, which is not used after this.
        seeds = np.random.SeedSequence(rng.integers(0, 2**32, size=4, dtype=np.uint64).tolist()).spawn(4)
        imu_rng, baro_rng, gps_rng, radar_rng = (np.random.default_rng(s) for s in seeds)

        imu = config.imu
        b = imu_rng.standard_normal(6).tolist()
        self._accel_bias = [imu.accel_bias_m_s2 * v for v in b[:3]]
        self._gyro_bias = [imu.gyro_bias_rad_s * v for v in b[3:]]
        self._accel_noise = imu.accel_noise_m_s2
        self._gyro_noise = imu.gyro_noise_rad_s
        self._accel_walk = imu.accel_bias_walk_m_s2_sqrt_s * math.sqrt(dt_s)
        self._gyro_walk = imu.gyro_bias_walk_rad_s_sqrt_s * math.sqrt(dt_s)
        self._mag_n = config.magnetic_field_ned_gauss
        # Every draw is taken even when its sigma is zero, so the streams do not depend on the sigmas.
        self._imu_noise = _Normals(imu_rng, 15)  # accel 3, gyro 3, mag 3, accel walk 3, gyro walk 3

        self._baro_bias_pa = config.barometer.bias_pa * float(baro_rng.standard_normal())
        self._baro_noise_pa = config.barometer.noise_pa
        self._baro_noise = _Normals(baro_rng, 1)
        self._gps_noise = _Normals(gps_rng, 6)  # position n, e, d; velocity n, e, d
        radar = config.radar_altimeter
        self._radar_noise_m = radar.noise_m
        self._radar_max_range_m = radar.max_range_m
        self._cos_max_tilt = math.cos(math.radians(radar.max_tilt_deg))
        self._radar_noise = _Normals(radar_rng, 1)

        self._frame = 0
        self._imu_pending: deque[ImuSample] = deque()
        # (frame it is delivered at, sample); None samples are radar readings out of range.
        self._gps_pending: deque[tuple[int, GpsSample]] = deque()
        self._baro_pending: deque[tuple[int, BaroSample]] = deque()
        self._radar_pending: deque[tuple[int, RadarSample | None]] = deque()

    def sample(self, truth: SensorTruth) -> SensorFrame:
        """Measure at `truth` and return what became available at this frame."""
        k = self._frame
        self._frame = k + 1

        pending_imu = self._imu_pending
        pending_imu.append(self._measure_imu(truth))
        imu = pending_imu.popleft() if len(pending_imu) > self._imu_latency else pending_imu[0]

        # Measure before delivering, so a zero latency delivers in the same frame.
        gps_q, baro_q, radar_q = self._gps_pending, self._baro_pending, self._radar_pending
        if k % self._gps_period == 0:
            gps_q.append((k + self._gps_latency, self._measure_gps(truth)))
        if k % self._baro_period == 0:
            baro_q.append((k + self._baro_latency, self._measure_baro(truth)))
        if k % self._radar_period == 0:
            radar_q.append((k + self._radar_latency, self._measure_radar(truth)))
        # Fixed period and latency per sensor: at most one delivery per frame, in FIFO order.
        gps = gps_q.popleft()[1] if gps_q and gps_q[0][0] == k else None
        baro = baro_q.popleft()[1] if baro_q and baro_q[0][0] == k else None
        radar = radar_q.popleft()[1] if radar_q and radar_q[0][0] == k else None
        return SensorFrame(imu, baro, gps, radar)

    def _measure_imu(self, truth: SensorTruth) -> ImuSample:
        (an0, an1, an2, gn0, gn1, gn2, mn0, mn1, mn2, aw0, aw1, aw2, gw0, gw1, gw2) = self._imu_noise.row()
        ab, gb = self._accel_bias, self._gyro_bias
        sa, sg = self._accel_noise, self._gyro_noise
        f0, f1, f2 = truth.specific_force_b_m_s2
        w0, w1, w2 = truth.omega_b_rad_s
        accel = (f0 + ab[0] + sa * an0, f1 + ab[1] + sa * an1, f2 + ab[2] + sa * an2)
        gyro = (w0 + gb[0] + sg * gn0, w1 + gb[1] + sg * gn1, w2 + gb[2] + sg * gn2)
        # The walk moves the bias after this sample, so the first sample carries the turn-on bias.
        wa, wg = self._accel_walk, self._gyro_walk
        ab[0] += wa * aw0
        ab[1] += wa * aw1
        ab[2] += wa * aw2
        gb[0] += wg * gw0
        gb[1] += wg * gw1
        gb[2] += wg * gw2

        # Body field = R^T field_ned, R = body-to-NED from q; s = 2/|q|^2 tolerates an unnormalised q.
        qw, qx, qy, qz = truth.q_wxyz
        s = 2.0 / (qw * qw + qx * qx + qy * qy + qz * qz)
        xx, yy, zz = s * qx * qx, s * qy * qy, s * qz * qz
        xy, xz, yz = s * qx * qy, s * qx * qz, s * qy * qz
        wx, wy, wz = s * qw * qx, s * qw * qy, s * qw * qz
        mn, me, md = self._mag_n
        sm = MAG_NOISE_GAUSS
        mag = (
            (1.0 - yy - zz) * mn + (xy + wz) * me + (xz - wy) * md + sm * mn0,
            (xy - wz) * mn + (1.0 - xx - zz) * me + (yz + wx) * md + sm * mn1,
            (xz + wy) * mn + (yz - wx) * me + (1.0 - xx - yy) * md + sm * mn2,
        )
        return ImuSample(truth.t_s, accel, gyro, mag)

    def _measure_baro(self, truth: SensorTruth) -> BaroSample:
        noise = self._baro_noise.row()[0]
        pressure_pa = max(_BARO_MIN_PRESSURE_PA, truth.pressure_pa + self._baro_bias_pa + self._baro_noise_pa * noise)
        return BaroSample(truth.t_s, pressure_pa, pressure_altitude_m(pressure_pa), truth.temperature_k)

    def _measure_gps(self, truth: SensorTruth) -> GpsSample:
        pn, pe, pd, vn, ve, vd = self._gps_noise.row()
        gps = self._cfg.gps
        sh, sv, svel = gps.pos_noise_h_m, gps.pos_noise_v_m, gps.vel_noise_m_s
        n_m, e_m, d_m = truth.pos_ned_m
        lat_deg, lon_deg, alt_m = ned_to_geodetic(
            (n_m + sh * pn, e_m + sh * pe, d_m + sv * pd), self._cfg.reference, self._earth_radius_m
        )
        v0, v1, v2 = truth.vel_ned_m_s
        vel = (v0 + svel * vn, v1 + svel * ve, v2 + svel * vd)
        return GpsSample(truth.t_s, lat_deg, lon_deg, alt_m, vel, sh, sv, svel, GPS_SATELLITES)

    def _measure_radar(self, truth: SensorTruth) -> RadarSample | None:
        # Always draw, so the stream does not depend on how long the vehicle was out of range.
        noise = self._radar_noise.row()[0]
        # cos(tilt) = down component of body -x in NED = -R[2][0] = 2 (w y - x z) / |q|^2.
        qw, qx, qy, qz = truth.q_wxyz
        cos_tilt = 2.0 * (qw * qy - qx * qz) / (qw * qw + qx * qx + qy * qy + qz * qz)
        if cos_tilt < self._cos_max_tilt:  # max tilt <= 80 deg, so cos_tilt > 0 past here
            return None
        range_m = -truth.pos_ned_m[2] / cos_tilt
        max_range_m = self._radar_max_range_m
        if not 0.0 <= range_m <= max_range_m:
            return None
        # A real altimeter reports inside its window; clamping keeps it encodable in DISTANCE_SENSOR.
        measured_m = min(max_range_m, max(0.0, range_m + self._radar_noise_m * noise))
        return RadarSample(truth.t_s, measured_m, max_range_m)
