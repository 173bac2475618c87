"""Actuator dynamics: what the stage does with a command. Rate limits and first-order lags, engine ignition
delay, minimum throttle and lit-engine count, deployment times. Updated once per physics step; the forces
hold the resulting state over the step (zero-order hold).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from booster.mission import Vehicle
from booster.protocol import COLD_GAS_CHANNELS, FIN_CHANNELS, SWITCH_ON, Channel, ChannelScaling

# The channels as plain ints (indexing with the IntEnum calls its __index__): read once a frame, on the
# lockstep's critical path.
_THROTTLE, _GIMBAL_PITCH, _GIMBAL_YAW = int(Channel.THROTTLE), int(Channel.GIMBAL_PITCH), int(Channel.GIMBAL_YAW)
_ENGINES, _FINS_DEPLOY = int(Channel.ENGINES), int(Channel.FINS_DEPLOY)
_LEGS_DEPLOY, _SEPARATION = int(Channel.LEGS_DEPLOY), int(Channel.SEPARATION)
_FINS = tuple(int(c) for c in FIN_CHANNELS)
_COLD_GAS = tuple(int(c) for c in COLD_GAS_CHANNELS)


@dataclass(frozen=True, slots=True)
class ActuatorCommand:
    """The plant's reading of one HIL_ACTUATOR_CONTROLS vector (already validated), in physical units."""

    throttle: float
    gimbal_pitch_rad: float
    gimbal_yaw_rad: float
    fins_rad: tuple[float, float, float, float]
    cold_gas: tuple[float, float, float, float]  # normalised pod commands: 1z, 1y, 2z, 2y
    engines: int
    fins_deploy: bool
    legs_deploy: bool
    separate: bool
    wrench: tuple[float, float, float, float, float, float]  # ideal_wrench model: normalised Fx..Mz

    @staticmethod
    def from_controls(controls: list[float], scaling: ChannelScaling, ideal_wrench: bool) -> ActuatorCommand:
        if ideal_wrench:
            return ActuatorCommand(
                throttle=0.0,
                gimbal_pitch_rad=0.0,
                gimbal_yaw_rad=0.0,
                fins_rad=(0.0, 0.0, 0.0, 0.0),
                cold_gas=(0.0, 0.0, 0.0, 0.0),
                engines=round(controls[_ENGINES]),
                fins_deploy=controls[_FINS_DEPLOY] > SWITCH_ON,
                legs_deploy=controls[_LEGS_DEPLOY] > SWITCH_ON,
                separate=controls[_SEPARATION] > SWITCH_ON,
                wrench=(controls[0], controls[1], controls[2], controls[3], controls[4], controls[5]),
            )
        fin, gimbal = scaling.fin_max_rad, scaling.gimbal_max_rad
        f1, f2, f3, f4 = _FINS
        g1, g2, g3, g4 = _COLD_GAS
        return ActuatorCommand(
            throttle=controls[_THROTTLE],
            gimbal_pitch_rad=controls[_GIMBAL_PITCH] * gimbal,
            gimbal_yaw_rad=controls[_GIMBAL_YAW] * gimbal,
            fins_rad=(controls[f1] * fin, controls[f2] * fin, controls[f3] * fin, controls[f4] * fin),
            cold_gas=(controls[g1], controls[g2], controls[g3], controls[g4]),
            engines=round(controls[_ENGINES]),
            fins_deploy=controls[_FINS_DEPLOY] > SWITCH_ON,
            legs_deploy=controls[_LEGS_DEPLOY] > SWITCH_ON,
            separate=controls[_SEPARATION] > SWITCH_ON,
            wrench=(0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        )


IDLE_COMMAND = ActuatorCommand(
    throttle=0.0,
    gimbal_pitch_rad=0.0,
    gimbal_yaw_rad=0.0,
    fins_rad=(0.0, 0.0, 0.0, 0.0),
    cold_gas=(0.0, 0.0, 0.0, 0.0),
    engines=0,
    fins_deploy=False,
    legs_deploy=False,
    separate=False,
    wrench=(0.0,) * 6,
)


@dataclass(slots=True)
class ActuatorState:
    throttle: float = 0.0  # fraction of full thrust of each lit engine
    engines_lit: int = 0
    ignition_target: int = 0  # engines being lit
    ignition_remaining_s: float = 0.0
    gimbal_pitch_rad: float = 0.0
    gimbal_yaw_rad: float = 0.0
    fins_rad: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    cold_gas: list[float] = field(default_factory=lambda: [0.0, 0.0, 0.0, 0.0])
    fins_deployed: float = 0.0  # 0 stowed .. 1 deployed
    legs_deployed: float = 0.0
    separated: bool = False
    ignitions: int = 0

    def snapshot(self) -> ActuatorState:
        """A copy that the state's own later steps leave alone (its lists copied too): the truth log keeps one a
        frame. (`dataclasses.replace` took 4.0 us for the same, this 0.55.)"""
        return ActuatorState(
            self.throttle,
            self.engines_lit,
            self.ignition_target,
            self.ignition_remaining_s,
            self.gimbal_pitch_rad,
            self.gimbal_yaw_rad,
            self.fins_rad.copy(),
            self.cold_gas.copy(),
            self.fins_deployed,
            self.legs_deployed,
            self.separated,
            self.ignitions,
        )


def lag_rate_limited(current: float, command: float, alpha: float, max_step: float) -> float:
    """One step of a first-order lag (alpha = 1 - exp(-dt / tau)) whose change is also rate-limited."""
    change = (command - current) * alpha
    if change > max_step:
        change = max_step
    elif change < -max_step:
        change = -max_step
    return current + change


_TIME_EPS_S = 1e-9  # step counts of dt accumulate round-off; a switch due at step N must happen at N


def _latch(fraction: float) -> float:
    return 1.0 if fraction >= 1.0 - _TIME_EPS_S else fraction


def _clamp(value: float, low: float, high: float) -> float:
    return low if value < low else high if value > high else value


class ActuatorModel:
    def __init__(self, vehicle: Vehicle, dt_s: float) -> None:
        engines, fins, gas = vehicle.engines, vehicle.grid_fins, vehicle.cold_gas
        self._dt_s = dt_s
        self._min_throttle = engines.min_throttle
        self._ignition_delay_s = engines.ignition_delay_s
        self._throttle_alpha = 1.0 - math.exp(-dt_s / engines.throttle_time_constant_s)
        self._throttle_step = engines.throttle_rate_per_s * dt_s
        self._gimbal_alpha = 1.0 - math.exp(-dt_s / engines.gimbal_time_constant_s)
        self._gimbal_step = engines.gimbal_rate_rad_s * dt_s
        self._gimbal_max_rad = engines.gimbal_max_rad
        self._fin_alpha = 1.0 - math.exp(-dt_s / fins.time_constant_s)
        self._fin_step = fins.rate_rad_s * dt_s
        self._fin_max_rad = fins.delta_max_rad
        self._gas_alpha = 1.0 - math.exp(-dt_s / gas.time_constant_s)
        self._fin_deploy_step = dt_s / fins.deploy_time_s if fins.deploy_time_s > 0 else 1.0
        self._leg_deploy_step = dt_s / vehicle.legs.deploy_time_s if vehicle.legs.deploy_time_s > 0 else 1.0

    def step(self, state: ActuatorState, cmd: ActuatorCommand, propellant_left: bool) -> None:
        dt = self._dt_s
        if cmd.separate:
            state.separated = True
        self._step_engines(state, cmd, propellant_left, dt)
        state.gimbal_pitch_rad = lag_rate_limited(
            state.gimbal_pitch_rad,
            _clamp(cmd.gimbal_pitch_rad, -self._gimbal_max_rad, self._gimbal_max_rad),
            self._gimbal_alpha,
            self._gimbal_step,
        )
        state.gimbal_yaw_rad = lag_rate_limited(
            state.gimbal_yaw_rad,
            _clamp(cmd.gimbal_yaw_rad, -self._gimbal_max_rad, self._gimbal_max_rad),
            self._gimbal_alpha,
            self._gimbal_step,
        )
        fins = state.fins_rad
        for i in range(4):
            target = _clamp(cmd.fins_rad[i], -self._fin_max_rad, self._fin_max_rad)
            fins[i] = lag_rate_limited(fins[i], target, self._fin_alpha, self._fin_step)
        gas = state.cold_gas
        for i in range(4):
            gas[i] += (_clamp(cmd.cold_gas[i], -1.0, 1.0) - gas[i]) * self._gas_alpha
        # Deployment is one-way: grid fins and legs latch once out.
        if cmd.fins_deploy or state.fins_deployed > 0.0:
            state.fins_deployed = _latch(state.fins_deployed + self._fin_deploy_step)
        if cmd.legs_deploy or state.legs_deployed > 0.0:
            state.legs_deployed = _latch(state.legs_deployed + self._leg_deploy_step)

    def _step_engines(self, state: ActuatorState, cmd: ActuatorCommand, propellant_left: bool, dt: float) -> None:
        wanted = cmd.engines if propellant_left else 0
        if wanted == 0:
            state.engines_lit = 0
            state.ignition_target = 0
            state.ignition_remaining_s = 0.0
        elif wanted <= state.engines_lit:
            state.engines_lit = wanted  # shutting engines down is immediate
            state.ignition_target = 0  # and an ignition abandoned half-way starts over next time
            state.ignition_remaining_s = 0.0
        elif wanted > state.engines_lit:
            if state.ignition_target != wanted:
                state.ignition_target = wanted
                state.ignition_remaining_s = self._ignition_delay_s
                state.ignitions += 1
            state.ignition_remaining_s -= dt
            if state.ignition_remaining_s <= _TIME_EPS_S:
                if state.engines_lit == 0:
                    state.throttle = self._min_throttle  # a lit engine starts at its lowest setting
                state.engines_lit = wanted
                state.ignition_target = 0
        if state.engines_lit == 0:
            state.throttle = 0.0
            return
        target = _clamp(cmd.throttle, self._min_throttle, 1.0)
        state.throttle = lag_rate_limited(state.throttle, target, self._throttle_alpha, self._throttle_step)
