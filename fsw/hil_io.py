"""FSW-side HIL messages: decode the plant's sensor messages into readings, encode the actuator answer. Pure."""

from __future__ import annotations

import math
from dataclasses import dataclass

from booster import protocol as p
from booster.frames import geodetic_to_ned
from booster.link import MavMessage, mavlink
from booster.mission import Mission
from fsw.estimator import GpsReading, ImuReading


@dataclass(frozen=True, slots=True)
class SensorFrame:
    time_usec: int
    imu: ImuReading
    pressure_alt_m: float | None  # None when the frame carries no fresh barometer reading


@dataclass(frozen=True, slots=True)
class TruthSample:
    """HIL_STATE_QUATERNION, for logging only (velocities are clamped by the wire's int16)."""

    time_usec: int
    pos_ned_m: tuple[float, float, float]
    q_wxyz: tuple[float, float, float, float]


class HilDecoder:
    def __init__(self, mission: Mission) -> None:
        self._reference = mission.sensors.reference
        self._earth_radius_m = mission.environment.earth_radius_m
        self._radar_noise_m = mission.sensors.radar_altimeter.noise_m
        self.non_finite = 0  # sensor messages with non-finite fields

    def sensor_frame(self, message: MavMessage) -> SensorFrame:
        t = message.time_usec * 1e-6
        fresh_baro = bool(message.fields_updated & p.HIL_SENSOR_PRESSURE_ALT)
        values = (message.xacc, message.yacc, message.zacc, message.xgyro, message.ygyro, message.zgyro)
        if not all(math.isfinite(v) for v in values):
            self.non_finite += 1  # passed on: the estimator refuses and flags it
        return SensorFrame(
            time_usec=message.time_usec,
            imu=ImuReading(
                t_s=t,
                accel_b_m_s2=(message.xacc, message.yacc, message.zacc),
                gyro_b_rad_s=(message.xgyro, message.ygyro, message.zgyro),
                mag_b_gauss=(message.xmag, message.ymag, message.zmag),
            ),
            pressure_alt_m=float(message.pressure_alt) if fresh_baro else None,
        )

    def gps(self, message: MavMessage) -> GpsReading:
        pos = geodetic_to_ned(
            message.lat * 1e-7, message.lon * 1e-7, message.alt, self._reference, self._earth_radius_m
        )
        return GpsReading(
            t_s=message.time_usec * 1e-6,
            pos_ned_m=pos,
            vel_ned_m_s=(message.vn, message.ve, message.vd),
            sigma_h_m=message.horiz_accuracy,
            sigma_v_m=message.vert_accuracy,
            sigma_vel_m_s=message.speed_accuracy,
        )

    def radar(self, message: MavMessage) -> tuple[float, float, float]:
        """(time of validity s, range m, noise m)."""
        return message.time_boot_ms * 1e-3, message.current_distance * 0.01, self._radar_noise_m

    def truth(self, message: MavMessage) -> TruthSample:
        pos = geodetic_to_ned(
            message.lat * 1e-7, message.lon * 1e-7, message.alt * 1e-3, self._reference, self._earth_radius_m
        )
        q = message.attitude_quaternion
        return TruthSample(message.time_usec, pos, (q[0], q[1], q[2], q[3]))


def actuator_message(time_usec: int, controls: list[float], armed: bool, lockstep: bool) -> MavMessage:
    return mavlink.MAVLink_hil_actuator_controls_message(
        time_usec,
        controls,
        p.HIL_MODE_ARMED if armed else 0,
        p.HIL_FLAG_LOCKSTEP if lockstep else 0,
    )
