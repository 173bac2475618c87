"""The plant as a pure stepping object: one call advances one FSW frame with one actuator command.

No sockets, no clocks: `plant/server.py` (HIL over MAVLink) and `plant/open_loop.py` (the `simulate`
command) drive it. Random streams come from one seed, split by purpose, so adding noise to one part
never changes another's draws.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from booster.frames import thesis_pitch_rad
from booster.mission import Mission
from booster.protocol import ChannelScaling
from plant import dynamics as dx
from plant.actuators import IDLE_COMMAND, ActuatorCommand, ActuatorModel, ActuatorState
from plant.dynamics import Loads, RigidBodyModel, StepInputs, rk4_step
from plant.initial_state import initial_state
from plant.sensors import SensorFrame, SensorSuite, SensorTruth
from plant.touchdown import Touchdown, classify, lowest_point_alt_m
from plant.wind import (
    W20_HEIGHT_M,
    DiscreteGust,
    DrydenTurbulence,
    SteadyWind,
    WindProfilePoint,
    gust_velocity_ned_m_s,
)

_CONTACT_BISECTIONS = 14  # locates the contact instant to dt / 2^14 (well under a microsecond at 1 kHz)


@dataclass(frozen=True, slots=True)
class TruthSample:
    """The state at the end of a frame, with the derived quantities the truth log and HIL truth carry."""

    t_s: float  # mission time, since separation
    time_usec: int  # plant clock, since the plant started
    state: tuple[float, ...]
    loads: Loads
    actuators: ActuatorState
    thrust_n: float
    wind_ned_m_s: tuple[float, float, float]
    pitch_rad: float


@dataclass(frozen=True, slots=True)
class FrameOutput:
    sensors: SensorFrame
    truth: TruthSample
    touchdown: Touchdown | None
    timed_out: bool


def channel_scaling(mission: Mission) -> ChannelScaling:
    vehicle = mission.vehicle
    return ChannelScaling(
        gimbal_max_rad=vehicle.engines.gimbal_max_rad,
        fin_max_rad=vehicle.grid_fins.delta_max_rad,
        cold_gas_max_n=vehicle.cold_gas.thrust_max_n,
    )


class Plant:
    def __init__(self, mission: Mission, seed: int) -> None:
        self.mission = mission
        self.scaling = channel_scaling(mission)
        self.ideal_wrench = mission.vehicle.actuators == "ideal_wrench"
        dispersion_rng, sensor_rng, turbulence_rng = np.random.default_rng(seed).spawn(3)
        self.frame_dt_s = 1.0 / mission.fsw.rate_hz
        self.substeps = mission.substeps
        self.dt_s = self.frame_dt_s / self.substeps
        self.model = RigidBodyModel(mission)
        self.model.warm_up()
        self.actuator_model = ActuatorModel(mission.vehicle, self.dt_s)
        self.actuators = ActuatorState(fins_deployed=1.0 if mission.initial_state.fins_deployed else 0.0)
        dispersed = initial_state(mission, dispersion_rng)
        self.state = dispersed.state
        env = mission.environment
        self._steady_wind = SteadyWind(
            [WindProfilePoint(p.alt_m, p.speed_m_s, p.from_direction_deg) for p in dispersed.wind_profile]
        )
        self.w20_m_s = self._resolve_w20_m_s(env.turbulence.w20_m_s)
        self._turbulence = (
            DrydenTurbulence(
                w20_m_s=self.w20_m_s,
                dt_s=self.dt_s,
                rng=turbulence_rng,
                probability_of_exceedance=env.turbulence.probability_of_exceedance,
            )
            if env.turbulence.w20_m_s != 0.0
            else None
        )
        self._gusts = tuple(DiscreteGust(g.start_time_s, g.length_m, g.amplitude_ned_m_s) for g in env.gusts)
        self._disturbance = env.disturbance_moment_b_n_m
        self._wrench_b: tuple[float, float, float, float, float, float] = (0.0,) * 6
        self._wind = self._wind_at(self.state, 0.0)
        # The inputs the last physics step held, while nothing has changed them since: the frame's truth is
        # taken with the same ones (a frame still attached to the second stage steps nothing, and has none).
        self._held_inputs: StepInputs | None = None
        self._next_wind: tuple[float, float, float] | None = None  # `prepare_next_frame`'s, for the next step
        self.sensors = SensorSuite(mission.sensors, mission.fsw.rate_hz, sensor_rng, earth_radius_m=env.earth_radius_m)
        self._thrust_per_engine_n = mission.vehicle.engines.thrust_per_engine_n
        wrench = mission.vehicle.ideal_wrench
        self._wrench_scale = (*wrench.force_max_n, *wrench.moment_max_n_m) if wrench else (0.0,) * 6
        vn, ve = self.state[dx.VEL_N], self.state[dx.VEL_E]
        # The thesis's trajectory plane: the vertical plane of the initial horizontal velocity.
        self.plane_heading_rad = math.atan2(ve, vn) if math.hypot(vn, ve) > 1e-9 else 0.0
        self.frames = 0
        self.mission_time_s = 0.0
        self.finished: Touchdown | None = None
        # No point of the stage is farther from its centre of mass than this: above it no contact is possible,
        # and the lowest point (a tenth of the physics step) is not worth computing.
        legs = mission.vehicle.legs
        self._reach_m = mission.vehicle.length_m + max(legs.footprint_radius_m, legs.stowed_radius_m)

    # --- wind and inputs ---------------------------------------------------------------------------------
    def _resolve_w20_m_s(self, setting: float | str) -> float:
        """The turbulence's W20: the mission's number, or this seed's steady wind at 20 ft."""
        if setting == "steady":
            wn, we, _ = self._steady_wind.velocity_ned_m_s(W20_HEIGHT_M)
            return math.hypot(wn, we)
        return float(setting)

    def _wind_at(self, y: list[float], t_s: float) -> tuple[float, float, float]:
        alt = -y[dx.POS_D]
        wn, we, wd = self._steady_wind.velocity_ned_m_s(alt)
        an, ae, ad = y[dx.VEL_N] - wn, y[dx.VEL_E] - we, y[dx.VEL_D] - wd
        airspeed = math.sqrt(an * an + ae * ae + ad * ad)
        if self._turbulence is not None:
            tn, te, td = self._turbulence.step(max(alt, 0.0), airspeed, math.atan2(ae, an))
            wn, we, wd = wn + tn, we + te, wd + td
        if self._gusts:
            gn, ge, gd = gust_velocity_ned_m_s(self._gusts, t_s, airspeed)
            wn, we, wd = wn + gn, we + ge, wd + gd
        return wn, we, wd

    def thrust_n(self) -> float:
        a = self.actuators
        return a.throttle * a.engines_lit * self._thrust_per_engine_n

    def _inputs(self) -> StepInputs:
        a = self.actuators
        return StepInputs(
            thrust_n=self.thrust_n(),
            gimbal_pitch_rad=a.gimbal_pitch_rad,
            gimbal_yaw_rad=a.gimbal_yaw_rad,
            fins_rad=(a.fins_rad[0], a.fins_rad[1], a.fins_rad[2], a.fins_rad[3]),
            fins_deployed=a.fins_deployed,
            cold_gas=(a.cold_gas[0], a.cold_gas[1], a.cold_gas[2], a.cold_gas[3]),
            wrench_b=self._wrench_b,
            wind_ned_m_s=self._wind,
            disturbance_b_n_m=self._disturbance,
        )

    # --- contact ------------------------------------------------------------------------------------------
    def _contact(self, y: list[float]) -> tuple[float, bool]:
        legs = self.mission.vehicle.legs
        return lowest_point_alt_m(
            (y[dx.POS_N], y[dx.POS_E], y[dx.POS_D]),
            (y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z]),
            self.model.mass_model.x_cm_m(y[dx.MASS]),
            self.mission.vehicle.length_m,
            legs.footprint_radius_m if self.actuators.legs_deployed >= 1.0 else 0.0,
            legs.stowed_radius_m,
        )

    def _locate_contact(self, y0: list[float], inp: StepInputs) -> tuple[list[float], float]:
        """Bisect the step for the instant the lowest point reaches the deck; returns (state, fraction)."""
        low, high = 0.0, 1.0
        y_contact = rk4_step(self.model, y0, inp, self.dt_s)
        for _ in range(_CONTACT_BISECTIONS):
            mid = 0.5 * (low + high)
            y_mid = rk4_step(self.model, y0, inp, mid * self.dt_s)
            if self._contact(y_mid)[0] > 0.0:
                low = mid
            else:
                high, y_contact = mid, y_mid
        return y_contact, high

    # --- the frame --------------------------------------------------------------------------------------
    def advance(self, command: ActuatorCommand | None) -> None:
        """Integrate one FSW frame holding `command` (None: nothing received yet, so idle)."""
        cmd = command if command is not None else IDLE_COMMAND
        w, s = cmd.wrench, self._wrench_scale
        self._wrench_b = (w[0] * s[0], w[1] * s[1], w[2] * s[2], w[3] * s[3], w[4] * s[4], w[5] * s[5])
        self._held_inputs = None
        for _ in range(self.substeps):
            if self.finished is not None:
                break
            propellant_left = self.state[dx.MASS] > self.mission.vehicle.dry_mass_kg
            self.actuator_model.step(self.actuators, cmd, propellant_left)
            if not self.actuators.separated:
                continue  # still attached to the second stage: held at the separation state
            wind, self._next_wind = self._next_wind, None
            self._wind = wind if wind is not None else self._wind_at(self.state, self.mission_time_s)
            inp = self._held_inputs = self._inputs()
            y_next = rk4_step(self.model, self.state, inp, self.dt_s)
            if -y_next[dx.POS_D] <= self._reach_m and self._contact(y_next)[0] <= 0.0:
                y_next, fraction = self._locate_contact(self.state, inp)
                self.state = y_next
                self.mission_time_s += fraction * self.dt_s
                self.finished = self._classify()
                break
            self.state = y_next
            self.mission_time_s += self.dt_s
        self.frames += 1

    def prepare_next_frame(self) -> None:
        """The next frame's first physics step starts from the present state, and the wind there depends on no
        command: a server computes it while it waits for the FSW's answer, off the lockstep's critical path.
        Only once separated (attached, a step draws no turbulence) and while the flight goes on; the same
        draws in the same order, so the same flight."""
        if self._next_wind is None and self.actuators.separated and self.finished is None:
            self._next_wind = self._wind_at(self.state, self.mission_time_s)

    def observe(self) -> FrameOutput:
        """The frame's sensors and truth; call exactly once per frame (sensor timing counts frames)."""
        truth = self._truth()
        y = self.state
        sensors = self.sensors.sample(
            SensorTruth(
                t_s=self.frames * self.frame_dt_s,
                pos_ned_m=(y[dx.POS_N], y[dx.POS_E], y[dx.POS_D]),
                vel_ned_m_s=(y[dx.VEL_N], y[dx.VEL_E], y[dx.VEL_D]),
                q_wxyz=(y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z]),
                omega_b_rad_s=(y[dx.RATE_P], y[dx.RATE_Q], y[dx.RATE_R]),
                specific_force_b_m_s2=truth.loads.specific_force_b_m_s2
                if self.actuators.separated
                else (0.0, 0.0, 0.0),
                pressure_pa=truth.loads.air.pressure_pa,
                temperature_k=truth.loads.air.temperature_k,
            )
        )
        timed_out = self.finished is None and self.mission_time_s >= self.mission.simulation.time_limit_s - 1e-9
        return FrameOutput(sensors=sensors, truth=truth, touchdown=self.finished, timed_out=timed_out)

    def step_frame(self, command: ActuatorCommand | None) -> FrameOutput:
        self.advance(command)
        return self.observe()

    @property
    def time_usec(self) -> int:
        return round(self.frames * self.frame_dt_s * 1e6)

    def _truth(self) -> TruthSample:
        held = self._held_inputs
        loads = self.model.loads(self.state, held if held is not None else self._inputs())
        q = (self.state[dx.Q_W], self.state[dx.Q_X], self.state[dx.Q_Y], self.state[dx.Q_Z])
        a = self.actuators
        return TruthSample(
            t_s=self.mission_time_s,
            time_usec=self.time_usec,
            state=tuple(self.state),
            loads=loads,
            actuators=a.snapshot(),
            thrust_n=self.thrust_n() if self.state[dx.MASS] > self.mission.vehicle.dry_mass_kg else 0.0,
            wind_ned_m_s=self._wind,
            pitch_rad=thesis_pitch_rad(q, self.plane_heading_rad),
        )

    def _classify(self) -> Touchdown:
        y = self.state
        return classify(
            time_s=self.mission_time_s,
            vel_ned_m_s=(y[dx.VEL_N], y[dx.VEL_E], y[dx.VEL_D]),
            pos_ned_m=(y[dx.POS_N], y[dx.POS_E], y[dx.POS_D]),
            q=(y[dx.Q_W], y[dx.Q_X], y[dx.Q_Y], y[dx.Q_Z]),
            omega_b_rad_s=(y[dx.RATE_P], y[dx.RATE_Q], y[dx.RATE_R]),
            propellant_kg=y[dx.MASS] - self.mission.vehicle.dry_mass_kg,
            legs_deployed=self.actuators.legs_deployed >= 1.0,
            foot_first=self._contact(y)[1],
            limits=self.mission.touchdown_limits,
            deck_radius_m=self.mission.target.deck_radius_m,
        )
