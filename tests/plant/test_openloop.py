"""Thesis section 5.6: the uncontrolled stage from table 3 moves like a projectile in its vertical plane,
gravity runs from about 9.57 to 9.81 m/s^2, and the speed falls sharply in the lower atmosphere."""

from __future__ import annotations

import csv
import itertools
from pathlib import Path

import pytest

from plant.open_loop import run_open_loop
from tests.conftest import make_mission


@pytest.fixture(scope="module")
def rows(tmp_path_factory: pytest.TempPathFactory) -> list[dict[str, float]]:
    out = tmp_path_factory.mktemp("openloop")
    run_open_loop(make_mission("thesis_openloop"), seed=1, out_dir=out)
    with (out / "truth.csv").open() as handle:
        return [{k: float(v) for k, v in row.items()} for row in csv.DictReader(handle)]


def test_no_motion_out_of_the_trajectory_plane(rows: list[dict[str, float]]) -> None:
    # Nothing pushes sideways (no wind, beta = 0, zero roll and yaw): east stays at zero to round-off.
    assert max(abs(r["pos_e_m"]) for r in rows) < 1e-6
    assert max(abs(r["vel_e_m_s"]) for r in rows) < 1e-8


def test_projectile_like(rows: list[dict[str, float]]) -> None:
    # Starting 246.9 m/s downwards: the height only falls and the range only grows, over ~110 s.
    alts = [r["alt_m"] for r in rows]
    assert all(b < a for a, b in itertools.pairwise(alts))
    assert all(r["vel_n_m_s"] > 0.0 for r in rows)
    assert rows[0]["vel_d_m_s"] == pytest.approx(246.9, abs=0.5)  # errata's reading of table 3
    assert rows[0]["vel_n_m_s"] == pytest.approx(2822.5, abs=0.5)
    assert 90.0 < rows[-1]["t_s"] < 130.0
    assert rows[-1]["alt_m"] < 50.0  # the last row is the ground contact


def test_gravity_range(rows: list[dict[str, float]]) -> None:
    # Thesis: "from 9.58 to 9.81 approximately"; eq. 17-18 give 9.568 at 80 km and 9.807 at the ground.
    assert rows[0]["gravity_m_s2"] == pytest.approx(9.568, abs=1e-3)
    assert rows[-1]["gravity_m_s2"] == pytest.approx(9.807, abs=1e-3)


def test_speed_falls_sharply_in_the_lower_atmosphere(rows: list[dict[str, float]]) -> None:
    peak = max(r["speed_m_s"] for r in rows)
    at_20_km = min(rows, key=lambda r: abs(r["alt_m"] - 20_000.0))["speed_m_s"]
    assert at_20_km > 0.95 * peak  # the thin upper air barely slows it
    assert rows[-1]["speed_m_s"] < 0.7 * peak  # the dense lower air takes away over 30 % of the speed
    assert max(r["dynamic_pressure_pa"] for r in rows) > 1e6


def test_truth_csv_shape(rows: list[dict[str, float]], tmp_path: Path) -> None:
    # One row per 10 ms FSW frame from separation on.
    dts = {round(b["t_s"] - a["t_s"], 9) for a, b in itertools.pairwise(rows[:-1])}
    assert dts == {0.01}
    assert rows[-1]["t_s"] - rows[-2]["t_s"] <= 0.01 + 1e-9
