"""booster.mission: every repo mission loads, and every error names the file, the key path, the value and
what is allowed."""

from __future__ import annotations

import copy
import math
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from booster.mission import Mission, MissionError, load_mission, parse_mission
from booster.protocol import Channel
from tests.conftest import MISSIONS, mission_dict, set_path

MISSION_FILES = sorted(MISSIONS.glob("*.yaml"))
BASE = "terminal_descent"


def _changed(**changes: Any) -> dict[str, Any]:
    """terminal_descent as a raw mapping with `changes` applied (`__` for dots, as in make_mission)."""
    data = copy.deepcopy(mission_dict(BASE))
    for key, value in changes.items():
        set_path(data, key.replace("__", "."), value)
    return data


def _write(tmp_path: Path, data: Any, name: str = "bad_mission.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    return path


def _error(data: Any, source: str = "probe.yaml") -> str:
    with pytest.raises(MissionError) as info:
        parse_mission(data, source)
    return str(info.value)


def _line_with(message: str, needle: str) -> str:
    """The one line of a multi-error message that mentions `needle`."""
    lines = [line for line in message.splitlines() if needle in line]
    assert len(lines) == 1, f"expected one line naming {needle!r} in:\n{message}"
    return lines[0]


# --- the repo's missions ----------------------------------------------------------------------------------
def test_there_are_missions_to_check() -> None:
    assert len(MISSION_FILES) >= 4, MISSION_FILES


@pytest.mark.parametrize("path", MISSION_FILES, ids=[p.stem for p in MISSION_FILES])
def test_repo_mission_loads_with_whole_substeps(path: Path) -> None:
    mission = load_mission(path)
    assert isinstance(mission, Mission)
    assert mission.name
    ratio = mission.simulation.physics_rate_hz / mission.fsw.rate_hz
    # Rates are small decimal numbers: a whole ratio is exact to far better than 1e-9.
    assert ratio >= 1.0
    assert math.isclose(ratio, round(ratio), abs_tol=1e-9)
    assert mission.substeps == round(ratio)


# --- one error at a time ----------------------------------------------------------------------------------
def test_negative_isp_names_file_path_value_and_bound(tmp_path: Path) -> None:
    path = _write(tmp_path, _changed(vehicle__engines__isp_s=-282.5))
    with pytest.raises(MissionError) as info:
        load_mission(path)
    line = _line_with(str(info.value), "vehicle.engines.isp_s")
    assert str(path) in line
    assert "-282.5" in line
    assert "greater than 0" in line  # what is allowed


@settings(max_examples=40, deadline=None)
@given(isp=st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
def test_any_non_positive_isp_is_refused_with_its_value(isp: float) -> None:
    line = _line_with(_error(_changed(vehicle__engines__isp_s=isp)), "vehicle.engines.isp_s")
    assert repr(isp) in line


def test_unknown_key_is_reported_as_unknown_with_its_path(tmp_path: Path) -> None:
    path = _write(tmp_path, _changed(vehicle__engines__thrust_kn=845.0))
    with pytest.raises(MissionError) as info:
        load_mission(path)
    line = _line_with(str(info.value), "vehicle.engines.thrust_kn")
    assert str(path) in line
    assert "unknown key" in line


def test_unknown_top_level_key_is_reported() -> None:
    line = _line_with(_error(_changed(landing_pad={"x": 1})), "landing_pad")
    assert "unknown key" in line


@pytest.mark.parametrize("key_path", ["vehicle.engines.isp_s", "touchdown_limits.max_tilt_deg", "sensors"])
def test_missing_required_key_names_its_path(tmp_path: Path, key_path: str) -> None:
    data = _changed()
    *parents, leaf = key_path.split(".")
    node = data
    for key in parents:
        node = node[key]
    del node[leaf]
    path = _write(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    line = _line_with(str(info.value), f": {key_path}: ")
    assert str(path) in line
    assert "missing" in line


def test_physics_rate_not_a_multiple_of_fsw_rate_is_refused_with_both_numbers() -> None:
    message = _error(_changed(simulation__physics_rate_hz=150.0, fsw__rate_hz=100.0))
    assert "simulation.physics_rate_hz (150.0)" in message
    assert "fsw.rate_hz (100.0)" in message
    assert "whole multiple" in message


def test_physics_rate_below_fsw_rate_is_refused() -> None:
    message = _error(_changed(simulation__physics_rate_hz=50.0, fsw__rate_hz=100.0))
    assert "50.0" in message and "100.0" in message


@settings(max_examples=30, deadline=None)
@given(fsw_hz=st.sampled_from([10.0, 50.0, 100.0, 250.0]), k=st.integers(1, 20))
def test_whole_multiples_are_accepted_as_substeps(fsw_hz: float, k: int) -> None:
    mission = parse_mission(_changed(simulation__physics_rate_hz=k * fsw_hz, fsw__rate_hz=fsw_hz))
    assert mission.substeps == k


@settings(max_examples=30, deadline=None)
@given(
    fsw_hz=st.sampled_from([10.0, 50.0, 100.0, 250.0]),
    k=st.integers(1, 20),
    fraction=st.floats(0.01, 0.99),
)
def test_fractional_multiples_are_refused(fsw_hz: float, k: int, fraction: float) -> None:
    physics_hz = (k + fraction) * fsw_hz
    message = _error(_changed(simulation__physics_rate_hz=physics_hz, fsw__rate_hz=fsw_hz))
    assert repr(physics_hz) in message
    assert repr(fsw_hz) in message


@pytest.mark.parametrize(
    "extra",
    [
        {"initial_state__vel_body_m_s": [0.0, 0.0, 290.0]},
        {"initial_state__speed_m_s": 290.0, "initial_state__alpha_deg": 2.0},
    ],
    ids=["ned_and_body", "ned_and_speed_alpha"],
)
def test_velocity_given_two_ways_is_refused(extra: dict[str, Any]) -> None:
    line = _line_with(_error(_changed(**extra)), "initial_state")
    assert "exactly one way" in line


def test_velocity_given_no_way_is_refused() -> None:
    line = _line_with(_error(_changed(initial_state__vel_ned_m_s=None)), "initial_state")
    assert "exactly one way" in line


def test_speed_without_alpha_is_refused() -> None:
    message = _error(_changed(initial_state__vel_ned_m_s=None, initial_state__speed_m_s=290.0))
    assert "speed_m_s and alpha_deg go together" in message


def test_min_throttle_above_one_is_refused() -> None:
    line = _line_with(_error(_changed(vehicle__engines__min_throttle=1.5)), "vehicle.engines.min_throttle")
    assert "1.5" in line
    assert "less than or equal to 1" in line


def test_unknown_open_loop_channel_is_refused_with_the_allowed_names() -> None:
    schedule = [{"t_s": 0.0, "controls": {"THROTTLE": 0.5}}, {"t_s": 1.0, "controls": {"THRUST": 1.0}}]
    message = _error(_changed(open_loop__schedule=schedule))
    line = _line_with(message, "THRUST")
    assert "open_loop.schedule[1].controls" in line
    assert "unknown channel" in line
    for name in Channel.__members__:
        assert repr(name) in line, name


# --- several at once --------------------------------------------------------------------------------------
def test_several_errors_are_all_reported_one_per_line(tmp_path: Path) -> None:
    data = _changed(
        vehicle__engines__isp_s=-1.0,
        vehicle__engines__thrust_kn=845.0,
        vehicle__legs__deploy_time_s=-3.0,
        target__deck_radius_m="wide",
    )
    del data["touchdown_limits"]["max_tilt_deg"]
    path = _write(tmp_path, data)
    with pytest.raises(MissionError) as info:
        load_mission(path)
    lines = str(info.value).splitlines()
    assert len(lines) == 5, lines
    assert all(line.startswith(f"{path}: ") for line in lines)
    for needle, detail in [
        ("vehicle.engines.isp_s", "-1.0"),
        ("vehicle.engines.thrust_kn", "unknown key"),
        ("vehicle.legs.deploy_time_s", "-3.0"),
        ("target.deck_radius_m", "'wide'"),
        ("touchdown_limits.max_tilt_deg", "missing"),
    ]:
        assert detail in _line_with(str(info.value), needle)


# --- --set overrides --------------------------------------------------------------------------------------
def test_override_takes_effect() -> None:
    path = MISSIONS / f"{BASE}.yaml"
    assert load_mission(path).simulation.time_limit_s == 120.0  # the file's value, so the override shows
    assert load_mission(path, overrides=("simulation.time_limit_s=30",)).simulation.time_limit_s == 30.0


def test_overrides_parse_yaml_values_and_apply_in_order() -> None:
    mission = load_mission(
        MISSIONS / f"{BASE}.yaml",
        overrides=(
            "initial_state.vel_ned_m_s=[1.5, -2, 250]",
            "environment.aerodynamics=false",
            "simulation.time_limit_s=10",
            "simulation.time_limit_s=20",
        ),
    )
    assert mission.initial_state.vel_ned_m_s == (1.5, -2.0, 250.0)
    assert mission.environment.aerodynamics is False
    assert mission.simulation.time_limit_s == 20.0


def test_override_to_a_bad_value_is_reported_with_its_path() -> None:
    with pytest.raises(MissionError) as info:
        load_mission(MISSIONS / f"{BASE}.yaml", overrides=("vehicle.engines.isp_s=-7",))
    assert "-7" in _line_with(str(info.value), "vehicle.engines.isp_s")


@pytest.mark.parametrize("assignment", ["simulation.time_limit_s", "simulation.time_limit_s:30", ""])
def test_malformed_override_raises_mission_error(assignment: str) -> None:
    with pytest.raises(MissionError) as info:
        load_mission(MISSIONS / f"{BASE}.yaml", overrides=(assignment,))
    assert repr(assignment) in str(info.value)
    assert "key.path=value" in str(info.value)


@pytest.mark.parametrize("assignment", ["name.first=x", "name.first.second=x"])
def test_override_through_a_scalar_raises_mission_error(assignment: str) -> None:
    # `name` is a string: nothing can be set below it.
    with pytest.raises(MissionError) as info:
        load_mission(MISSIONS / f"{BASE}.yaml", overrides=(assignment,))
    assert f"--set {assignment!r}" in str(info.value)
    assert "mapping" in str(info.value)


# --- files that are not missions --------------------------------------------------------------------------
def test_not_yaml_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "broken.yaml"
    path.write_text("name: [unclosed\nvehicle: {\n", encoding="utf-8")
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert str(info.value).startswith(f"{path}: ")
    assert "not valid YAML" in str(info.value)


@pytest.mark.parametrize(
    ("text", "kind"), [("- a\n- b\n", "list"), ("just words\n", "str"), ("", "NoneType"), ("42\n", "int")]
)
def test_non_mapping_top_level_names_the_file(tmp_path: Path, text: str, kind: str) -> None:
    path = tmp_path / "scalar.yaml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert str(info.value).startswith(f"{path}: ")
    assert "must be a mapping" in str(info.value)
    assert kind in str(info.value)


def test_missing_file_names_the_file(tmp_path: Path) -> None:
    path = tmp_path / "no_such_mission.yaml"
    with pytest.raises(MissionError) as info:
        load_mission(path)
    assert str(info.value).startswith(f"{path}: ")
    assert "cannot read" in str(info.value)
