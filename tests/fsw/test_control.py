"""Pid, AttitudeController and DisturbanceObserver on their own, against closed-form expectations."""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from booster.frames import Quat, Vec3, body_x_ned, rotation_matrix
from booster.jit import python_function
from fsw.control import AttitudeController, AttitudeGains, DisturbanceObserver, Pid, attitude_gains, pointing_error_b
from fsw.control import _attitude_law as attitude_law
from fsw.control import _pointing_error as pointing_error
from fsw.params import ParamStore
from fsw.vehicle_model import VehicleModel
from tests.conftest import make_mission

DT = 0.01  # the FSW frame (terminal_descent: fsw.rate_hz = 100)
NON_FINITE = (math.nan, math.inf, -math.inf)


# --- strategies -------------------------------------------------------------------------------------------
@st.composite
def unit_quats(draw: st.DrawFn) -> Quat:
    c = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 4)))
    n = float(np.linalg.norm(c))
    assume(n > 0.1)
    c /= n
    return float(c[0]), float(c[1]), float(c[2]), float(c[3])


@st.composite
def directions(draw: st.DrawFn) -> Vec3:
    """Not necessarily unit: the controller must normalise x_des itself."""
    c = np.array(draw(st.tuples(*[st.floats(-1.0, 1.0)] * 3)))
    assume(float(np.linalg.norm(c)) > 0.1)
    c *= draw(st.floats(0.01, 100.0))
    return float(c[0]), float(c[1]), float(c[2])


def default_gains() -> AttitudeGains:
    """The flight gains, from the parameter table."""
    return attitude_gains(ParamStore())


gains_strategy = st.builds(
    AttitudeGains,
    kp_per_s=st.floats(0.0, 20.0),
    rate_max_rad_s=st.floats(math.radians(0.1), math.radians(60.0)),
    kr_per_s=st.floats(0.0, 50.0),
    ki_per_s2=st.one_of(st.just(0.0), st.floats(1e-3, 10.0)),
    i_max_rad_s2=st.floats(0.0, 2.0),
    roll_kd_per_s=st.floats(0.0, 20.0),
    stop_margin=st.floats(0.05, 1.0),
)
accel_strategy = st.tuples(*[st.floats(1e-4, 10.0)] * 3)


@pytest.fixture(scope="module")
def inertia() -> tuple[float, float, float]:
    """The terminal-descent stage: Ixx ~ 5e4, Iyy = Izz ~ 5e6 kg m2."""
    return VehicleModel(make_mission("terminal_descent")).inertia_kg_m2(31_000.0)


def rotate(v: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """Rodrigues: v turned by the rotation vector `rotation`."""
    angle = float(np.linalg.norm(rotation))
    if angle == 0.0:
        return v.copy()
    k = rotation / angle
    return v * math.cos(angle) + np.cross(k, v) * math.sin(angle) + k * float(k @ v) * (1.0 - math.cos(angle))


# ======================================== Pid ===============================================================
def test_pid_proportional_integral_derivative_terms() -> None:
    # Small errors (linear range): the output is exactly kp e + ki sum(e dt) + kd de/dt, the integral taken
    # after the output (the update uses the integral of the previous steps).
    pid = Pid(kp=2.0, ki=0.5, kd=0.1, output_limit=100.0, integral_limit=100.0)
    assert pid.update(1.0, DT) == pytest.approx(2.0)  # no derivative on the first sample
    assert pid.update(3.0, DT) == pytest.approx(2.0 * 3.0 + 0.5 * 0.01 + 0.1 * 2.0 / DT)
    assert pid.integral == pytest.approx(0.04)


@settings(max_examples=150, deadline=None)
@given(
    kp=st.floats(0.0, 50.0),
    ki=st.floats(0.0, 50.0),
    kd=st.floats(0.0, 1.0),
    limit=st.floats(0.01, 10.0),
    integral_limit=st.floats(0.0, 10.0),
    errors=st.lists(st.floats(-1e3, 1e3), min_size=1, max_size=60),
)
def test_pid_output_and_integral_stay_within_their_limits(
    kp: float, ki: float, kd: float, limit: float, integral_limit: float, errors: list[float]
) -> None:
    pid = Pid(kp=kp, ki=ki, kd=kd, output_limit=limit, integral_limit=integral_limit)
    for e in errors:
        u = pid.update(e, DT)
        assert -limit <= u <= limit
        assert -integral_limit <= pid.integral <= integral_limit
    assert pid.rejected == 0


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_pid_saturates_exactly_at_the_output_limit(sign: float) -> None:
    pid = Pid(kp=10.0, ki=0.0, kd=0.0, output_limit=2.0, integral_limit=1.0)
    assert pid.update(sign * 5.0, DT) == sign * 2.0  # kp e = 50: clipped to the limit, not scaled
    assert pid.update(sign * 0.1, DT) == pytest.approx(sign * 1.0)  # back in the linear range


def test_pid_integral_clamps_at_integral_limit() -> None:
    # Output limit out of reach: only the integral clamp acts. e dt = 0.01 per step: 0.5 is reached after 50.
    pid = Pid(kp=0.0, ki=1.0, kd=0.0, output_limit=1e9, integral_limit=0.5)
    for _ in range(200):
        pid.update(1.0, DT)
    assert pid.integral == 0.5
    for _ in range(400):
        pid.update(-1.0, DT)
    assert pid.integral == -0.5


@dataclass
class NaivePid:
    """The same PID integrating always (only the integral clamp): what the conditional integration replaces."""

    kp: float
    ki: float
    output_limit: float
    integral_limit: float
    integral: float = 0.0

    def update(self, error: float, dt: float) -> float:
        unsaturated = self.kp * error + self.ki * self.integral
        self.integral = max(-self.integral_limit, min(self.integral_limit, self.integral + error * dt))
        return max(-self.output_limit, min(self.output_limit, unsaturated))


def steps_to_leave_saturation(controller: Pid | NaivePid, error: float, limit: float, max_steps: int) -> int:
    """1-based count of the first update after which |u| < limit."""
    for n in range(1, max_steps + 1):
        if abs(controller.update(error, DT)) < limit:
            return n
    return max_steps + 1


def test_pid_anti_windup_leaves_saturation_within_the_computed_bound() -> None:
    kp, ki, limit, i_lim = 0.5, 2.0, 1.0, 10.0
    e_hold, e_rev, hold_s = 1.0, -0.3, 20.0
    pid = Pid(kp=kp, ki=ki, kd=0.0, output_limit=limit, integral_limit=i_lim)
    naive = NaivePid(kp=kp, ki=ki, output_limit=limit, integral_limit=i_lim)
    # Conditional integration stops the integral on the step that first pushes the output past the limit:
    # it can exceed (limit - kp e)/ki by at most one step's e dt.
    i_star_max = (limit - kp * e_hold) / ki + e_hold * DT
    for _ in range(round(hold_s / DT)):
        assert pid.update(e_hold, DT) <= limit
        naive.update(e_hold, DT)
        assert pid.integral <= i_star_max + 1e-12  # 1e-12: round-off of 2000 additions
    assert pid.update(e_hold, DT) == limit  # still saturated at the end of the hold
    naive.update(e_hold, DT)
    assert naive.integral == i_lim  # the naive integrator has wound all the way to its clamp

    def bound(integral: float) -> int:
        # After the reversal the n-th update outputs kp e' + ki (I - (n-1)|e'| dt) (it unwinds every step,
        # the output and the error now having opposite signs): the first n for which that is below the limit.
        x = (kp * e_rev + ki * integral - limit) / (ki * abs(e_rev) * DT)
        if x < 0.0:
            return 1
        assert abs(x - round(x)) > 0.1  # keep off the knife edge, where round-off decides the step
        return math.floor(x) + 2

    n_bound = bound(i_star_max)
    n_naive = bound(i_lim)
    assert n_bound == 1  # these gains: out of saturation on the first reversed step
    assert n_naive > 3000  # ~31 s of the reversed error before the naive one lets go

    assert steps_to_leave_saturation(pid, e_rev, limit, 10 * n_bound) <= n_bound
    assert steps_to_leave_saturation(naive, e_rev, limit, 2 * n_naive) == n_naive


PID_BAD_INPUTS = [(e, DT) for e in NON_FINITE] + [(0.3, dt) for dt in (*NON_FINITE, 0.0, -DT)] + [(math.nan, math.nan)]


@pytest.mark.parametrize(("error", "dt"), PID_BAD_INPUTS)
def test_pid_non_finite_input_returns_zero_and_is_counted(error: float, dt: float) -> None:
    pid = Pid(kp=1.0, ki=1.0, kd=0.1, output_limit=10.0, integral_limit=5.0)
    twin = replace(pid)
    for p in (pid, twin):
        p.update(0.5, DT)
    assert pid.update(error, dt) == 0.0
    assert pid.rejected == 1
    # Nothing of the bad sample reached the state: the next valid step is the twin's.
    assert pid.update(0.4, DT) == twin.update(0.4, DT)
    assert pid.integral == twin.integral


# ======================================== AttitudeController ================================================
@settings(max_examples=100, deadline=None)
@given(q=unit_quats(), scale=st.floats(0.01, 100.0), accel=accel_strategy, gains=gains_strategy)
def test_aligned_and_still_gives_zero_moment(
    q: Quat, scale: float, accel: tuple[float, float, float], gains: AttitudeGains, inertia: Vec3
) -> None:
    ctl = AttitudeController(gains)
    x_b = np.array(body_x_ned(q)) * scale
    out = ctl.update(q, np.zeros(3), (float(x_b[0]), float(x_b[1]), float(x_b[2])), inertia, accel, DT)
    assert out.valid
    # 1e-9 rad: the body axis recomputed from q carries ~1e-16 of round-off.
    assert out.pointing_error_rad < 1e-9
    # Residual pointing error ~1e-16 rad times kp and kr and I ~ 5e6: far below 1e-6 N m.
    assert np.max(np.abs(out.moment_b_n_m)) < 1e-6


@settings(max_examples=300, deadline=None)
@given(q=unit_quats(), x_des=directions())
def test_pointing_error_is_the_angle_between_the_axes(q: Quat, x_des: Vec3) -> None:
    b = np.array(body_x_ned(q))
    x = np.array(x_des) / np.linalg.norm(x_des)
    expected = math.atan2(float(np.linalg.norm(np.cross(b, x))), float(b @ x))
    theta, angle = pointing_error_b(q, x_des)
    # 1e-9 rad: both sides are atan2 of quantities with ~1e-16 relative round-off.
    assert abs(angle - expected) < 1e-9
    assert theta[0] == 0.0  # never a roll
    d = np.array(rotation_matrix(q)).T @ x  # x_des in body axes
    if abs(angle - math.pi) > 1e-6:
        assert abs(float(np.linalg.norm(theta)) - angle) < 1e-9
        # The rotation takes the body x axis onto x_des (1e-9: round-off of the unit vectors).
        np.testing.assert_allclose(rotate(np.array([1.0, 0.0, 0.0]), theta), d, atol=1e-9)
    ctl = AttitudeController(default_gains())
    out = ctl.update(q, np.zeros(3), x_des, (1.0, 1.0, 1.0), (1.0, 1.0, 1.0), DT)
    assert abs(out.pointing_error_rad - expected) < 1e-9


def test_pointing_error_antiparallel_uses_pitch() -> None:
    theta, angle = pointing_error_b((1.0, 0.0, 0.0, 0.0), (-1.0, 0.0, 0.0))
    assert angle == pytest.approx(math.pi, abs=1e-12)
    np.testing.assert_allclose(theta, [0.0, math.pi, 0.0], atol=1e-12)


@settings(max_examples=300, deadline=None)
@given(
    q=unit_quats(),
    x_des=directions(),
    omega=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    accel=accel_strategy,
    gains=gains_strategy,
)
def test_rate_command_respects_rate_max_and_the_stop_law(
    q: Quat, x_des: Vec3, omega: Vec3, accel: tuple[float, float, float], gains: AttitudeGains
) -> None:
    ctl = AttitudeController(gains)
    out = ctl.update(q, np.array(omega), x_des, (5e4, 5e6, 5e6), accel, DT)
    assert out.valid
    theta, _ = pointing_error_b(q, x_des)
    rc = out.rate_cmd_b_rad_s
    assert rc[0] == 0.0  # roll is damped, never commanded
    for axis in (1, 2):
        err = float(theta[axis])
        stop = math.sqrt(2.0 * gains.stop_margin * accel[axis] * abs(err))
        # Relative 1e-12: the command is the min of the three limits, so equal to one of them up to round-off.
        assert abs(rc[axis]) <= gains.rate_max_rad_s * (1.0 + 1e-12)
        assert abs(rc[axis]) <= stop * (1.0 + 1e-12)
        assert abs(rc[axis]) == pytest.approx(min(gains.kp_per_s * abs(err), stop, gains.rate_max_rad_s), rel=1e-12)
        if rc[axis] != 0.0:
            assert math.copysign(1.0, rc[axis]) == math.copysign(1.0, err)


def test_moment_is_inertia_times_alpha_plus_gyroscopic_term() -> None:
    # Aligned (rate command zero), no integral: alpha = (-roll_kd wx, -kr wy, -kr wz). By hand with
    # I = (10, 20, 30), w = (0.1, 0.2, 0.3): I w = (1, 4, 9), w x I w = (0.6, -0.6, 0.2);
    # kr = 3, roll_kd = 1: I alpha = (-1, -12, -27); M = (-0.4, -12.6, -26.8).
    gains = replace(default_gains(), kr_per_s=3.0, roll_kd_per_s=1.0, ki_per_s2=0.0)
    ctl = AttitudeController(gains)
    out = ctl.update(
        (1.0, 0.0, 0.0, 0.0), np.array([0.1, 0.2, 0.3]), (1.0, 0.0, 0.0), (10.0, 20.0, 30.0), (1, 1, 1), DT
    )
    assert out.rate_cmd_b_rad_s == (0.0, 0.0, 0.0)
    np.testing.assert_allclose(out.moment_b_n_m, [-0.4, -12.6, -26.8], rtol=1e-12)


def test_moment_with_a_pointing_error_and_the_first_integral_step() -> None:
    # Nose 0.1 rad off about body z (x_des = (cos, sin, 0) at identity): the rate command on z is
    # min(kp 0.1, sqrt(2 0.5 4 0.1), rate_max) = 0.12 with kp = 1.2; w = 0: rate error 0.12; the integral
    # after one step is 0.12 dt. alpha_z = kr 0.12 + ki 0.12 dt.
    gains = AttitudeGains(1.2, 1.0, 3.0, 2.0, 1.0, 1.0, 0.5)
    ctl = AttitudeController(gains)
    x_des = (math.cos(0.1), math.sin(0.1), 0.0)
    out = ctl.update((1.0, 0.0, 0.0, 0.0), np.zeros(3), x_des, (10.0, 20.0, 30.0), (4.0, 4.0, 4.0), DT)
    assert out.rate_cmd_b_rad_s[2] == pytest.approx(0.12, rel=1e-12)
    assert out.moment_b_n_m[2] == pytest.approx(30.0 * (3.0 * 0.12 + 2.0 * 0.12 * DT), rel=1e-12)
    assert out.moment_b_n_m[0] == 0.0
    assert out.moment_b_n_m[1] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize(
    ("i_max", "accel", "binding"),
    [
        (0.3, (1.0, 4.0, 0.2), ("i_max", "accel")),  # y: i_max 0.3 < 2.0; z: 0.5 * 0.2 = 0.1 < 0.3
        (0.05, (1.0, 1.0, 1.0), ("i_max", "i_max")),
    ],
)
def test_integral_term_saturates_at_min_of_i_max_and_half_the_authority(
    i_max: float, accel: tuple[float, float, float], binding: tuple[str, str]
) -> None:
    # A held pointing error with omega = 0: the rate error never goes away and the integral winds up to its
    # bound. With omega = 0 there is no gyroscopic term: M/I - kr rate_cmd is the integral term alone.
    gains = AttitudeGains(1.2, math.radians(8.0), 3.0, 1.0, i_max, 1.0, 0.35)
    ctl = AttitudeController(gains)
    x_des = np.array([math.cos(0.3), 0.2, -0.25])  # error about both y and z
    inertia = (5e4, 5e6, 5e6)
    bounds = [min(i_max, 0.5 * accel[axis]) for axis in (0, 1, 2)]
    term = np.zeros(3)
    for _ in range(3000):  # 30 s: the integral of a >= 0.05 rad/s error reaches 0.3 in < 10 s
        out = ctl.update((1.0, 0.0, 0.0, 0.0), np.zeros(3), tuple(x_des), inertia, accel, DT)
        term = np.array(out.moment_b_n_m) / np.array(inertia) - gains.kr_per_s * np.array(out.rate_cmd_b_rad_s)
        for axis in (1, 2):
            assert abs(term[axis]) <= bounds[axis] * (1.0 + 1e-12)  # 1e-12: round-off of M / I
    for axis, kind in zip((1, 2), binding, strict=True):
        assert abs(term[axis]) == pytest.approx(bounds[axis], rel=1e-9), kind  # it did reach the bound
    assert term[0] == 0.0


@settings(max_examples=60, deadline=None)
@given(
    q=unit_quats(),
    x_des=directions(),
    accel=accel_strategy,
    gains=gains_strategy,
    steps=st.integers(1, 200),
    dt=st.floats(1e-3, 0.1),
)
def test_integral_term_never_exceeds_its_bound(
    q: Quat, x_des: Vec3, accel: tuple[float, float, float], gains: AttitudeGains, steps: int, dt: float
) -> None:
    ctl = AttitudeController(gains)
    inertia = (5e4, 5e6, 5e6)
    for _ in range(steps):
        out = ctl.update(q, np.zeros(3), x_des, inertia, accel, dt)
    term = np.array(out.moment_b_n_m) / np.array(inertia) - gains.kr_per_s * np.array(out.rate_cmd_b_rad_s)
    for axis in (1, 2):
        bound = min(gains.i_max_rad_s2, 0.5 * accel[axis])
        # 1e-12 relative plus 1e-12 absolute: the subtraction of kr * rate_cmd cancels most of M / I.
        assert abs(term[axis]) <= bound * (1.0 + 1e-12) + 1e-12 * (1.0 + gains.kr_per_s)


@pytest.mark.parametrize("bad", NON_FINITE)
@pytest.mark.parametrize("where", ["q", "omega", "x_des"])
def test_non_finite_input_holds_zero_moment_and_is_counted(where: str, bad: float, inertia: Vec3) -> None:
    q: list[float] = [math.cos(0.2), 0.0, math.sin(0.2), 0.0]
    omega = [0.01, -0.02, 0.03]
    x_des = [0.0, 0.1, -1.0]
    {"q": q, "omega": omega, "x_des": x_des}[where][1] = bad
    ctl = AttitudeController(default_gains())
    twin = AttitudeController(default_gains())
    good = ((math.cos(0.2), 0.0, math.sin(0.2), 0.0), np.array([0.01, -0.02, 0.03]), (0.0, 0.1, -1.0))
    for c in (ctl, twin):
        c.update(*good, inertia, (0.5, 0.5, 0.5), DT)
    out = ctl.update(
        (q[0], q[1], q[2], q[3]), np.array(omega), (x_des[0], x_des[1], x_des[2]), inertia, (0.5, 0.5, 0.5), DT
    )
    assert not out.valid
    assert out.moment_b_n_m == (0.0, 0.0, 0.0)
    assert out.rate_cmd_b_rad_s == (0.0, 0.0, 0.0)
    assert math.isnan(out.pointing_error_rad)
    assert ctl.rejected == 1
    # The integral did not see the bad frame: the next good frame is the twin's.
    assert ctl.update(*good, inertia, (0.5, 0.5, 0.5), DT) == twin.update(*good, inertia, (0.5, 0.5, 0.5), DT)


def test_zero_x_des_and_bad_dt_are_refused(inertia: Vec3) -> None:
    ctl = AttitudeController(default_gains())
    q = (1.0, 0.0, 0.0, 0.0)
    assert not ctl.update(q, np.zeros(3), (0.0, 0.0, 0.0), inertia, (1.0, 1.0, 1.0), DT).valid
    assert not ctl.update(q, np.zeros(3), (0.0, 0.0, -1.0), inertia, (1.0, 1.0, 1.0), 0.0).valid
    assert not ctl.update(q, np.zeros(3), (0.0, 0.0, -1.0), inertia, (1.0, 1.0, 1.0), math.nan).valid
    assert ctl.rejected == 3


def test_non_finite_accel_limit_is_refused(inertia: Vec3) -> None:
    ctl = AttitudeController(default_gains())
    q, x_des = (1.0, 0.0, 0.0, 0.0), (math.cos(0.1), math.sin(0.1), 0.0)
    out = ctl.update(q, np.zeros(3), x_des, inertia, (1.0, 1.0, math.nan), DT)
    assert not out.valid or all(math.isfinite(m) for m in out.moment_b_n_m)
    later = ctl.update(q, np.zeros(3), x_des, inertia, (1.0, 1.0, 1.0), DT)
    assert all(math.isfinite(m) for m in later.moment_b_n_m)


# ======================================== DisturbanceObserver ===============================================
def rigid_body_step(omega: np.ndarray, moment: np.ndarray, inertia: np.ndarray, dt: float) -> np.ndarray:
    """Euler's equations I w' = M - w x I w over one frame with M held, RK4 in 10 substeps."""

    def f(w: np.ndarray) -> np.ndarray:
        return (moment - np.cross(w, inertia * w)) / inertia

    h = dt / 10
    for _ in range(10):
        k1 = f(omega)
        k2 = f(omega + 0.5 * h * k1)
        k3 = f(omega + 0.5 * h * k2)
        k4 = f(omega + h * k3)
        omega = omega + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return omega


def fly_observer(tau: float, disturbance: np.ndarray, inertia: np.ndarray, steps: int) -> list[np.ndarray]:
    """The FSW's order per frame: observe omega, allocate M, tell the observer, the body turns under M + D.
    M is a rate damper plus a 0.5 Hz pitch/yaw wobble, so the body really accelerates the whole time."""
    obs = DisturbanceObserver(tau)
    omega = np.array([0.02, -0.01, 0.005])
    estimates = []
    inertia_t = (float(inertia[0]), float(inertia[1]), float(inertia[2]))
    for k in range(steps):
        estimates.append(obs.update(omega, inertia_t, DT).copy())
        wobble = 1e5 * math.sin(math.pi * k * DT)
        applied = -2.0 * inertia * omega + np.array([0.0, wobble, -wobble])
        obs.applied(applied)
        omega = rigid_body_step(omega, applied + disturbance, inertia, DT)
    return estimates


def test_observer_converges_to_a_constant_disturbance(inertia: Vec3) -> None:
    J = np.array(inertia)
    D = np.array([2e3, -5e4, 3e4])  # N m: roll small (Ixx is 100x smaller), pitch and yaw as weathervaning
    estimates = fly_observer(0.3, D, J, 300)
    # 2 % after 300 frames (10 tau): the filter's lag has decayed to exp(-10); what remains is the
    # observer sampling w x I w at the end of the frame instead of averaging it, ~1e-3 of D here.
    assert np.linalg.norm(estimates[-1] - D) <= 0.02 * np.linalg.norm(D)
    # And it is a first-order lag, not an instant copy: after one tau about 63 % of the way (+-10 %).
    fraction = float(estimates[31] @ D / (D @ D))
    assert 0.53 < fraction < 0.73


def test_observer_exact_lag_without_gyroscopic_term() -> None:
    # Spinning about one axis only: w x I w = 0 and the finite difference is exact, so the estimate after n
    # updates is D (1 - (1 - a)^(n - 1)), a = dt / (tau + dt) (the first update only stores omega).
    tau, J, D = 0.3, np.array([1e4, 2e6, 2e6]), np.array([0.0, 4e4, 0.0])
    obs = DisturbanceObserver(tau)
    omega = np.zeros(3)
    a = DT / (tau + DT)
    for n in range(1, 201):
        est = obs.update(omega, (1e4, 2e6, 2e6), DT)
        assert float(est[1]) == pytest.approx(4e4 * (1.0 - (1.0 - a) ** (n - 1)), rel=1e-9, abs=1e-6)
        applied = np.array([0.0, 1e5 * math.cos(0.05 * n), 0.0])
        obs.applied(applied)
        omega = omega + DT * (applied + D) / J


@pytest.mark.parametrize("bad", NON_FINITE)
def test_observer_rejects_non_finite_omega(bad: float) -> None:
    obs = DisturbanceObserver(0.3)
    obs.update(np.zeros(3), (1.0, 1.0, 1.0), DT)
    obs.applied(np.zeros(3))
    before = obs.update(np.array([0.0, 0.01, 0.0]), (1.0, 1.0, 1.0), DT).copy()
    out = obs.update(np.array([0.0, bad, 0.0]), (1.0, 1.0, 1.0), DT)
    assert obs.rejected == 1
    np.testing.assert_array_equal(out, before)
    np.testing.assert_array_equal(obs.estimate, before)
    assert np.all(np.isfinite(obs.estimate))


def test_observer_rejects_non_finite_dt() -> None:
    obs = DisturbanceObserver(0.3)
    obs.update(np.zeros(3), (1.0, 1.0, 1.0), DT)
    obs.update(np.zeros(3), (1.0, 1.0, 1.0), math.nan)
    obs.update(np.zeros(3), (1.0, 1.0, 1.0), DT)
    assert np.all(np.isfinite(obs.estimate))


def test_observer_is_not_disturbed_by_one_dropped_sample() -> None:
    # A body accelerating steadily under M + D: dropping one omega sample should cost nothing (the gap is
    # known), the estimate staying within 1 % of D.
    J, D, M = np.array([1e4, 2e6, 2e6]), np.array([0.0, 4e4, 0.0]), np.array([0.0, 1e5, 0.0])
    obs = DisturbanceObserver(0.3)
    omega = np.zeros(3)
    for k in range(400):
        sample = np.full(3, math.nan) if k == 350 else omega
        obs.update(sample, (1e4, 2e6, 2e6), DT)
        obs.applied(M)
        omega = omega + DT * (M + D) / J
        if k >= 340:
            assert abs(float(obs.estimate[1]) - 4e4) <= 0.01 * 4e4


@settings(max_examples=300, deadline=None)
@given(
    q=unit_quats(),
    x_des=st.one_of(directions(), st.just((0.0, 0.0, 0.0)), st.just((-1.0, 0.0, 0.0))),
    omega=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    accel=st.tuples(*[st.one_of(st.just(0.0), st.floats(1e-4, 10.0))] * 3),
    integral=st.tuples(*[st.floats(-1.0, 1.0)] * 3),
    gains=gains_strategy,
    spoil=st.one_of(st.none(), st.tuples(st.integers(0, 16), st.sampled_from(NON_FINITE))),
)
def test_the_compiled_attitude_law_is_its_source_to_the_bit(
    q: Quat,
    x_des: Vec3,
    omega: Vec3,
    accel: Vec3,
    integral: Vec3,
    gains: AttitudeGains,
    spoil: tuple[int, float] | None,
) -> None:
    """The kernel against its own Python source (zero authority, a zero or reversed setpoint and non-finite
    inputs included): the same IEEE operations in the same order, so equal bits, signed zeros and NaNs alike."""
    flat = [*q, *omega, *x_des, 5e4, 5e6, 5e6, *accel, DT]
    if spoil is not None:
        flat[spoil[0]] = spoil[1]
    args = (
        tuple(flat[0:4]),
        tuple(flat[4:7]),
        tuple(flat[7:10]),
        tuple(flat[10:13]),
        tuple(flat[13:16]),
        flat[16],
        (gains.kp_per_s, gains.rate_max_rad_s, gains.kr_per_s, gains.ki_per_s2, gains.i_max_rad_s2,
         gains.roll_kd_per_s, gains.stop_margin),
        integral,
    )  # fmt: skip
    compiled = attitude_law(*args)
    source = python_function(attitude_law)(*args)

    def bits(value: object) -> object:
        if isinstance(value, tuple):
            return tuple(bits(v) for v in value)
        return float(value).hex() if isinstance(value, float) else value

    assert bits(compiled) == bits(source)
    if spoil is None and any(x_des):
        x = (float(x_des[0]), float(x_des[1]), float(x_des[2]))
        assert bits(pointing_error(q, *x)) == bits(python_function(pointing_error)(q, *x))
