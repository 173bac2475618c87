"""The mission file: one validated model for everything a run needs, loaded once.

Every error names the file, the key path, the value and what is allowed; unknown keys are errors.
Angles are degrees in the file (keys ending `_deg`) and radians everywhere else: convert through the
`*_rad` properties, never by hand downstream.
"""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from booster.errors import MissionError

PositiveFloat = Annotated[float, Field(gt=0.0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0.0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Fraction = Annotated[float, Field(ge=0.0, le=1.0, allow_inf_nan=False)]
Vec3 = tuple[Finite, Finite, Finite]


class _Model(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, validate_default=True)


# --- vehicle --------------------------------------------------------------------------------------------
class BodyAero(_Model):
    """Eq. 20-21: CL = CL0 + CLa a, CD = CD0 + CDa a + CDa2 a^2 with a in radians, reference area S."""

    reference_area_m2: PositiveFloat
    cl0: Finite
    cl_alpha_per_rad: Finite
    cd0: Finite
    cd_alpha_per_rad: Finite
    cd_alpha2_per_rad2: Finite
    x_cp_m: NonNegFloat  # centre of pressure from the base (section 5.1)


class Engines(_Model):
    thrust_per_engine_n: PositiveFloat
    isp_s: PositiveFloat
    min_throttle: Fraction  # fraction of full thrust a lit engine cannot go below
    throttle_time_constant_s: PositiveFloat
    throttle_rate_per_s: PositiveFloat
    ignition_delay_s: NonNegFloat
    gimbal_max_deg: Annotated[float, Field(gt=0.0, le=15.0)]
    gimbal_rate_deg_s: PositiveFloat
    gimbal_time_constant_s: PositiveFloat
    x_m: NonNegFloat = 0.0  # thrust application point from the base (section 4.2.2)

    @property
    def gimbal_max_rad(self) -> float:
        return math.radians(self.gimbal_max_deg)

    @property
    def gimbal_rate_rad_s(self) -> float:
        return math.radians(self.gimbal_rate_deg_s)


class ColdGas(_Model):
    """Two pods at +-radius_m along body y, x_m from the base (section 4.2.4, errata layout)."""

    thrust_max_n: PositiveFloat  # per pod, magnitude of the (y, z) force vector
    x_m: NonNegFloat
    radius_m: PositiveFloat
    time_constant_s: PositiveFloat


class GridFins(_Model):
    """Eq. 25-33 with the errata. Slopes per degree as the thesis gives them."""

    x_m: NonNegFloat  # application point from the base (d_fin = x_m - x_cm)
    radial_arm_m: PositiveFloat  # r_fin
    thickness_m: PositiveFloat  # t
    chord_m: PositiveFloat  # c
    reference_area_m2: PositiveFloat
    wet_area_m2: PositiveFloat
    intersections_np: NonNegFloat  # np; the thesis counts np + 2 intersection points
    cn_alpha_per_deg: PositiveFloat
    cn_delta_per_deg: PositiveFloat
    delta_max_deg: Annotated[float, Field(gt=0.0, le=45.0)]
    alpha_eff_max_deg: PositiveFloat
    transonic_effectiveness: Fraction  # floor of the smooth blend for 0.8 < M < 1.4
    rate_deg_s: PositiveFloat
    time_constant_s: PositiveFloat
    deploy_time_s: NonNegFloat

    @property
    def delta_max_rad(self) -> float:
        return math.radians(self.delta_max_deg)

    @property
    def rate_rad_s(self) -> float:
        return math.radians(self.rate_deg_s)


class Legs(_Model):
    deploy_time_s: NonNegFloat
    footprint_radius_m: PositiveFloat  # foot distance from the axis when deployed
    stowed_radius_m: PositiveFloat  # base (engine skirt) radius touching first if not deployed


class IdealWrench(_Model):
    """Thesis section 6: the controller commands the resultant body force and moment directly."""

    force_max_n: tuple[PositiveFloat, PositiveFloat, PositiveFloat]
    moment_max_n_m: tuple[PositiveFloat, PositiveFloat, PositiveFloat]


class Vehicle(_Model):
    length_m: PositiveFloat
    diameter_m: PositiveFloat
    dry_mass_kg: PositiveFloat
    # Eq. 37 with the errata: x_cm linear in mass between these two points, measured from the base.
    x_cm_full_m: PositiveFloat
    x_cm_empty_m: PositiveFloat
    mass_full_kg: PositiveFloat  # mass at which x_cm_full_m applies (thesis m0)
    aero: BodyAero
    engines: Engines
    cold_gas: ColdGas
    grid_fins: GridFins
    legs: Legs
    actuators: Literal["full", "ideal_wrench"] = "full"
    ideal_wrench: IdealWrench | None = None

    @property
    def radius_m(self) -> float:
        return 0.5 * self.diameter_m

    @model_validator(mode="after")
    def _consistent(self) -> Vehicle:
        if self.mass_full_kg <= self.dry_mass_kg:
            raise ValueError(f"mass_full_kg ({self.mass_full_kg}) must exceed dry_mass_kg ({self.dry_mass_kg})")
        if self.actuators == "ideal_wrench" and self.ideal_wrench is None:
            raise ValueError("actuators is 'ideal_wrench' but the ideal_wrench limits are missing")
        for name in ("x_cm_full_m", "x_cm_empty_m"):
            if getattr(self, name) >= self.length_m:
                raise ValueError(f"{name} ({getattr(self, name)}) must lie inside length_m ({self.length_m})")
        return self


# --- initial state ----------------------------------------------------------------------------------------
class InitialState(_Model):
    """Relative to the landing target (NED origin). Give the velocity one way only."""

    alt_m: PositiveFloat
    pos_n_m: Finite = 0.0
    pos_e_m: Finite = 0.0
    mass_kg: PositiveFloat
    euler_deg: Vec3  # roll, pitch, yaw (display convention, 3-2-1)
    omega_b_deg_s: Vec3 = (0.0, 0.0, 0.0)
    fins_deployed: bool = False  # grid fins already out at the start (a run that begins mid-descent)
    # Exactly one of these three: thesis table 3 (speed and angle of attack), body axes, or NED.
    speed_m_s: PositiveFloat | None = None
    alpha_deg: Finite | None = None
    vel_body_m_s: Vec3 | None = None
    vel_ned_m_s: Vec3 | None = None

    @model_validator(mode="after")
    def _one_velocity(self) -> InitialState:
        given = [
            self.speed_m_s is not None or self.alpha_deg is not None,
            self.vel_body_m_s is not None,
            self.vel_ned_m_s is not None,
        ]
        if sum(given) != 1:
            raise ValueError("give the velocity exactly one way: speed_m_s+alpha_deg, vel_body_m_s or vel_ned_m_s")
        if (self.speed_m_s is None) != (self.alpha_deg is None):
            raise ValueError("speed_m_s and alpha_deg go together")
        return self


# --- environment ------------------------------------------------------------------------------------------
class WindPoint(_Model):
    alt_m: NonNegFloat
    speed_m_s: NonNegFloat
    from_direction_deg: Annotated[float, Field(ge=0.0, le=360.0)]


class Turbulence(_Model):
    """Dryden, MIL-F-8785C. w20_m_s is the mean wind 20 ft above the ground, which sets the low-altitude
    intensity (the standard's light, moderate and severe are the turbulence of a 7.7, 15.4 and 23.1 m/s wind):
    a number, 0 for no turbulence anywhere, or `steady` for the speed of this seed's steady wind profile at
    20 ft, so that the gusts at the deck belong to the wind that blows there."""

    w20_m_s: NonNegFloat | Literal["steady"] = 0.0
    probability_of_exceedance: Annotated[float, Field(ge=1e-6, le=0.2)] = 1e-3

    @field_validator("w20_m_s", mode="before")
    @classmethod
    def _number_or_steady(cls, value: Any) -> Any:
        # One message for the two forms, not one per member of the union.
        if value == "steady" or (
            isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value) and value >= 0.0
        ):
            return value
        raise ValueError("expected a wind speed in m/s (finite, >= 0) or 'steady'")


class Gust(_Model):
    start_time_s: NonNegFloat
    length_m: PositiveFloat
    amplitude_ned_m_s: Vec3


class Environment(_Model):
    atmosphere: Literal["us76", "exponential"] = "us76"
    aerodynamics: bool = True  # body aero and grid fins; off for the energy and vacuum cases
    wind_profile: tuple[WindPoint, ...] = ()
    turbulence: Turbulence = Turbulence()
    gusts: tuple[Gust, ...] = ()
    disturbance_moment_b_n_m: Vec3 = (0.0, 0.0, 0.0)  # thesis 6.2.5: constant body moment
    gravity_surface_m_s2: PositiveFloat = 9.80665
    earth_radius_m: PositiveFloat = 6_371_000.0


# --- sensors ----------------------------------------------------------------------------------------------
class Imu(_Model):
    accel_noise_m_s2: NonNegFloat  # 1-sigma white noise per sample
    accel_bias_m_s2: NonNegFloat  # 1-sigma turn-on bias per axis
    accel_bias_walk_m_s2_sqrt_s: NonNegFloat
    gyro_noise_rad_s: NonNegFloat
    gyro_bias_rad_s: NonNegFloat
    gyro_bias_walk_rad_s_sqrt_s: NonNegFloat
    latency_s: NonNegFloat = 0.0


class Gps(_Model):
    rate_hz: PositiveFloat
    pos_noise_h_m: NonNegFloat
    pos_noise_v_m: NonNegFloat
    vel_noise_m_s: NonNegFloat
    latency_s: NonNegFloat


class Barometer(_Model):
    rate_hz: PositiveFloat
    noise_pa: NonNegFloat
    bias_pa: NonNegFloat  # 1-sigma turn-on bias
    latency_s: NonNegFloat


class RadarAltimeter(_Model):
    rate_hz: PositiveFloat
    noise_m: NonNegFloat
    max_range_m: Annotated[float, Field(gt=0.0, le=655.0)]  # DISTANCE_SENSOR's uint16 centimetres
    max_tilt_deg: Annotated[float, Field(gt=0.0, le=80.0)]
    latency_s: NonNegFloat


class GeoReference(_Model):
    """The landing target's geodetic position; NED maps to latitude/longitude through it."""

    lat_deg: Annotated[float, Field(ge=-89.0, le=89.0)]
    lon_deg: Annotated[float, Field(ge=-180.0, le=180.0)]
    alt_m: Finite = 0.0


class Sensors(_Model):
    imu: Imu
    gps: Gps
    barometer: Barometer
    radar_altimeter: RadarAltimeter
    reference: GeoReference
    magnetic_field_ned_gauss: Vec3 = (0.22, 0.0, 0.42)


# --- FSW, target, limits ----------------------------------------------------------------------------------
class Fsw(_Model):
    rate_hz: PositiveFloat = 100.0
    controller: Literal["pid", "mpc"] = "pid"
    # Named FSW parameters (gains, limits, thresholds); the FSW checks names and ranges against its own table.
    parameters: dict[str, Finite] = Field(default_factory=dict)


class Target(_Model):
    """The landing target is the NED origin; the deck is at the surface (altitude 0)."""

    name: str = "target"
    accuracy_radius_m: PositiveFloat = 10.0  # the landing-accuracy goal (FALCON9.md: about 10 m)
    deck_radius_m: PositiveFloat = 26.0  # beyond this the stage misses the deck (half of a 52 m wide deck)


class TouchdownLimits(_Model):
    """Leg limits at contact: beyond the speeds it is `crashed`, beyond tilt or rate `tipped`."""

    max_vertical_speed_m_s: PositiveFloat
    max_horizontal_speed_m_s: PositiveFloat
    max_tilt_deg: PositiveFloat
    max_angular_rate_deg_s: PositiveFloat


class Dispersions(_Model):
    """1-sigma Monte Carlo dispersions drawn from the run's seed."""

    initial_pos_m: NonNegFloat = 0.0
    initial_vel_m_s: NonNegFloat = 0.0
    initial_mass_kg: NonNegFloat = 0.0
    wind_speed_m_s: NonNegFloat = 0.0
    # Per body axis, how far the attitude is from the one the upper stage hands over (its INS's error).
    initial_attitude_deg: NonNegFloat = 0.0


class Simulation(_Model):
    physics_rate_hz: PositiveFloat = 1000.0
    time_limit_s: PositiveFloat = 600.0


class ScheduleStep(_Model):
    """From t_s on, these normalised channel values (names of `booster.protocol.Channel`)."""

    t_s: NonNegFloat
    controls: dict[str, Finite]


class OpenLoop(_Model):
    schedule: tuple[ScheduleStep, ...] = ()


class Mission(_Model):
    name: str
    description: str = ""
    vehicle: Vehicle
    initial_state: InitialState
    environment: Environment = Environment()
    sensors: Sensors
    simulation: Simulation = Simulation()
    fsw: Fsw = Fsw()
    target: Target = Target()
    touchdown_limits: TouchdownLimits
    dispersions: Dispersions = Dispersions()
    open_loop: OpenLoop = OpenLoop()

    @model_validator(mode="after")
    def _rates(self) -> Mission:
        ratio = self.simulation.physics_rate_hz / self.fsw.rate_hz
        if abs(ratio - round(ratio)) > 1e-9 or round(ratio) < 1:
            raise ValueError(
                f"simulation.physics_rate_hz ({self.simulation.physics_rate_hz}) must be a whole multiple "
                f"of fsw.rate_hz ({self.fsw.rate_hz})"
            )
        if self.initial_state.mass_kg <= self.vehicle.dry_mass_kg:
            raise ValueError(
                f"initial_state.mass_kg ({self.initial_state.mass_kg}) must exceed vehicle.dry_mass_kg "
                f"({self.vehicle.dry_mass_kg})"
            )
        from booster.protocol import CHANNEL_RANGE, ENGINE_COUNTS, Channel  # local: no import cycle

        previous_t_s = 0.0
        for index, step in enumerate(self.open_loop.schedule):
            where = f"open_loop.schedule[{index}]"
            if step.t_s < previous_t_s:
                raise ValueError(f"{where}.t_s ({step.t_s}) is earlier than the step before ({previous_t_s})")
            previous_t_s = step.t_s
            for key, value in step.controls.items():
                if key not in Channel.__members__:
                    raise ValueError(
                        f"{where}.controls: unknown channel {key!r}, allowed {sorted(Channel.__members__)}"
                    )
                low, high = CHANNEL_RANGE[Channel[key]]
                if not low <= value <= high:
                    raise ValueError(f"{where}.controls.{key} = {value} outside [{low}, {high}]")
                if Channel[key] is Channel.ENGINES and value not in ENGINE_COUNTS:
                    raise ValueError(f"{where}.controls.ENGINES = {value}, allowed {ENGINE_COUNTS}")
        return self

    @property
    def substeps(self) -> int:
        """Physics steps per FSW frame."""
        return round(self.simulation.physics_rate_hz / self.fsw.rate_hz)


# --- loading ----------------------------------------------------------------------------------------------
def _format_errors(source: str, error: ValidationError) -> str:
    lines = []
    for item in error.errors():
        path = ".".join(str(part) for part in item["loc"]) or "(top level)"
        value = item.get("input")
        shown = "" if isinstance(value, dict) else f" (got {value!r})"
        if item["type"] == "extra_forbidden":
            lines.append(f"{source}: {path}: unknown key")
        elif item["type"] == "missing":
            lines.append(f"{source}: {path}: required key is missing")
        else:
            lines.append(f"{source}: {path}: {item['msg']}{shown}")
    return "\n".join(lines)


def _apply_override(data: dict[str, Any], assignment: str) -> None:
    """`key.sub=value` with the value parsed as YAML, into the raw mapping before validation."""
    if "=" not in assignment:
        raise MissionError(f"--set {assignment!r}: expected key.path=value")
    path, raw = assignment.split("=", 1)
    keys = path.strip().split(".")
    node: Any = data
    for depth, key in enumerate(keys[:-1]):
        node = node.setdefault(key, {})
        if not isinstance(node, dict):
            raise MissionError(f"--set {assignment!r}: {'.'.join(keys[: depth + 1])} is not a mapping")
    if not isinstance(node, dict):
        raise MissionError(f"--set {assignment!r}: {keys[-1]!r} is not under a mapping")
    node[keys[-1]] = yaml.safe_load(raw)


def parse_mission(data: Any, source: str = "<mission>", overrides: tuple[str, ...] = ()) -> Mission:
    if not isinstance(data, dict):
        raise MissionError(f"{source}: the top level must be a mapping, got {type(data).__name__}")
    data = copy.deepcopy(data)  # overrides must not leak into the caller's mapping
    for assignment in overrides:
        _apply_override(data, assignment)
    try:
        return Mission.model_validate(data)
    except ValidationError as error:
        raise MissionError(_format_errors(source, error)) from None


def read_mission_yaml(path: str | Path) -> Any:
    """The mission file's raw YAML, before validation (a clear error for an unreadable or malformed file)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as error:
        raise MissionError(f"{path}: cannot read: {error.strerror}") from None
    try:
        return yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise MissionError(f"{path}: not valid YAML: {error}") from None


def load_mission(path: str | Path, overrides: tuple[str, ...] = ()) -> Mission:
    return parse_mission(read_mission_yaml(path), str(path), overrides)
