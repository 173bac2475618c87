"""The error-state EKF on a synthetic trajectory generated here: constant acceleration along a known direction, a
constant attitude, gravity from the FSW's own model, IMU = specific force + seeded white noise, GPS at 10 Hz with
the mission's noise and no latency."""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.stats import chi2

from booster.frames import Quat, quat_from_euler_rad, quat_multiply, rotation_matrix
from booster.mission import Mission
from fsw.estimator import (
    EST_ACCEL_ERROR,
    EST_ATTITUDE,
    EST_GPS_GLITCH,
    EST_POS_HORIZ_ABS,
    EST_POS_VERT_ABS,
    EST_POS_VERT_AGL,
    EST_VELOCITY_HORIZ,
    EST_VELOCITY_VERT,
    GPS_RESET_AFTER_S,
    Ekf,
    GpsReading,
    ImuReading,
    StateHistory,
)
from fsw.vehicle_model import VehicleModel
from tests.conftest import make_mission

MISSION: Mission = make_mission("terminal_descent")
MODEL = VehicleModel(MISSION)
SENSORS = MISSION.sensors
DT = 1.0 / MISSION.fsw.rate_hz  # one IMU sample per FSW frame (100 Hz)
GPS_EVERY = round(MISSION.fsw.rate_hz / SENSORS.gps.rate_hz)  # 10 Hz
SIGMA_GPS = np.array([SENSORS.gps.pos_noise_h_m, SENSORS.gps.pos_noise_h_m, SENSORS.gps.pos_noise_v_m])
SIGMA_GPS_VEL = SENSORS.gps.vel_noise_m_s
ATT_SIGMA_RAD = math.radians(1.0)  # a loose start (the flight's handover prior, EKF_HO_ATT_DEG, is 0.1 deg)
DURATION_S = 30.0

# The truth: the mission's attitude (engines down, 2 deg off vertical), held; a constant 12 m/s2 mostly upwards
# (a landing-burn-like deceleration) with a small lateral part, from the mission's initial position and velocity.
INIT = MISSION.initial_state
Q_TRUE: Quat = quat_from_euler_rad(*(math.radians(a) for a in INIT.euler_deg))
R_TRUE = np.array(rotation_matrix(Q_TRUE))
ACCEL_DIR = np.array([-0.05, 0.02, -1.0]) / np.linalg.norm([-0.05, 0.02, -1.0])
ACCEL_NED = 12.0 * ACCEL_DIR
P0 = np.array([INIT.pos_n_m, INIT.pos_e_m, -INIT.alt_m])
V0 = np.array(INIT.vel_ned_m_s)


def small_rotation(theta: np.ndarray) -> Quat:
    angle = float(np.linalg.norm(theta))
    axis = theta / angle if angle > 0.0 else np.zeros(3)
    s = math.sin(0.5 * angle)
    return math.cos(0.5 * angle), float(s * axis[0]), float(s * axis[1]), float(s * axis[2])


@dataclass
class Run:
    """Truth, sensors and filter stepped together; the filter starts from a GPS fix, as at handover."""

    seed: int
    accel_noise: float = SENSORS.imu.accel_noise_m_s2
    gyro_noise: float = SENSORS.imu.gyro_noise_rad_s
    rng: np.random.Generator = field(init=False)
    ekf: Ekf = field(init=False)
    p: np.ndarray = field(init=False)
    v: np.ndarray = field(init=False)
    k: int = 0
    max_q_norm_error: float = 0.0

    def __post_init__(self) -> None:
        self.rng = np.random.default_rng(self.seed)
        self.p, self.v = P0.copy(), V0.copy()
        self.ekf = Ekf(SENSORS, MODEL, DT)
        fix = self.gps_reading()
        # Initial errors drawn from the covariance the filter is given: the NEES test needs that.
        q0 = quat_multiply(Q_TRUE, small_rotation(self.rng.normal(0.0, ATT_SIGMA_RAD, 3)))
        self.ekf.initialise(
            0.0,
            fix.pos_ned_m,
            fix.vel_ned_m_s,
            q0,
            (fix.sigma_h_m, fix.sigma_h_m, fix.sigma_v_m),
            fix.sigma_vel_m_s,
            ATT_SIGMA_RAD,
        )

    @property
    def t_s(self) -> float:
        return self.k * DT

    def gps_reading(self, offset_m: np.ndarray | None = None) -> GpsReading:
        pos = self.p + self.rng.normal(0.0, SIGMA_GPS) + (0.0 if offset_m is None else offset_m)
        vel = self.v + self.rng.normal(0.0, SIGMA_GPS_VEL, 3)
        return GpsReading(
            self.t_s,
            (float(pos[0]), float(pos[1]), float(pos[2])),
            (float(vel[0]), float(vel[1]), float(vel[2])),
            float(SIGMA_GPS[0]),
            float(SIGMA_GPS[2]),
            SIGMA_GPS_VEL,
        )

    def imu_reading(self) -> ImuReading:
        """The specific force over the coming step (gravity at its start, as the filter propagates it)."""
        g = MODEL.gravity_m_s2(-float(self.p[2]))
        f_b = R_TRUE.T @ (ACCEL_NED - np.array([0.0, 0.0, g])) + self.rng.normal(0.0, self.accel_noise, 3)
        w_b = self.rng.normal(0.0, self.gyro_noise, 3)
        return ImuReading(
            (self.k + 1) * DT,
            (float(f_b[0]), float(f_b[1]), float(f_b[2])),
            (float(w_b[0]), float(w_b[1]), float(w_b[2])),
            SENSORS.magnetic_field_ned_gauss,
        )

    def step(self, gps_offset_m: np.ndarray | None = None) -> bool | None:
        """One frame: propagate, and on GPS frames update. Returns the GPS verdict, None without GPS."""
        imu = self.imu_reading()
        # Constant acceleration: this discrete step is the exact solution.
        self.p = self.p + self.v * DT + 0.5 * ACCEL_NED * DT * DT
        self.v = self.v + ACCEL_NED * DT
        self.k += 1
        assert self.ekf.propagate(imu, DT)
        accepted = None
        if self.k % GPS_EVERY == 0:
            accepted = self.ekf.update_gps(self.gps_reading(gps_offset_m))
        self.max_q_norm_error = max(self.max_q_norm_error, abs(math.sqrt(sum(c * c for c in self.ekf.q)) - 1.0))
        return accepted

    def run_until(self, t_s: float) -> None:
        while self.t_s < t_s - 0.5 * DT:
            self.step()

    def error(self) -> np.ndarray:
        return np.concatenate((self.p - self.ekf.p, self.v - self.ekf.v))

    def nees(self) -> float:
        e = self.error()
        return float(e @ np.linalg.solve(self.ekf.P[:6, :6], e))


@pytest.fixture(scope="module")
def converged() -> Run:
    run = Run(seed=0)
    run.run_until(DURATION_S)
    return run


def fresh(run: Run) -> Run:
    """A copy to keep stepping without touching the module's run (the generator state is copied too)."""
    return copy.deepcopy(run)


# ======================================== accuracy =========================================================
def test_tracks_the_trajectory(converged: Run) -> None:
    # 3 m and 0.3 m/s after 30 s: GPS alone has 1.5/3 m and 0.05 m/s of noise; the filter averages over many
    # fixes, so its 1-sigma is well under a metre. The bounds are a few sigma of the GPS, not of the filter.
    pos_err, vel_err = converged.error()[:3], converged.error()[3:]
    assert float(np.linalg.norm(pos_err)) < 3.0
    assert float(np.linalg.norm(vel_err)) < 0.3
    # The truth moved: 30 s at 12 m/s2 from 290 m/s down, so the filter really did follow it.
    assert float(np.linalg.norm(converged.p - P0)) > 1000.0
    stats = converged.ekf.stats
    # Consistent innovations against a 99.9 % gate: 0.3 of 300 fixes expected rejected; 3 would be rare (~4e-4).
    assert stats.accepted["gps"] >= 297
    assert stats.rejected["gps"] <= 3
    assert stats.bad_frames == 0


def test_quaternion_stays_unit(converged: Run) -> None:
    # Renormalised after every propagation and correction: 1e-12 is far above double round-off (~1e-16).
    assert converged.max_q_norm_error <= 1e-12


def test_attitude_errors_observable_through_the_specific_force(converged: Run) -> None:
    # Tilts about axes across the 22 m/s2 specific force show as an acceleration error GPS sees; they
    # converge from the 1 deg prior. (The rotation about the specific force itself is not observable.)
    R_est = np.array(rotation_matrix(converged.ekf.q))
    f_true = ACCEL_NED - np.array([0.0, 0.0, MODEL.gravity_m_s2(-float(converged.p[2]))])
    f_est = R_est @ (R_TRUE.T @ f_true)  # where the filter thinks the true body-frame force points
    cross = math.atan2(float(np.linalg.norm(np.cross(f_true, f_est))), float(f_true @ f_est))
    # 0.1 deg: 0.01 m/s2 of acceleration error over 22 m/s2 is 0.03 deg; the 1-sigma prior was 1 deg.
    assert cross < math.radians(0.1)


# ======================================== consistency ======================================================
N_RUNS = 12
NEES_WINDOW_S = 20.0


def test_nees_inside_the_99_percent_band() -> None:
    # Position + velocity NEES (6 dof) at each GPS epoch of the last 20 s, averaged over N_RUNS independent runs
    # (seeds 1..12) and over the window. The band: if the filter is consistent, at any one epoch the sum over
    # the runs is chi-square with 6 N_RUNS dof, so the run-average lies in [chi2(0.005), chi2(0.995)] / N_RUNS
    # with 99 % probability. Successive epochs of one run are strongly correlated (the position error's time
    # constant is many seconds), so the window holds far fewer independent samples than its 200 epochs: the
    # band is the one for N_RUNS samples, and averaging over the window only narrows the spread inside it.
    # (A band for 200 x 12 independent samples, [5.82, 6.18], would wrongly fail consistent filters: single runs of
    # this filter range from 3.9 to 12.3.)
    per_epoch: list[list[float]] = []
    for seed in range(1, N_RUNS + 1):
        run = Run(seed=seed)
        values = []
        while run.t_s < DURATION_S - 0.5 * DT:
            run.step()
            if run.k % GPS_EVERY == 0 and run.t_s > DURATION_S - NEES_WINDOW_S + 0.5 * DT:
                values.append(run.nees())
        per_epoch.append(values)
    anees = float(np.mean(per_epoch))
    dof = 6 * N_RUNS
    low, high = chi2.ppf(0.005, dof) / N_RUNS, chi2.ppf(0.995, dof) / N_RUNS
    assert low < anees < high, f"ANEES {anees:.2f} outside [{low:.2f}, {high:.2f}]"


# ======================================== refusals and gating ==============================================
def filter_state(ekf: Ekf) -> tuple[object, ...]:
    return (
        ekf.p.copy(),
        ekf.v.copy(),
        ekf.q,
        ekf.P.copy(),
        ekf.ba.copy(),
        ekf.bg.copy(),
        ekf.t_s,
        ekf.omega_b.copy(),
        ekf.specific_force_b.copy(),
        ekf._history.records(),
    )


def assert_same_state(a: tuple[object, ...], b: tuple[object, ...]) -> None:
    for x, y in zip(a[:-1], b[:-1], strict=True):
        np.testing.assert_array_equal(x, y)
    history_a, history_b = a[-1], b[-1]
    assert isinstance(history_a, list) and isinstance(history_b, list)
    assert len(history_a) == len(history_b)
    for (ta, pa, va, qa), (tb, pb, vb, qb) in zip(history_a, history_b, strict=True):
        assert ta == tb and qa == qb
        np.testing.assert_array_equal(pa, pb)
        np.testing.assert_array_equal(va, vb)


@pytest.mark.parametrize(
    ("accel", "gyro", "dt"),
    [
        ((math.nan, 0.0, -9.8), (0.0, 0.0, 0.0), DT),
        ((0.0, math.inf, -9.8), (0.0, 0.0, 0.0), DT),
        ((0.0, 0.0, -9.8), (0.0, 0.0, -math.inf), DT),
        ((0.0, 0.0, -9.8), (math.nan, 0.0, 0.0), DT),
        ((0.0, 0.0, -9.8), (0.0, 0.0, 0.0), math.nan),
        ((0.0, 0.0, -9.8), (0.0, 0.0, 0.0), 0.0),
    ],
)
def test_non_finite_imu_is_refused(
    converged: Run, accel: tuple[float, float, float], gyro: tuple[float, float, float], dt: float
) -> None:
    run = fresh(converged)
    ekf = run.ekf
    before = filter_state(ekf)
    bad_frames = ekf.stats.bad_frames
    imu = ImuReading(run.t_s + DT, accel, gyro, SENSORS.magnetic_field_ned_gauss)
    assert ekf.propagate(imu, dt) is False
    assert ekf.stats.bad_frames == bad_frames + 1
    assert_same_state(filter_state(ekf), before)
    # And it carries on normally afterwards.
    run.run_until(run.t_s + 1.0)
    assert float(np.linalg.norm(run.error()[:3])) < 3.0


def test_gps_jump_of_500_m_is_rejected(converged: Run) -> None:
    run = fresh(converged)
    ekf = run.ekf
    jump = np.array([500.0, 0.0, 0.0])
    while run.k % GPS_EVERY != GPS_EVERY - 1:  # to the frame before a GPS epoch
        run.step()
    p_before, v_before = ekf.p.copy(), ekf.v.copy()
    rejected = ekf.stats.rejected["gps"]
    assert run.step(gps_offset_m=jump) is False
    assert ekf.stats.rejected["gps"] == rejected + 1
    # One propagation step happened with the fix: the estimate moves by v dt (~3 m) but not towards the jump.
    predicted = p_before + v_before * DT + 0.5 * ACCEL_NED * DT * DT
    assert float(np.linalg.norm(ekf.p - predicted)) < 1.0  # 1 m: the IMU noise over one step is ~1e-6 m
    assert ekf.flags(radar_recent=False) & EST_GPS_GLITCH
    # One second of the glitch: every fix refused, the estimate keeps to the truth on the IMU alone.
    for _ in range(GPS_EVERY * 10 - 1):
        assert run.step(gps_offset_m=jump) in (False, None)
    assert ekf.stats.rejected["gps"] == rejected + 10
    assert float(np.linalg.norm(run.error()[:3])) < 3.0  # 1 s of dead reckoning on a converged filter
    # The receiver recovers: accepted again at once, glitch flag cleared.
    run.run_until(run.t_s + 1.0)
    assert ekf.stats.rejected["gps"] == rejected + 10
    assert not ekf.flags(radar_recent=False) & EST_GPS_GLITCH
    assert float(np.linalg.norm(run.error()[:3])) < 3.0


def test_gps_rejected_for_too_long_resets_to_gps(converged: Run) -> None:
    # Documented escape hatch: rejected for more than GPS_RESET_AFTER_S, the filter takes the receiver's word.
    run = fresh(converged)
    jump = np.array([0.0, 500.0, 0.0])
    t_start = run.t_s
    while run.t_s < t_start + GPS_RESET_AFTER_S + 0.5:
        run.step(gps_offset_m=jump)
    # Now following the (jumped) GPS: within a few GPS sigma of truth + jump.
    assert float(np.linalg.norm(run.ekf.p - (run.p + jump))) < 10.0


def test_a_jump_in_the_specific_force_widens_the_velocity_uncertainty() -> None:
    """A sample per frame misses how the specific force moved within it: a 30 m/s^2 step along body x (an engine
    lighting) adds (0.5 * 30 * dt)^2 to the velocity variance along that axis in NED, beyond what the same step
    with a steady specific force adds. The attitude is known exactly here, so the step's own term stands alone."""

    def filter_after(accel_b: tuple[float, float, float]) -> Ekf:
        ekf = Ekf(SENSORS, MODEL, DT)
        ekf.initialise(0.0, tuple(P0), tuple(V0), Q_TRUE, (1.0, 1.0, 1.0), 0.1, 1e-12)
        for accel in ((0.0, 0.0, 0.0), accel_b):
            ekf.propagate(ImuReading(ekf.t_s + DT, accel, (0.0, 0.0, 0.0), (0.2, 0.0, 0.4)), DT)
        return ekf

    steady = filter_after((0.0, 0.0, 0.0)).P[3:6, 3:6]
    jump = filter_after((30.0, 0.0, 0.0)).P[3:6, 3:6]
    x_ned = R_TRUE[:, 0]
    np.testing.assert_allclose(jump - steady, (0.5 * 30.0 * DT) ** 2 * np.outer(x_ned, x_ned), atol=1e-12)


def test_the_attitude_at_a_delayed_reading_is_the_one_it_was_measured_at() -> None:
    """A radar range 50 ms old is turned into height with that moment's tilt: turning at 6 deg/s, the stored
    attitude 5 frames back is 0.3 deg behind the present one, and exactly the one the filter had then."""
    ekf = Ekf(SENSORS, MODEL, DT)
    ekf.initialise(0.0, tuple(P0), tuple(V0), Q_TRUE, (1.0, 1.0, 1.0), 0.1, ATT_SIGMA_RAD)
    rate = (0.0, math.radians(6.0), 0.0)
    seen: list[tuple[float, Quat]] = []
    for _ in range(20):
        ekf.propagate(ImuReading(ekf.t_s + DT, (0.0, 0.0, -9.8), rate, (0.2, 0.0, 0.4)), DT)
        seen.append((ekf.t_s, ekf.q))
    t_then, q_then = seen[-6]
    assert ekf.attitude_at(t_then) == q_then
    assert ekf.attitude_at(ekf.t_s + 1.0) == ekf.q  # the future is the present estimate
    turned = 2.0 * math.degrees(math.acos(min(1.0, abs(float(np.dot(q_then, ekf.q))))))
    assert math.isclose(turned, 0.3, rel_tol=1e-6)


# ======================================== the state history ================================================
@settings(max_examples=60, deadline=None)
@given(
    length=st.integers(2, 12),
    steps=st.lists(
        st.one_of(
            st.tuples(st.just("append"), st.floats(-50.0, 50.0)),
            st.tuples(st.just("correct"), st.floats(-5.0, 5.0)),
            st.tuples(st.just("nearest"), st.floats(-1.0, 40.0)),
        ),
        max_size=60,
    ),
)
def test_the_history_ring_is_the_list_it_replaced(length: int, steps: list[tuple[str, float]]) -> None:
    """Against the plain list of records it replaced, over any interleaving of appends (times 0.5 s apart),
    corrections and lookups: the same records, oldest first, the same nearest one (the older of two as near,
    none at or after the newest), and corrections reaching every stored record and nothing else. Exact: the
    ring does the same arithmetic."""
    ring = StateHistory(length)
    model: list[tuple[float, np.ndarray, np.ndarray, tuple[float, float, float, float]]] = []
    t = 0.0
    for kind, value in steps:
        if kind == "append":
            p, v, q = np.array([value, 1.0, -value]), np.array([2.0 * value, 0.0, 3.0]), (1.0, value, 0.0, 0.0)
            ring.append(t, p, v, q)
            model.append((t, p.copy(), v.copy(), q))
            del model[:-length]
            t += 0.5
        elif kind == "correct":
            dp, dv = np.array([value, -value, 0.5]), np.array([0.0, value, value])
            ring.correct(dp, dv)
            for _, p_then, v_then, _ in model:
                p_then += dp
                v_then += dv
        else:
            slot = ring.nearest(value)
            if not model or value >= model[-1][0]:
                assert slot is None
            else:
                best = min(model, key=lambda record: abs(record[0] - value))
                assert slot is not None
                np.testing.assert_array_equal(ring.pos_vel(slot)[0], best[1])
                np.testing.assert_array_equal(ring.pos_vel(slot)[1], best[2])
                assert ring.attitude(slot) == best[3]
        assert len(ring) == len(model)
    for (ta, pa, va, qa), (tb, pb, vb, qb) in zip(ring.records(), model, strict=True):
        assert ta == tb and qa == qb
        np.testing.assert_array_equal(pa, pb)
        np.testing.assert_array_equal(va, vb)
    ring.clear()
    assert len(ring) == 0 and ring.nearest(-1.0) is None


def test_the_history_keeps_the_newest_and_prefers_the_older_of_two_as_near() -> None:
    ring = StateHistory(3)
    for k in range(5):  # 0.0 .. 2.0 s: the first two are dropped
        ring.append(0.5 * k, np.full(3, float(k)), np.zeros(3), (1.0, 0.0, 0.0, 0.0))
    assert [record[0] for record in ring.records()] == [1.0, 1.5, 2.0]
    slot = ring.nearest(1.25)  # as near to 1.0 as to 1.5
    assert slot is not None and ring.pos_vel(slot)[0][0] == 2.0
    assert ring.nearest(2.0) is None  # the newest: the filter's own estimate serves


def _skew3(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


vec3 = st.tuples(*(st.floats(-50.0, 50.0),) * 3)


@settings(max_examples=100, deadline=None)
@given(
    accel=vec3,
    gyro=st.tuples(*(st.floats(-1.0, 1.0),) * 3),
    previous=vec3,
    euler=st.tuples(st.floats(-3.1, 3.1), st.floats(-1.5, 1.5), st.floats(-3.1, 3.1)),
    seed=st.integers(0, 2**32 - 1),
)
def test_the_compiled_propagation_is_the_block_form_of_the_error_state_filter(
    accel: tuple[float, float, float],
    gyro: tuple[float, float, float],
    previous: tuple[float, float, float],
    euler: tuple[float, float, float],
    seed: int,
) -> None:
    """The compiled step builds F element by element; this is the textbook block form it replaced, in numpy:
    F = I + dt (dp/dv I, dv/dtheta -R[a]x, dv/dba -R, dtheta/dtheta -[w]x, dtheta/dbg -I), P' = F P F' + Q, plus
    the missed in-frame change of the specific force. Agreement to round-off (relative 1e-9 of P's scale)."""
    rng = np.random.default_rng(seed)
    ekf = Ekf(SENSORS, MODEL, DT)
    q0 = quat_from_euler_rad(*euler)
    ekf.initialise(0.0, (10.0, -20.0, -3000.0), (50.0, 5.0, 80.0), q0, (2.0, 2.0, 3.0), 0.3, 0.01)
    ekf.ba, ekf.bg = rng.normal(size=3) * 0.02, rng.normal(size=3) * 1e-4
    A = rng.normal(size=(15, 15))
    ekf.P = A @ A.T * 0.01 + np.eye(15) * 1e-3
    ekf.specific_force_b = np.array(previous)
    before = copy.deepcopy(ekf)
    assert ekf.propagate(ImuReading(DT, accel, gyro, (0.2, 0.0, 0.4)), DT)

    a_b = np.array(accel) - before.ba
    w_b = np.array(gyro) - before.bg
    R = np.array(rotation_matrix(before.q))
    F = np.eye(15)
    F[0:3, 3:6] = np.eye(3) * DT
    F[3:6, 6:9] = -R @ _skew3(a_b) * DT
    F[3:6, 9:12] = -R * DT
    F[6:9, 6:9] = np.eye(3) - _skew3(w_b) * DT
    F[6:9, 12:15] = -np.eye(3) * DT
    P = F @ before.P @ F.T + np.diag(before._q_diag)
    missed = R * (0.5 * (a_b - before.specific_force_b) * DT)
    P[3:6, 3:6] += missed @ missed.T
    acc_ned = R @ a_b + np.array([0.0, 0.0, MODEL.gravity_m_s2(-float(before.p[2]))])
    scale = float(np.max(np.abs(P)))
    assert np.allclose(ekf.P, 0.5 * (P + P.T), rtol=0.0, atol=1e-9 * scale)
    assert np.allclose(ekf.P, ekf.P.T, rtol=0.0, atol=0.0)  # symmetric to the bit
    assert np.allclose(ekf.v, before.v + acc_ned * DT, rtol=1e-12, atol=1e-9)
    assert np.allclose(ekf.p, before.p + before.v * DT + 0.5 * acc_ned * DT * DT, rtol=1e-12, atol=1e-9)
    assert np.array_equal(ekf.specific_force_b, a_b) and np.array_equal(ekf.omega_b, w_b)
    assert math.isclose(math.sqrt(sum(c * c for c in ekf.q)), 1.0, abs_tol=1e-15)


def _covariance_flags_as_numpy_did(P: np.ndarray) -> int:
    """The flags the covariance sets, as first written on numpy (the reference for the float version)."""
    flags = 0
    if float(np.max(np.diag(P)[6:9])) < math.radians(3.0) ** 2:
        flags |= EST_ATTITUDE
    if max(P[3, 3], P[4, 4]) < 1.0:
        flags |= EST_VELOCITY_HORIZ
    if P[5, 5] < 1.0:
        flags |= EST_VELOCITY_VERT
    if math.sqrt(max(P[0, 0], P[1, 1])) < 10.0:
        flags |= EST_POS_HORIZ_ABS
    if math.sqrt(P[2, 2]) < 10.0:
        flags |= EST_POS_VERT_ABS
    return flags


_VARIANCE = st.one_of(
    st.floats(0.0, 1e3), st.sampled_from([0.0, 1.0, 100.0, math.radians(3.0) ** 2, math.inf, math.nan])
)


@settings(deadline=None)  # the first example builds a filter (its kernels load)
@given(
    diagonal=st.lists(_VARIANCE, min_size=15, max_size=15),
    radar=st.booleans(),
    glitch=st.booleans(),
    bad=st.booleans(),
)
def test_the_health_flags_are_the_numpy_ones(diagonal: list[float], radar: bool, glitch: bool, bad: bool) -> None:
    """Bit for bit, NaN and infinite variances included (a diverged filter's flags)."""
    ekf = Ekf(SENSORS, MODEL, DT)
    ekf.P = np.diag(diagonal)
    ekf._gps_rejected_since = 1.0 if glitch else None
    ekf.stats.bad_frames = 1 if bad else 0
    others = (EST_POS_VERT_AGL if radar else 0) | (EST_GPS_GLITCH if glitch else 0) | (EST_ACCEL_ERROR if bad else 0)
    assert ekf.flags(radar) == _covariance_flags_as_numpy_did(ekf.P) | others


def test_the_first_updates_in_flight_use_the_kernels_the_filter_loaded_when_built() -> None:
    """A new argument type (a read-only matrix, say) would make numba load or compile another specialisation in
    the first cycle that meets it: a stall in flight, a missed deadline in real time. Ahead of time (the
    default, booster.aot) a kernel has its one signature, and such a call raises instead."""
    from fsw import estimator

    run = Run(seed=3)
    kernels = (estimator._correction, estimator._propagate)
    before = [len(getattr(kernel, "signatures", ())) for kernel in kernels]
    run.ekf.propagate(run.imu_reading(), DT)
    run.ekf.update_gps(run.gps_reading())
    run.ekf.update_mag((0.2, 0.0, 0.4))
    assert [len(getattr(kernel, "signatures", ())) for kernel in kernels] == before
