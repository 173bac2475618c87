"""The wind from the crossflow (fsw/wind_estimate.py): a synthetic normal force built from a known wind gives
that wind back, and the estimator refuses what it cannot tell."""

from __future__ import annotations

import math

import numpy as np
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from fsw.wind_estimate import MIN_GAIN_PER_S, WindEstimator, crossflow_wind


def _axis(tilt_rad: float, azimuth_rad: float) -> np.ndarray:
    """Engines first, nose up: the body x axis tilted from straight up."""
    s = math.sin(tilt_rad)
    return np.array([s * math.cos(azimuth_rad), s * math.sin(azimuth_rad), -math.cos(tilt_rad)])


def _normal_force(axis: np.ndarray, vel: np.ndarray, wind: np.ndarray, gain: float) -> np.ndarray:
    """The model the estimator inverts: -k_n times the air-relative velocity across the axis, plus an axial
    drag (along the axis, which the estimator must ignore)."""
    air = vel - wind
    across = air - float(air @ axis) * axis
    return -gain * across + 7.0 * axis


@settings(max_examples=80, deadline=None)
@given(
    wind_n=st.floats(-30.0, 30.0),
    wind_e=st.floats(-30.0, 30.0),
    tilt_deg=st.floats(0.0, 35.0),
    azimuth_deg=st.floats(0.0, 360.0),
    v_n=st.floats(-20.0, 20.0),
    v_down=st.floats(20.0, 300.0),
    gain=st.floats(0.05, 2.0),
)
def test_a_known_wind_is_recovered(
    wind_n: float, wind_e: float, tilt_deg: float, azimuth_deg: float, v_n: float, v_down: float, gain: float
) -> None:
    axis = _axis(math.radians(tilt_deg), math.radians(azimuth_deg))
    vel = np.array([v_n, 3.0, v_down])
    wind = np.array([wind_n, wind_e, 0.0])
    sample = crossflow_wind(_normal_force(axis, vel, wind, gain), vel, axis, gain)
    assert sample is not None
    # Exact but for rounding: the model is the estimator's own, inverted by least squares.
    np.testing.assert_allclose(sample.wind_ne_m_s, wind[:2], atol=1e-9 * (1.0 + np.abs(vel).max() / gain))


@settings(max_examples=80, deadline=None)
@given(
    force=st.tuples(*[st.floats(-5.0, 5.0)] * 3),
    vel=st.tuples(st.floats(-20.0, 20.0), st.floats(-20.0, 20.0), st.floats(20.0, 300.0)),
    tilt_deg=st.floats(0.0, 39.0),
    azimuth_deg=st.floats(0.0, 360.0),
    length=st.floats(0.1, 10.0),
    gain=st.floats(0.05, 2.0),
)
def test_the_closed_form_is_the_least_squares_fit(
    force: tuple[float, float, float],
    vel: tuple[float, float, float],
    tilt_deg: float,
    azimuth_deg: float,
    length: float,
    gain: float,
) -> None:
    # Any force, not only the model's: the wind is the horizontal vector whose part across the axis fits the
    # crossflow best, the definition numpy's lstsq solves. 1e-9 relative: rounding in a 2 x 2 with det >= 0.59.
    axis = length * _axis(math.radians(tilt_deg), math.radians(azimuth_deg))
    f, v = np.array(force), np.array(vel)
    sample = crossflow_wind(f, v, axis, gain)
    x = axis / np.linalg.norm(axis)
    across = np.eye(3) - np.outer(x, x)
    reference, *_ = np.linalg.lstsq(across[:, :2], across @ v + across @ f / gain, rcond=None)
    assume(abs(float(np.linalg.norm(reference)) - 60.0) > 1e-6)  # MAX_WIND_M_S itself: either answer is right
    if np.linalg.norm(reference) > 60.0:
        assert sample is None
        return
    assert sample is not None
    np.testing.assert_allclose(sample.wind_ne_m_s, reference, rtol=1e-9, atol=1e-9 * (1.0 + float(np.abs(v).max())))


def test_what_cannot_be_told_is_refused() -> None:
    vel = np.array([0.0, 0.0, 100.0])
    force = np.array([0.1, 0.0, 0.0])
    up = _axis(0.0, 0.0)
    assert crossflow_wind(force, vel, up, 0.5 * MIN_GAIN_PER_S) is None  # too little air
    assert crossflow_wind(force, vel, _axis(math.radians(60.0), 0.0), 1.0) is None  # far from the vertical
    assert crossflow_wind(force, vel, up, 0.1, thrust_accel_m_s2=20.0) is None  # the thrust's error dominates
    assert crossflow_wind(np.array([20.0, 0.0, 0.0]), vel, up, 0.1) is None  # 200 m/s: no weather
    assert crossflow_wind(force, vel, up, 0.1) is not None


def test_estimator_averages_then_low_passes_and_holds() -> None:
    est = WindEstimator(tau_s=2.0)
    up = _axis(0.0, 0.0)
    vel = np.array([0.0, 0.0, 150.0])
    rng = np.random.default_rng(7)
    truth = np.array([3.0, 8.0, 0.0])
    for _ in range(1000):  # 10 s at 100 Hz with 0.02 m/s^2 accelerometer noise: 5 time constants
        force = _normal_force(up, vel, truth, 0.5) + rng.normal(0.0, 0.02, 3)
        est.update(crossflow_wind(force, vel, up, 0.5), 0.01)
    # Noise 0.02 / 0.5 = 0.04 m/s per sample, filtered over ~200 samples: well under 0.05 m/s.
    np.testing.assert_allclose(est.wind_ne_m_s, truth[:2], atol=0.05)
    held = est.wind_ne_m_s.copy()
    est.update(None, 0.01)
    np.testing.assert_array_equal(est.wind_ne_m_s, held)
    first = WindEstimator(tau_s=2.0)
    first.update(crossflow_wind(_normal_force(up, vel, truth, 0.5), vel, up, 0.5), 0.01)
    np.testing.assert_allclose(first.wind_ne_m_s, truth[:2], atol=1e-9)  # the first sample is not faded in
