"""The main mission end to end in lockstep over the in-memory transport: every phase in order, the estimator
against the plant's truth, and a controlled touchdown."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from groundstation.nav_check import nav_errors
from tests.conftest import make_mission
from tests.e2e.inprocess import InProcessRun, fly_inprocess

# Golden flights: seeds that land with the current guidance (20 of 20 land; benchmarks/bench_fsw.py prints
# the rate over 20). A change that breaks one of them breaks a landing that worked.
# Seed 19 is the hardest: an 8.8 m/s deck wind, whose push the 5 deg touchdown lean cannot hold alone.
GOLDEN_SEEDS = (2, 4, 6, 19)
# The phases and the estimator are checked on seed 1.
ESTIMATOR_SEED = 1
# The 3-D convex burn (GDN_PDG = 1, fsw/burn_guidance.py) lands 17 of seeds 1-20, 14 within 10 m (the speed
# profile: 20 and 20); seed 2 lands 1.8 m off.
PDG_SEED = 2


def assert_landed(run: InProcessRun) -> None:
    """Issue 3's touchdown, judged by the plant's truth: the mission's limits, 10 m of the target, propellant
    left."""
    td = run.touchdown
    assert td is not None
    assert td.outcome == "landed", td.outcome_reason
    assert td.vertical_speed_m_s <= 2.0
    assert td.horizontal_speed_m_s <= 1.0
    assert td.tilt_deg <= 5.0
    assert td.miss_distance_m <= 10.0
    assert td.propellant_remaining_kg > 1000.0


@pytest.fixture(scope="module")
def flight(tmp_path_factory: pytest.TempPathFactory) -> tuple[InProcessRun, Path]:
    out = tmp_path_factory.mktemp("f9")
    return fly_inprocess(make_mission("f9_downrange"), ESTIMATOR_SEED, out), out


def test_every_phase_in_order(flight: tuple[InProcessRun, Path]) -> None:
    _, out = flight
    modes = [m["mode"] for m in json.loads((out / "fsw.json").read_text())["modes"]]
    assert modes[:7] == ["STANDBY", "COAST", "FLIP", "ENTRY_BURN", "AERO_DESCENT", "LANDING_BURN", "LANDED"]


def test_estimator_against_truth(flight: tuple[InProcessRun, Path]) -> None:
    _, out = flight
    errors = nav_errors(out / "nav.csv", out / "truth.csv")
    assert errors.samples > 20_000  # the whole flight, frame by frame
    # Issue 3's bounds through the flight: 5 m, 0.5 m/s, 0.5 deg (measured 0.94 m, 0.14 m/s, 0.17 deg; the
    # attitude was 0.41 deg while the handover prior was 1 deg: GPS noise then walked the one axis the
    # magnetometer cannot see in free fall, the field's own).
    assert errors.position_max_m < 5.0
    assert errors.velocity_max_m_s < 0.5
    assert errors.attitude_max_deg < 0.5
    # Position and velocity NEES (diagonal covariance, 6 dof) averages 6 for a consistent filter; this one
    # averages 5.7 here (12.3 before the frame's missed specific force and the radar's tilt at its time of
    # validity were modelled). Sigma 1.2 times too small would give 8.6.
    assert 3.0 < errors.nees_mean < 8.6


def test_controlled_touchdown(flight: tuple[InProcessRun, Path]) -> None:
    """Whether seed 1 lands is the golden seeds' question; what must hold is a stage upright and slow at the
    deck, propellant left."""
    td = flight[0].touchdown
    assert td is not None
    assert td.vertical_speed_m_s < 2.0
    assert td.tilt_deg < 6.0
    assert td.miss_distance_m < 60.0
    assert td.propellant_remaining_kg > 1000.0


@pytest.mark.parametrize("seed", GOLDEN_SEEDS)
def test_golden_seeds_land(seed: int) -> None:
    assert_landed(fly_inprocess(make_mission("f9_downrange"), seed))


def test_the_three_d_burn_lands() -> None:
    """The landing burn from the 3-D problem: lit where the ceiling's braking curve says, its plan re-solved
    through the burn (a handful of solves fail at the start and are flown through by the speed profile), and
    a touchdown within the issue's limits."""
    run = fly_inprocess(make_mission("f9_downrange", fsw__parameters__GDN_PDG=1.0), PDG_SEED)
    assert_landed(run)
    burn = run.executive.fsw.guidance.burn
    assert burn.end_time_s is not None and burn.solves > 100  # 10 Hz over a burn of about 17 s
    assert burn.qp.failures < 0.2 * burn.solves
