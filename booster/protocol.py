"""The wire between the processes: ports, identities, modes, the HIL actuator channel map and its scaling.

This module is the one place for each of these facts. Plant, flight software and ground station import it;
they never import each other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import Final, NoReturn

# --- ports (UDP, loopback by default) -------------------------------------------------------------------
PLANT_PORT: Final = 4560  # PX4's simulator port: the plant listens, the FSW connects
GCS_PORT: Final = 14550  # the ground station listens, the FSW sends to it
LOCALHOST: Final = "127.0.0.1"

# --- MAVLink identities -----------------------------------------------------------------------------------
SYSID_VEHICLE: Final = 1
COMPID_AUTOPILOT: Final = 1  # MAV_COMP_ID_AUTOPILOT1
SYSID_PLANT: Final = 250  # not a vehicle: a simulator peer on the HIL link only
COMPID_PLANT: Final = 1
SYSID_GCS: Final = 255
COMPID_GCS: Final = 190  # MAV_COMP_ID_MISSIONPLANNER

# HIL_ACTUATOR_CONTROLS.flags bit 0 (PX4: HIL_ACTUATOR_CONTROLS_FLAGS_LOCKSTEP)
HIL_FLAG_LOCKSTEP: Final = 1
# HIL_ACTUATOR_CONTROLS.mode: MAV_MODE_FLAG_SAFETY_ARMED
HIL_MODE_ARMED: Final = 128

# HIL_SENSOR.fields_updated bits (MAVLink HIL_SENSOR_UPDATED_FLAGS)
HIL_SENSOR_ACCEL: Final = 0b111
HIL_SENSOR_GYRO: Final = 0b111 << 3
HIL_SENSOR_MAG: Final = 0b111 << 6
HIL_SENSOR_ABS_PRESSURE: Final = 1 << 9
HIL_SENSOR_PRESSURE_ALT: Final = 1 << 11
HIL_SENSOR_TEMPERATURE: Final = 1 << 12

# GPS_INPUT.ignore_flags: nothing ignored when every field is filled.
GPS_INPUT_IGNORE_NONE: Final = 0
GPS_FIX_3D: Final = 3

# DISTANCE_SENSOR carries centimetres in a uint16: the radar altimeter cannot report beyond this.
DISTANCE_SENSOR_MAX_CM: Final = 65_534

# STATUSTEXT prefixes the plant uses to tell the FSW how the run ended.
PLANT_TOUCHDOWN_PREFIX: Final = "TOUCHDOWN"
PLANT_END_PREFIX: Final = "PLANT END"


class FlightMode(IntEnum):
    """FSW modes, carried in HEARTBEAT.custom_mode."""

    STANDBY = 0
    COAST = 1
    FLIP = 2
    ENTRY_BURN = 3
    AERO_DESCENT = 4
    LANDING_BURN = 5
    LANDED = 6
    SAFED = 7
    ABORT = 8


class Channel(IntEnum):
    """HIL_ACTUATOR_CONTROLS.controls index. Values are normalised; `ChannelScaling` maps them to units."""

    THROTTLE = 0  # 0..1 of the lit engines' full thrust
    GIMBAL_PITCH = 1  # -1..1 of the gimbal limit; positive gives a positive body pitch moment
    GIMBAL_YAW = 2  # -1..1 of the gimbal limit; positive gives a positive body yaw moment
    FIN_1 = 3  # -1..1 of the fin deflection limit, fins numbered from +y in the +x spin direction
    FIN_2 = 4
    FIN_3 = 5
    FIN_4 = 6
    COLD_GAS_1_Z = 7  # pod 1 (at +y): -1..1 of the pod thrust along body z
    COLD_GAS_1_Y = 8  # pod 1: -1..1 along body y
    COLD_GAS_2_Z = 9  # pod 2 (at -y)
    COLD_GAS_2_Y = 10
    ENGINES = 11  # engines to light: 0, 1 or 3
    FINS_DEPLOY = 12  # above 0.5: deploy the grid fins
    LEGS_DEPLOY = 13  # above 0.5: deploy the landing legs
    SEPARATION = 14  # above 0.5: released from the second stage
    SPARE = 15


class WrenchChannel(IntEnum):
    """`ideal_wrench` actuator model: channels 0-5 reused as normalised body force and moment."""

    FX = 0
    FY = 1
    FZ = 2
    MX = 3
    MY = 4
    MZ = 5


N_CHANNELS: Final = 16
FIN_CHANNELS: Final = (Channel.FIN_1, Channel.FIN_2, Channel.FIN_3, Channel.FIN_4)
COLD_GAS_CHANNELS: Final = (
    Channel.COLD_GAS_1_Z,
    Channel.COLD_GAS_1_Y,
    Channel.COLD_GAS_2_Z,
    Channel.COLD_GAS_2_Y,
)
ENGINE_COUNTS: Final = (0, 1, 3)  # the centre engine alone, or the centre and two outer ones
SWITCH_ON: Final = 0.5  # threshold for the discrete channels 12-14

# Allowed normalised range of each channel for the full actuator model.
CHANNEL_RANGE: Final[dict[Channel, tuple[float, float]]] = {
    Channel.THROTTLE: (0.0, 1.0),
    Channel.GIMBAL_PITCH: (-1.0, 1.0),
    Channel.GIMBAL_YAW: (-1.0, 1.0),
    Channel.FIN_1: (-1.0, 1.0),
    Channel.FIN_2: (-1.0, 1.0),
    Channel.FIN_3: (-1.0, 1.0),
    Channel.FIN_4: (-1.0, 1.0),
    Channel.COLD_GAS_1_Z: (-1.0, 1.0),
    Channel.COLD_GAS_1_Y: (-1.0, 1.0),
    Channel.COLD_GAS_2_Z: (-1.0, 1.0),
    Channel.COLD_GAS_2_Y: (-1.0, 1.0),
    Channel.ENGINES: (0.0, 3.0),
    Channel.FINS_DEPLOY: (0.0, 1.0),
    Channel.LEGS_DEPLOY: (0.0, 1.0),
    Channel.SEPARATION: (0.0, 1.0),
    Channel.SPARE: (-1.0, 1.0),
}


@dataclass(frozen=True, slots=True)
class ChannelScaling:
    """Physical meaning of a normalised command; built from the mission's vehicle limits."""

    gimbal_max_rad: float
    fin_max_rad: float
    cold_gas_max_n: float


# (name, low, high) per channel index, for the per-frame check (built once from the tables above)
_LIMITS_FULL: Final = tuple((c.name, *CHANNEL_RANGE[c]) for c in Channel)
_LIMITS_WRENCH: Final = tuple(
    (WrenchChannel(c).name, -1.0, 1.0) if c <= WrenchChannel.MZ else (c.name, *CHANNEL_RANGE[c]) for c in Channel
)


_ENGINES: Final = int(Channel.ENGINES)


class ActuatorValueError(ValueError):
    """An actuator command that must not be integrated: names the channel and the value."""


def validate_controls(controls: tuple[float, ...] | list[float], *, ideal_wrench: bool) -> list[float]:
    """Check a HIL_ACTUATOR_CONTROLS vector; raise `ActuatorValueError` naming the first bad channel."""
    if len(controls) != N_CHANNELS:
        raise ActuatorValueError(f"HIL_ACTUATOR_CONTROLS.controls has {len(controls)} values, expected {N_CHANNELS}")
    values = list(map(float, controls))
    table = _LIMITS_WRENCH if ideal_wrench else _LIMITS_FULL
    # One comparison chain per channel (NaN fails it): only a vector that fails pays for finding out why. It is
    # on the lockstep's critical path, once a frame.
    for value, (_, low, high) in zip(values, table, strict=True):
        if not low <= value <= high:
            _raise_first_bad(values, table)
    engines = values[_ENGINES]
    if not ideal_wrench and engines not in ENGINE_COUNTS:
        raise ActuatorValueError(
            f"HIL_ACTUATOR_CONTROLS.controls[{_ENGINES}] (ENGINES) = {engines}, allowed {ENGINE_COUNTS}"
        )
    return values


def _raise_first_bad(values: list[float], table: tuple[tuple[str, float, float], ...]) -> NoReturn:
    for index, (value, (name, low, high)) in enumerate(zip(values, table, strict=True)):
        if not math.isfinite(value):
            raise ActuatorValueError(f"HIL_ACTUATOR_CONTROLS.controls[{index}] ({name}) is not finite ({value})")
        if not low <= value <= high:
            raise ActuatorValueError(
                f"HIL_ACTUATOR_CONTROLS.controls[{index}] ({name}) = {value} outside [{low}, {high}]"
            )
    raise AssertionError("called with a vector whose every channel is within its range")


# --- ground link: default telemetry rates (Hz); SET_MESSAGE_INTERVAL changes them at run time -------------
TELEMETRY_RATES_HZ: Final[dict[str, float]] = {
    "HEARTBEAT": 1.0,
    "SYS_STATUS": 1.0,
    "ATTITUDE": 10.0,
    "ATTITUDE_QUATERNION": 10.0,
    "LOCAL_POSITION_NED": 10.0,
    "GLOBAL_POSITION_INT": 5.0,
    "VFR_HUD": 4.0,
    "EXTENDED_SYS_STATE": 1.0,
    "ESTIMATOR_STATUS": 2.0,
    "ACTUATOR_OUTPUT_STATUS": 10.0,
    "NAMED_VALUE_FLOAT": 5.0,  # every named value of the set at this rate
    "CURRENT_MODE": 1.0,  # and at once on every mode change
}
# NAMED_VALUE_FLOAT names the FSW streams (NAMED_VALUE_FLOAT rate) and what each carries, for any reader.
NAMED_VALUES: Final[dict[str, str]] = {
    "mach": "Mach number of the estimate (FSW air model)",
    "qbar_pa": "dynamic pressure, Pa",
    "prop_kg": "propellant remaining, kg (FSW mass integration)",
    "pitch_deg": "thesis pitch of the estimated attitude, deg",
    "pitch_sp": "pitch setpoint, deg",
    "point_err": "pointing error, deg (-1: no pointing command)",
    "unalloc_my": "pitch moment the allocator could not deliver, N m",
    "thrust_n": "commanded engine thrust, N",
    "alloc_ms": "allocation solve time of the cycle, ms",
    "exec_ms": "execution time of the last FSW cycle, ms",
    "miss_m": "predicted miss distance at impact, m",
    "inno_gps": "GPS position innovation test ratio",
    "inno_radar": "radar altimeter innovation test ratio",
    "inno_mag": "magnetometer innovation test ratio",
    # The landing burn's sideways budget: what the air does against what the lean does (north, east).
    "wind_n": "estimated wind towards the north, m/s (measured across the stage's axis)",
    "wind_e": "estimated wind towards the east, m/s",
    "push_n": "sideways specific force the landing burn's model misses (wind, mostly), north, m/s^2",
    "push_e": "the same, east, m/s^2",
    "lean_n": "landing burn: thrust's horizontal specific force commanded, north, m/s^2",
    "lean_e": "the same, east, m/s^2",
}
MAV_TYPE_ROCKET: Final = 9
MAV_AUTOPILOT_GENERIC: Final = 0
MAV_MODE_FLAG_CUSTOM_MODE_ENABLED: Final = 1
MAV_CMD_NAV_LAND: Final = 21  # the mission's landing-target item
GCS_HEARTBEAT_TIMEOUT_S: Final = 5.0
ARM_FORCE_MAGIC: Final = 21196  # MAV_CMD_COMPONENT_ARM_DISARM param2: arm or disarm regardless of checks
MISSION_MAX_ITEMS: Final = 16  # the vehicle stores no more (MISSION_COUNT above: MAV_MISSION_NO_SPACE)
MISSION_ITEM_TIMEOUT_S: Final = 0.5  # upload: the vehicle re-requests an item after this much silence
MISSION_MAX_TRIES: Final = 5  # upload: requests per item before the vehicle gives up (MAV_MISSION_ERROR)

# Lockstep link timing (wall clock): resend a frame whose answer is late; declare the peer silent after this.
LOCKSTEP_RESEND_S: Final = 0.05
PEER_SILENT_S: Final = 5.0
FIRST_CONTACT_S: Final = 60.0  # the plant waits this long for a FSW before giving up
