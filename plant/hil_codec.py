"""Plant-side HIL messages: sensor frames and truth to MAVLink, actuator messages back. Pure: no sockets.

Wire limits, stated once: HIL_STATE_QUATERNION carries velocity as int16 cm/s (saturates at 327 m/s) and
acceleration as int16 mG, so truth above those is clamped there (truth.csv has the full values); GPS goes as
GPS_INPUT, whose float velocities carry the 2 km/s of a booster (HIL_GPS's int16 cm/s cannot).
"""

from __future__ import annotations

import math

from booster import protocol as p
from booster.frames import ned_to_geodetic
from booster.link import MavMessage, mavlink
from booster.mission import GeoReference
from plant import dynamics as dx
from plant.sensors import ImuSample, SensorFrame
from plant.simulation import FrameOutput, TruthSample

_INT16 = 32767
_UINT16 = 65535
MAV_DISTANCE_SENSOR_RADAR = 3
MAV_SENSOR_ROTATION_PITCH_270 = 25  # facing down the body's -x when the stage stands on its engines
COVARIANCE_UNKNOWN = 255  # DISTANCE_SENSOR.covariance: UINT8_MAX means unknown


def _clamp_int(value: float, low: int, high: int) -> int:
    if not math.isfinite(value):
        return 0
    return max(low, min(high, round(value)))


class HilEncoder:
    """Keeps the last barometer reading: HIL_SENSOR repeats it with its `fields_updated` bits cleared."""

    def __init__(self, reference: GeoReference, earth_radius_m: float) -> None:
        self._reference = reference
        self._earth_radius_m = earth_radius_m
        self._pressure_hpa = 1013.25
        self._pressure_alt_m = 0.0
        self._temperature_c = 15.0

    def hil_sensor(self, time_usec: int, imu: ImuSample, frame: SensorFrame) -> MavMessage:
        fields = p.HIL_SENSOR_ACCEL | p.HIL_SENSOR_GYRO | p.HIL_SENSOR_MAG
        if frame.baro is not None:
            self._pressure_hpa = frame.baro.pressure_pa / 100.0
            self._pressure_alt_m = frame.baro.pressure_alt_m
            self._temperature_c = frame.baro.temperature_k - 273.15
            fields |= p.HIL_SENSOR_ABS_PRESSURE | p.HIL_SENSOR_PRESSURE_ALT | p.HIL_SENSOR_TEMPERATURE
        ax, ay, az = imu.accel_b_m_s2
        gx, gy, gz = imu.gyro_b_rad_s
        mx, my, mz = imu.mag_b_gauss
        return mavlink.MAVLink_hil_sensor_message(
            time_usec, ax, ay, az, gx, gy, gz, mx, my, mz,
            self._pressure_hpa, 0.0, self._pressure_alt_m, self._temperature_c, fields, 0,
        )  # fmt: skip

    def gps_input(self, frame: SensorFrame) -> MavMessage | None:
        gps = frame.gps
        if gps is None:
            return None
        return mavlink.MAVLink_gps_input_message(
            round(gps.t_s * 1e6), 0, p.GPS_INPUT_IGNORE_NONE, 0, 0, p.GPS_FIX_3D,
            round(gps.lat_deg * 1e7), round(gps.lon_deg * 1e7), gps.alt_m, 1.0, 1.0,
            gps.vel_ned_m_s[0], gps.vel_ned_m_s[1], gps.vel_ned_m_s[2],
            gps.speed_accuracy_m_s, gps.eph_m, gps.epv_m, gps.satellites, 0,
        )  # fmt: skip

    def distance_sensor(self, frame: SensorFrame) -> MavMessage | None:
        radar = frame.radar
        if radar is None:
            return None
        return mavlink.MAVLink_distance_sensor_message(
            round(radar.t_s * 1e3) & 0xFFFFFFFF, 1,
            min(p.DISTANCE_SENSOR_MAX_CM, round(radar.max_range_m * 100)),
            _clamp_int(radar.range_m * 100.0, 0, p.DISTANCE_SENSOR_MAX_CM), MAV_DISTANCE_SENSOR_RADAR, 0,
            MAV_SENSOR_ROTATION_PITCH_270, COVARIANCE_UNKNOWN,
        )  # fmt: skip

    def hil_state_quaternion(self, truth: TruthSample) -> MavMessage:
        y = truth.state
        lat, lon, alt = ned_to_geodetic(
            (y[dx.POS_N], y[dx.POS_E], y[dx.POS_D]),
            self._reference,
            self._earth_radius_m,
        )
        fx, fy, fz = truth.loads.specific_force_b_m_s2
        to_mg = 1000.0 / dx.G0_M_S2
        airspeed_cm_s = _clamp_int(truth.loads.airspeed_m_s * 100.0, 0, _UINT16)
        return mavlink.MAVLink_hil_state_quaternion_message(
            truth.time_usec, [y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z]],
            y[dx.RATE_P], y[dx.RATE_Q], y[dx.RATE_R],
            round(lat * 1e7), round(lon * 1e7), round(alt * 1000.0),
            _clamp_int(y[dx.VEL_N] * 100.0, -_INT16, _INT16),
            _clamp_int(y[dx.VEL_E] * 100.0, -_INT16, _INT16),
            _clamp_int(y[dx.VEL_D] * 100.0, -_INT16, _INT16),
            airspeed_cm_s, airspeed_cm_s,
            _clamp_int(fx * to_mg, -_INT16, _INT16),
            _clamp_int(fy * to_mg, -_INT16, _INT16),
            _clamp_int(fz * to_mg, -_INT16, _INT16),
        )  # fmt: skip

    def sensor_messages(self, out: FrameOutput) -> list[MavMessage]:
        """What the FSW's cycle needs for one frame: GPS and radar first, so HIL_SENSOR (which triggers the
        cycle) closes the frame's sensor data."""
        messages = []
        gps = self.gps_input(out.sensors)
        if gps is not None:
            messages.append(gps)
        radar = self.distance_sensor(out.sensors)
        if radar is not None:
            messages.append(radar)
        messages.append(self.hil_sensor(out.truth.time_usec, out.sensors.imu, out.sensors))
        return messages

    def frame_messages(self, out: FrameOutput) -> list[MavMessage]:
        """Everything the FSW gets for one frame: the sensor messages, then the truth, for logging."""
        return [*self.sensor_messages(out), self.hil_state_quaternion(out.truth)]


def statustext(text: str, severity: int = 5) -> MavMessage:
    """MAV_SEVERITY_NOTICE by default; the text is cut to the field's 50 bytes."""
    return mavlink.MAVLink_statustext_message(severity, text.encode("ascii", "replace")[:50], 0, 0)
