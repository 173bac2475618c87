"""Shared test helpers: mission files from the repo, modified in memory."""

from __future__ import annotations

import copy
import os
from pathlib import Path
from typing import Any

import pytest
import yaml
from hypothesis import settings

from booster.mission import Mission, parse_mission

# The same examples on every run, so CI passes or fails on the code, not on the draw; HYPOTHESIS_PROFILE=explore
# draws new ones (and keeps what it finds in .hypothesis/).
settings.register_profile("ci", derandomize=True)
settings.register_profile("explore", derandomize=False)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

REPO = Path(__file__).resolve().parents[1]
MISSIONS = REPO / "missions"


def mission_dict(name: str) -> dict[str, Any]:
    data: dict[str, Any] = yaml.safe_load((MISSIONS / f"{name}.yaml").read_text(encoding="utf-8"))
    return data


def set_path(data: dict[str, Any], path: str, value: Any) -> None:
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        node = node.setdefault(key, {})
    node[keys[-1]] = value


def make_mission(name: str, **changes: Any) -> Mission:
    """A repo mission with `changes` applied; keys use `__` for dots (environment__aerodynamics=False)."""
    data = copy.deepcopy(mission_dict(name))
    for key, value in changes.items():
        set_path(data, key.replace("__", "."), value)
    return parse_mission(data, f"{name}.yaml (test)")


@pytest.fixture
def openloop() -> Mission:
    return make_mission("thesis_openloop")
