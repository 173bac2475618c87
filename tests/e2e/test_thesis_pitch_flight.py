"""The thesis's section 6 set-up flown end to end (ideal_wrench, lockstep, in one process): pitch against the
profile measured on the plant's truth, shortened to the first corners so it stays fast."""

from __future__ import annotations

import numpy as np
import pytest

from experiments.compare import FlightSpec, Trace, flight_mission, fly, load_raw, max_difference_deg
from tests.conftest import MISSIONS

# Ramps at 5 deg/s (five times the mission's) with a 2 s hold: the profile's three corners come within 47 s.
SHORT = (
    "simulation.time_limit_s=50",
    "fsw.parameters.TP_RATE_UP=5",
    "fsw.parameters.TP_RATE_DOWN=5",
    "fsw.parameters.TP_HOLD_S=2",
)
# The first seconds after separation are the estimator's: its attitude settles by ~0.3 deg against the truth.
SETTLE_S = 2.0
# A 3 rad/s loop turning a corner of 5 deg/s lags by about rate / (2 omega) = 0.8 deg at worst; measured
# 0.57 deg (PID) and 0.54 deg (MPC), means 0.078 and 0.042 deg.
MAX_ERROR_DEG = 0.75
MEAN_ERROR_DEG = 0.1


@pytest.fixture(scope="module")
def raw() -> dict[str, object]:
    return load_raw(MISSIONS / "thesis_pitch.yaml")


def short_flight(raw: dict[str, object], controller: str, settings: str) -> Trace:
    spec = FlightSpec(controller, settings, 0.0)
    return fly(flight_mission(raw, "thesis_pitch", spec, SHORT), spec, seed=1)


def settled_errors(trace: Trace) -> np.ndarray:
    t = np.asarray(trace.t_s)
    return np.asarray(trace.error_deg)[t > SETTLE_S]


@pytest.mark.parametrize("controller", ["pid", "mpc"])
def test_our_controller_tracks_the_profile_through_its_corners(raw: dict[str, object], controller: str) -> None:
    trace = short_flight(raw, controller, "ours")
    assert trace.corners_s[2] < trace.t_s[-1]  # all three corners were flown
    errors = settled_errors(trace)
    assert float(np.max(errors)) < MAX_ERROR_DEG
    assert float(np.mean(errors)) < MEAN_ERROR_DEG
    if controller == "mpc":
        assert trace.solve_ms and trace.mpc_fallbacks == 0


def test_the_thesis_gains_track_several_times_worse_than_ours(raw: dict[str, object]) -> None:
    # Eq. 43's PID has a slow pole near 0.05 rad/s (kp / kd): at these ramps it lags by degrees (measured 4.1).
    thesis = settled_errors(short_flight(raw, "pid", "thesis"))
    assert float(np.max(thesis)) > 2.0 * MAX_ERROR_DEG


# The targets on the whole mission (ours against the thesis's figures, ERRATA.md): (mean, max) pitch
# error and the largest difference under 1e4 N m. Four flights of ~530 s: minutes, so slow.
TARGETS = {"pid": (0.106, 0.716, 0.148), "mpc": (0.078, 0.412, 0.003)}


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["pid", "mpc"])
def test_ours_beats_the_thesis_on_the_whole_mission(raw: dict[str, object], controller: str) -> None:
    mean_max, max_max, diff_max = TARGETS[controller]
    flights = {}
    for level in (0.0, 1.0e4):
        spec = FlightSpec(controller, "ours", level)
        flights[level] = fly(flight_mission(raw, "thesis_pitch", spec, ()), spec, seed=1)
    undisturbed = flights[0.0]
    assert undisturbed.outcome == "landed"
    assert float(np.mean(undisturbed.error_deg)) < mean_max
    assert float(np.max(undisturbed.error_deg)) < max_max
    assert max_difference_deg(flights[1.0e4], undisturbed) <= diff_max


def test_the_whole_mission_sinks_onto_the_deck(raw: dict[str, object]) -> None:
    """The set-up's ideal forces brake the fall to a standstill over the deck and sink onto it: the thesis
    touches down at 0.09 m/s. The flight software must not treat it as a stage that cannot hover (dropped
    from 0.42 m, every row of `booster compare` hit at 2.87 m/s). One flight of ~530 s, about 30 s of wall time:
    the slow test above flies four."""
    spec = FlightSpec("pid", "ours", 0.0)
    trace = fly(flight_mission(raw, "thesis_pitch", spec, ()), spec, seed=1)
    assert trace.outcome == "landed"
    assert trace.touchdown is not None
    assert trace.touchdown["vertical_speed_m_s"] < 0.2  # the set-up's sink rate, with margin; 2 m/s is the limit
