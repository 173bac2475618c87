"""plant.actuators (ignition delay, minimum throttle, rate and deflection limits, latches) and
booster.protocol.validate_controls (what a HIL_ACTUATOR_CONTROLS vector may hold)."""

from __future__ import annotations

import itertools
import math
from dataclasses import replace
from typing import Any

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.mission import Vehicle
from booster.protocol import (
    CHANNEL_RANGE,
    N_CHANNELS,
    ActuatorValueError,
    Channel,
    ChannelScaling,
    WrenchChannel,
    validate_controls,
)
from plant.actuators import IDLE_COMMAND, ActuatorCommand, ActuatorModel, ActuatorState
from tests.conftest import make_mission

VEHICLE: Vehicle = make_mission("terminal_descent").vehicle
ENGINES, FINS, LEGS = VEHICLE.engines, VEHICLE.grid_fins, VEHICLE.legs
DT = 1.0 / 200.0  # terminal_descent's physics step
# Rate limits are `change = clamp(..., +-rate * dt)`: one rounding of the sum, so 1e-12 covers it.
RATE_TOL = 1e-12
# Delays and deployments count down/up in float steps of dt: the switch may come one step late.
STEP_TOL_S = DT + 1e-9


def _cmd(**changes: Any) -> ActuatorCommand:
    return replace(IDLE_COMMAND, **changes)


def _model(vehicle: Vehicle = VEHICLE) -> ActuatorModel:
    return ActuatorModel(vehicle, DT)


def _run(model: ActuatorModel, state: ActuatorState, cmd: ActuatorCommand, steps: int, fuel: bool = True) -> None:
    for _ in range(steps):
        model.step(state, cmd, fuel)


def _lit(engines: int = 1, throttle: float = 1.0) -> tuple[ActuatorModel, ActuatorState]:
    """A model and a state with `engines` lit (ignition delay over) at the lowest throttle setting."""
    model, state = _model(), ActuatorState()
    cmd = _cmd(engines=engines, throttle=throttle)
    for _ in range(round(2 * ENGINES.ignition_delay_s / DT)):
        model.step(state, cmd, True)
        if state.engines_lit == engines:
            return model, state
    pytest.fail("the engines never lit")


def _first_step(model: ActuatorModel, state: ActuatorState, cmd: ActuatorCommand, done: Any) -> int:
    for n in range(1, 100_000):
        model.step(state, cmd, True)
        if done(state):
            return n
    pytest.fail("never happened")


# --- engines --------------------------------------------------------------------------------------------
def test_the_vehicle_is_the_one_the_numbers_assume() -> None:
    assert (ENGINES.ignition_delay_s, ENGINES.min_throttle, ENGINES.throttle_rate_per_s) == (1.5, 0.4, 0.5)
    assert (FINS.deploy_time_s, LEGS.deploy_time_s) == (2.0, 3.0)


@pytest.mark.parametrize("delay_s", [ENGINES.ignition_delay_s, 0.3, 0.0])
def test_ignition_delay(delay_s: float) -> None:
    vehicle = make_mission("terminal_descent", vehicle__engines__ignition_delay_s=delay_s).vehicle
    model, state = _model(vehicle), ActuatorState()
    cmd = _cmd(engines=1, throttle=1.0)
    history: list[tuple[int, float]] = []
    for _ in range(round((delay_s + 1.0) / DT)):
        model.step(state, cmd, True)
        history.append((state.engines_lit, state.throttle))
    first = next(n for n, (lit, _) in enumerate(history, start=1) if lit)
    assert abs(first * DT - delay_s) <= STEP_TOL_S, first * DT
    assert first >= 1
    assert all(lit == 0 and throttle == 0.0 for lit, throttle in history[: first - 1])
    assert all(lit == 1 for lit, _ in history[first - 1 :])
    assert state.ignitions == 1


def test_no_thrust_during_ignition_of_more_engines() -> None:
    """Lighting the outer pair while the centre burns: one engine burns on, three only after the delay."""
    model, state = _lit(engines=1)
    first = _first_step(model, state, _cmd(engines=3, throttle=1.0), lambda s: s.engines_lit != 1)
    assert state.engines_lit == 3
    assert abs(first * DT - ENGINES.ignition_delay_s) <= STEP_TOL_S


def test_lit_engine_starts_at_min_throttle() -> None:
    model, state = _model(), ActuatorState()
    _first_step(model, state, _cmd(engines=1, throttle=0.0), lambda s: s.engines_lit == 1)
    assert state.throttle == ENGINES.min_throttle


def test_throttle_never_below_min_while_lit() -> None:
    model, state = _lit(throttle=1.0)
    _run(model, state, _cmd(engines=1, throttle=1.0), round(3.0 / DT))
    assert state.throttle == pytest.approx(1.0, abs=1e-6)  # 3 s at 0.5/s then the 0.1 s lag: at full
    trace = []
    for _ in range(round(5.0 / DT)):
        model.step(state, _cmd(engines=1, throttle=0.0), True)
        trace.append(state.throttle)
    # The lag never overshoots its clamped target (alpha < 1, rounding is monotonic): no tolerance needed.
    assert min(trace) >= ENGINES.min_throttle
    assert trace[-1] == pytest.approx(ENGINES.min_throttle, abs=1e-9)
    assert state.engines_lit == 1


def test_throttle_rate_limit_binds() -> None:
    model, state = _lit(throttle=0.0)
    before = state.throttle
    model.step(state, _cmd(engines=1, throttle=1.0), True)
    # The 0.1 s lag alone would move 0.6 * (1 - exp(-0.05)) = 0.029 per step: the rate limit is smaller.
    assert state.throttle - before == pytest.approx(ENGINES.throttle_rate_per_s * DT, abs=RATE_TOL)


throttle_program = st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 60)), min_size=1, max_size=12)


@settings(max_examples=60, deadline=None)
@given(program=throttle_program)
def test_throttle_stays_in_range_and_rate_limited(program: list[tuple[float, int]]) -> None:
    model, state = _lit()
    limit = ENGINES.throttle_rate_per_s * DT
    for throttle, hold in program:
        for _ in range(hold):
            before = state.throttle
            model.step(state, _cmd(engines=1, throttle=throttle), True)
            assert state.engines_lit == 1
            assert ENGINES.min_throttle <= state.throttle <= 1.0
            assert abs(state.throttle - before) <= limit + RATE_TOL


@pytest.mark.parametrize(("lit", "wanted"), [(1, 0), (3, 0), (3, 1)])
def test_shutdown_is_immediate(lit: int, wanted: int) -> None:
    model, state = _lit(engines=lit)
    _run(model, state, _cmd(engines=lit, throttle=0.8), 100)
    model.step(state, _cmd(engines=wanted, throttle=0.8), True)
    assert state.engines_lit == wanted
    if wanted == 0:
        assert state.throttle == 0.0
    else:
        assert state.throttle > ENGINES.min_throttle  # the engine left burning keeps its setting


def test_no_propellant_puts_the_engines_out() -> None:
    model, state = _lit(engines=3)
    model.step(state, _cmd(engines=3, throttle=1.0), False)
    assert state.engines_lit == 0
    assert state.throttle == 0.0
    _run(model, state, _cmd(engines=3, throttle=1.0), round(3 * ENGINES.ignition_delay_s / DT), fuel=False)
    assert state.engines_lit == 0  # and they cannot be relit without propellant


def test_abandoned_ignition_restarts_the_full_delay() -> None:
    model, state = _lit(engines=1)
    _run(model, state, _cmd(engines=3, throttle=1.0), round(1.4 / DT))  # 0.1 s short of lighting
    assert state.engines_lit == 1
    _run(model, state, _cmd(engines=1, throttle=1.0), round(1.0 / DT))  # changed its mind
    first = _first_step(model, state, _cmd(engines=3, throttle=1.0), lambda s: s.engines_lit == 3)
    assert abs(first * DT - ENGINES.ignition_delay_s) <= STEP_TOL_S, first * DT


# --- gimbal and fins ------------------------------------------------------------------------------------
def test_gimbal_and_fin_rate_limits_bind_and_deflections_saturate() -> None:
    model, state = _model(), ActuatorState()
    big = _cmd(gimbal_pitch_rad=1.0, gimbal_yaw_rad=-1.0, fins_rad=(1.0, -1.0, 1.0, -1.0))
    model.step(state, big, True)
    # The 0.05 s lags alone would move more than the rate allows in a step (5 deg * 0.095 > 0.1 deg).
    assert state.gimbal_pitch_rad == pytest.approx(ENGINES.gimbal_rate_rad_s * DT, abs=RATE_TOL)
    assert state.gimbal_yaw_rad == pytest.approx(-ENGINES.gimbal_rate_rad_s * DT, abs=RATE_TOL)
    assert state.fins_rad[0] == pytest.approx(FINS.rate_rad_s * DT, abs=RATE_TOL)
    _run(model, state, big, round(5.0 / DT))
    # 5 s is over 4 s of rate limit and then 20 lag time constants: at the limit to 1e-9 rad.
    assert state.gimbal_pitch_rad == pytest.approx(ENGINES.gimbal_max_rad, abs=1e-9)
    assert state.gimbal_yaw_rad == pytest.approx(-ENGINES.gimbal_max_rad, abs=1e-9)
    for fin, sign in zip(state.fins_rad, (1, -1, 1, -1), strict=True):
        assert fin == pytest.approx(sign * FINS.delta_max_rad, abs=1e-9)


angle = st.floats(-1.0, 1.0)  # rad: well past both limits (5 and 20 deg) either way
deflection_program = st.lists(
    st.tuples(st.tuples(angle, angle), st.tuples(angle, angle, angle, angle), st.integers(1, 40)),
    min_size=1,
    max_size=15,
)


@settings(max_examples=80, deadline=None)
@given(program=deflection_program)
def test_gimbal_and_fins_respect_rate_and_deflection_limits(
    program: list[tuple[tuple[float, float], tuple[float, float, float, float], int]],
) -> None:
    model, state = _model(), ActuatorState()
    g_max, g_step = ENGINES.gimbal_max_rad, ENGINES.gimbal_rate_rad_s * DT
    f_max, f_step = FINS.delta_max_rad, FINS.rate_rad_s * DT
    for (pitch, yaw), fins, hold in program:
        cmd = _cmd(gimbal_pitch_rad=pitch, gimbal_yaw_rad=yaw, fins_rad=fins)
        for _ in range(hold):
            before_g = (state.gimbal_pitch_rad, state.gimbal_yaw_rad)
            before_f = tuple(state.fins_rad)  # the state's list is updated in place
            model.step(state, cmd, True)
            for old, new in zip(before_g, (state.gimbal_pitch_rad, state.gimbal_yaw_rad), strict=True):
                assert abs(new) <= g_max + RATE_TOL
                assert abs(new - old) <= g_step + RATE_TOL
            for old, new in zip(before_f, state.fins_rad, strict=True):
                assert abs(new) <= f_max + RATE_TOL
                assert abs(new - old) <= f_step + RATE_TOL


def test_from_controls_scales_to_the_limits() -> None:
    scaling = ChannelScaling(ENGINES.gimbal_max_rad, FINS.delta_max_rad, VEHICLE.cold_gas.thrust_max_n)
    controls = [0.0] * N_CHANNELS
    controls[Channel.THROTTLE] = 0.7
    controls[Channel.GIMBAL_PITCH] = 1.0
    controls[Channel.GIMBAL_YAW] = -0.5
    controls[Channel.FIN_3] = -1.0
    controls[Channel.ENGINES] = 3.0
    controls[Channel.LEGS_DEPLOY] = 0.6
    cmd = ActuatorCommand.from_controls(controls, scaling, ideal_wrench=False)
    assert cmd.throttle == 0.7
    assert cmd.gimbal_pitch_rad == ENGINES.gimbal_max_rad
    assert cmd.gimbal_yaw_rad == -0.5 * ENGINES.gimbal_max_rad
    assert cmd.fins_rad == (0.0, 0.0, -FINS.delta_max_rad, 0.0)
    assert (cmd.engines, cmd.legs_deploy, cmd.fins_deploy, cmd.separate) == (3, True, False, False)


# --- latches ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("field", "command", "deploy_s"),
    [
        ("fins_deployed", "fins_deploy", FINS.deploy_time_s),
        ("legs_deployed", "legs_deploy", LEGS.deploy_time_s),
    ],
)
def test_deployment_latches(field: str, command: str, deploy_s: float) -> None:
    model, state = _model(), ActuatorState()
    _run(model, state, IDLE_COMMAND, 100)
    assert getattr(state, field) == 0.0  # nothing deploys uncommanded
    model.step(state, _cmd(**{command: True}), True)  # one frame of command, then it drops
    trace = [getattr(state, field)]
    for _ in range(round(2 * deploy_s / DT)):
        model.step(state, IDLE_COMMAND, True)
        trace.append(getattr(state, field))
    assert all(b >= a for a, b in itertools.pairwise(trace))
    first = next(n for n, value in enumerate(trace, start=1) if value >= 1.0)
    assert abs(first * DT - deploy_s) <= STEP_TOL_S, first * DT
    assert all(value == 1.0 for value in trace[first - 1 :])


def test_separation_latches() -> None:
    model, state = _model(), ActuatorState()
    _run(model, state, IDLE_COMMAND, 10)
    assert not state.separated
    model.step(state, _cmd(separate=True), True)
    assert state.separated
    _run(model, state, IDLE_COMMAND, 100)
    assert state.separated


# --- validate_controls --------------------------------------------------------------------------------------
def _vector(**values: float) -> list[float]:
    controls = [0.0] * N_CHANNELS
    for name, value in values.items():
        controls[Channel[name]] = value
    return controls


def test_valid_vector_comes_back_as_floats() -> None:
    controls = _vector(THROTTLE=0.5, GIMBAL_PITCH=-1.0, FIN_4=1.0, ENGINES=3.0, SEPARATION=1.0)
    values = validate_controls(tuple(controls), ideal_wrench=False)
    assert values == controls
    assert all(type(v) is float for v in values)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
@pytest.mark.parametrize("channel", [Channel.THROTTLE, Channel.FIN_2, Channel.ENGINES, Channel.SPARE])
def test_non_finite_names_the_channel_index(bad: float, channel: Channel) -> None:
    controls = _vector()
    controls[channel] = bad
    with pytest.raises(ActuatorValueError) as info:
        validate_controls(controls, ideal_wrench=False)
    assert f"controls[{int(channel)}]" in str(info.value)
    assert "not finite" in str(info.value)


def test_non_finite_names_the_channel_name() -> None:
    with pytest.raises(ActuatorValueError) as info:
        validate_controls(_vector(FIN_2=math.nan), ideal_wrench=False)
    assert "FIN_2" in str(info.value)


def _outside(channel: Channel) -> st.SearchStrategy[tuple[Channel, float]]:
    low, high = CHANNEL_RANGE[channel]
    below = st.floats(max_value=low, exclude_max=True, allow_nan=False, allow_infinity=False)
    above = st.floats(min_value=high, exclude_min=True, allow_nan=False, allow_infinity=False)
    return st.tuples(st.just(channel), below | above)


@settings(max_examples=100, deadline=None)
@given(case=st.sampled_from(list(Channel)).flatmap(_outside))
def test_out_of_range_names_index_name_value_and_range(case: tuple[Channel, float]) -> None:
    channel, value = case
    controls = _vector()
    controls[channel] = value
    with pytest.raises(ActuatorValueError) as info:
        validate_controls(controls, ideal_wrench=False)
    low, high = CHANNEL_RANGE[channel]
    message = str(info.value)
    assert f"controls[{int(channel)}] ({channel.name}) = {value!r}" in message
    assert f"[{low}, {high}]" in message


@pytest.mark.parametrize("length", [0, 8, N_CHANNELS - 1, N_CHANNELS + 1])
def test_wrong_length_is_refused(length: int) -> None:
    with pytest.raises(ActuatorValueError) as info:
        validate_controls([0.0] * length, ideal_wrench=False)
    assert f"has {length} values, expected {N_CHANNELS}" in str(info.value)


@pytest.mark.parametrize("engines", [2.0, 0.5, 2.999])
def test_engine_count_must_be_0_1_or_3(engines: float) -> None:
    with pytest.raises(ActuatorValueError) as info:
        validate_controls(_vector(ENGINES=engines), ideal_wrench=False)
    message = str(info.value)
    assert f"controls[{int(Channel.ENGINES)}] (ENGINES)" in message
    assert repr(engines) in message
    assert "(0, 1, 3)" in message


@pytest.mark.parametrize("engines", [0.0, 1.0, 3.0])
def test_engine_counts_accepted(engines: float) -> None:
    assert validate_controls(_vector(ENGINES=engines), ideal_wrench=False)[Channel.ENGINES] == engines


def test_full_mode_refuses_negative_throttle() -> None:
    with pytest.raises(ActuatorValueError, match="THROTTLE"):
        validate_controls(_vector(THROTTLE=-1.0), ideal_wrench=False)


@settings(max_examples=60, deadline=None)
@given(wrench=st.lists(st.floats(-1.0, 1.0), min_size=6, max_size=6))
def test_ideal_wrench_channels_accept_minus_one_to_one(wrench: list[float]) -> None:
    controls = wrench + [0.0] * (N_CHANNELS - 6)
    assert validate_controls(controls, ideal_wrench=True) == controls


@pytest.mark.parametrize("channel", list(WrenchChannel))
@pytest.mark.parametrize("value", [-1.0, 1.0])
def test_ideal_wrench_extremes_accepted(channel: WrenchChannel, value: float) -> None:
    controls = [0.0] * N_CHANNELS
    controls[channel] = value
    assert validate_controls(controls, ideal_wrench=True)[channel] == value


@pytest.mark.parametrize("channel", list(WrenchChannel))
def test_ideal_wrench_out_of_range_names_the_wrench_channel(channel: WrenchChannel) -> None:
    controls = [0.0] * N_CHANNELS
    controls[channel] = 1.25
    with pytest.raises(ActuatorValueError) as info:
        validate_controls(controls, ideal_wrench=True)
    assert f"controls[{int(channel)}] ({channel.name}) = 1.25 outside [-1.0, 1.0]" in str(info.value)


@given(
    values=st.lists(st.floats(allow_nan=False), min_size=14, max_size=14),
    counts=st.lists(st.integers(0, 3), min_size=3, max_size=3),
    separated=st.booleans(),
)
def test_a_snapshot_is_an_equal_copy_that_later_steps_leave_alone(
    values: list[float], counts: list[int], separated: bool
) -> None:
    """Every field, in the constructor's order (a field added to the state and not to `snapshot` fails here)."""
    state = ActuatorState(
        values[0], counts[0], counts[1], values[1], values[2], values[3],
        values[4:8], values[8:12], values[12], values[13], separated, counts[2],
    )  # fmt: skip
    copy = state.snapshot()
    assert copy == replace(state, fins_rad=list(state.fins_rad), cold_gas=list(state.cold_gas))
    state.fins_rad[0] += 1.0
    state.cold_gas[3] += 1.0
    state.throttle += 1.0
    assert copy.fins_rad == values[4:8] and copy.cold_gas == values[8:12] and copy.throttle == values[0]
