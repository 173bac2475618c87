"""Navigation: an error-state extended Kalman filter.

Nominal state: position and velocity (NED), attitude (quaternion body-to-NED), accelerometer and gyro biases.
Error state (15): dp, dv, dtheta (body axes), dba, dbg. Propagated on every IMU sample; corrected by GPS
position and velocity, barometric and radar altitude, and the magnetometer, each at its own rate. Delayed
measurements (GPS latency, radar latency) are compared with the estimate at their time of validity, kept in a
short history, and the correction applied now: the usual approximation when the delay is short against the
error dynamics. Every update is gated on its normalised innovation (chi-square, 99.9 %); a sensor frame with
non-finite values is refused and counted, never propagated.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from booster.frames import Quat, Vec3, quat_from_rotation_vector, quat_multiply, rotation_matrix
from booster.jit import kernel
from booster.mission import Sensors
from fsw.frame_kernels import quat_from_rotation_vector_kernel, quat_multiply_kernel
from fsw.vehicle_model import VehicleModel

# Error-state layout (the one place that knows it)
DP, DV, DTH, DBA, DBG = slice(0, 3), slice(3, 6), slice(6, 9), slice(9, 12), slice(12, 15)
N_ERR = 15


def _gps_jacobian() -> np.ndarray:
    H = np.zeros((6, N_ERR))
    H[0:3, DP] = np.eye(3)
    H[3:6, DV] = np.eye(3)
    return H


# GPS measures position and velocity; one matrix for every update, never written. (Not flagged read-only: the
# compiled correction would then need a second specialisation, loaded or compiled in flight at the first fix.)
_H_GPS = _gps_jacobian()
CHI2_999 = {1: 10.83, 3: 16.27, 6: 22.46}  # chi-square 99.9 % points per degrees of freedom
HISTORY_S = 1.0
BARO_FALLBACK_AFTER_S = 1.0  # the barometer is used only when GPS has been out this long
GPS_RESET_AFTER_S = 5.0  # rejected that long: trust GPS again (a diverged filter, not a glitch)

# ESTIMATOR_STATUS flags (MAVLink ESTIMATOR_STATUS_FLAGS)
EST_ATTITUDE = 1
EST_VELOCITY_HORIZ = 2
EST_VELOCITY_VERT = 4
EST_POS_HORIZ_ABS = 16
EST_POS_VERT_ABS = 32
EST_POS_VERT_AGL = 64
EST_GPS_GLITCH = 1024
EST_ACCEL_ERROR = 2048


@dataclass(frozen=True, slots=True)
class ImuReading:
    t_s: float
    accel_b_m_s2: Vec3
    gyro_b_rad_s: Vec3
    mag_b_gauss: Vec3


@dataclass(frozen=True, slots=True)
class GpsReading:
    t_s: float  # time of validity
    pos_ned_m: Vec3
    vel_ned_m_s: Vec3
    sigma_h_m: float
    sigma_v_m: float
    sigma_vel_m_s: float


@dataclass(frozen=True, slots=True)
class AltitudeReading:
    t_s: float  # time of validity
    alt_m: float  # geometric altitude of the vehicle origin above the deck
    sigma_m: float


@dataclass(slots=True)
class InnovationStats:
    """Normalised test ratios (innovation^2 / gate) of the last update of each kind; 1.0 is the gate."""

    gps_pos: float = 0.0
    gps_vel: float = 0.0
    baro: float = 0.0
    radar: float = 0.0
    mag: float = 0.0
    accepted: dict[str, int] = field(default_factory=lambda: dict.fromkeys(("gps", "baro", "radar", "mag"), 0))
    rejected: dict[str, int] = field(default_factory=lambda: dict.fromkeys(("gps", "baro", "radar", "mag"), 0))
    bad_frames: int = 0


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def _normalised(q: Quat) -> Quat:
    n = math.sqrt(sum(c * c for c in q))
    return (q[0] / n, q[1] / n, q[2] / n, q[3] / n)


def _finite(*vectors: Vec3) -> bool:
    return all(math.isfinite(c) for v in vectors for c in v)


class StateHistory:
    """The last `length` estimates (time, position, velocity, attitude), for measurements whose time of validity
    is in the past. A ring of arrays rather than a list of records: a correction moves every stored estimate at
    once (it was a Python loop over a second of them, a quarter of a millisecond per update)."""

    def __init__(self, length: int) -> None:
        self._t = np.zeros(length)
        self._p = np.zeros((length, 3))  # zeros, not empty: `correct` adds to unfilled slots too
        self._v = np.zeros((length, 3))
        self._q: list[Quat] = [(1.0, 0.0, 0.0, 0.0)] * length
        self._start = 0  # the oldest record's slot
        self._n = 0

    def __len__(self) -> int:
        return self._n

    def clear(self) -> None:
        self._start = self._n = 0

    def append(self, t_s: float, p: np.ndarray, v: np.ndarray, q: Quat) -> None:
        """Store one estimate, dropping the oldest when full."""
        length = len(self._t)
        if self._n < length:
            slot = (self._start + self._n) % length
            self._n += 1
        else:
            slot = self._start
            self._start = (self._start + 1) % length
        self._t[slot] = t_s
        self._p[slot] = p
        self._v[slot] = v
        self._q[slot] = q

    def _slots(self) -> np.ndarray:
        """Oldest first."""
        return (self._start + np.arange(self._n)) % len(self._t)

    def nearest(self, t_s: float) -> int | None:
        """The slot of the stored estimate nearest in time (the older of two as near), or None when `t_s` is at
        or after the newest one, or nothing is stored."""
        n, start, t = self._n, self._start, self._t
        length = len(t)
        if n == 0 or t_s >= t[(start + n - 1) % length]:
            return None
        # The times rise oldest to newest: the nearest is the first at or after t_s, or the one before it. A
        # bisection, not numpy over the ring (a GPS update's lookup was a fifth of its time).
        low, high = 0, n - 1
        while low < high:
            mid = (low + high) // 2
            if t[(start + mid) % length] < t_s:
                low = mid + 1
            else:
                high = mid
        if low > 0 and abs(t[(start + low - 1) % length] - t_s) <= abs(t[(start + low) % length] - t_s):
            low -= 1
        return (start + low) % length

    def pos_vel(self, slot: int) -> tuple[np.ndarray, np.ndarray]:
        return self._p[slot].copy(), self._v[slot].copy()

    def attitude(self, slot: int) -> Quat:
        return self._q[slot]

    def correct(self, dp: np.ndarray, dv: np.ndarray) -> None:
        """Every stored estimate takes the filter's correction. The whole ring at once: a slot not yet filled
        is overwritten before it is read, and the add costs less than picking out the filled ones."""
        self._p += dp
        self._v += dv

    def records(self) -> list[tuple[float, np.ndarray, np.ndarray, Quat]]:
        """Oldest first, as copies."""
        return [(float(self._t[i]), self._p[i].copy(), self._v[i].copy(), self._q[i]) for i in self._slots()]


class Ekf:
    def __init__(self, sensors: Sensors, model: VehicleModel, frame_dt_s: float) -> None:
        self.model = model
        imu = sensors.imu
        dt = frame_dt_s
        # Discrete process noise per IMU step. The IMU's white noise plus a floor for what a per-frame
        # sample misses (vibration, the specific force changing within the frame).
        accel_sigma = math.hypot(imu.accel_noise_m_s2, 0.05)
        gyro_sigma = math.hypot(imu.gyro_noise_rad_s, 2e-4)
        q = np.zeros(N_ERR)
        q[DV] = (accel_sigma * dt) ** 2
        q[DTH] = (gyro_sigma * dt) ** 2
        q[DBA] = (max(imu.accel_bias_walk_m_s2_sqrt_s, 1e-5)) ** 2 * dt
        q[DBG] = (max(imu.gyro_bias_walk_rad_s_sqrt_s, 1e-7)) ** 2 * dt
        self._q_diag = q  # per error state: the process noise matrix is diagonal
        self._bias_sigma = (max(imu.accel_bias_m_s2, 1e-3), max(imu.gyro_bias_rad_s, 1e-5))
        self._mag_ned = np.array(sensors.magnetic_field_ned_gauss)
        self._mag_sigma = 0.003
        self.p: np.ndarray = np.zeros(3)
        self.v: np.ndarray = np.zeros(3)
        self.q: Quat = (1.0, 0.0, 0.0, 0.0)
        self.ba = np.zeros(3)
        self.bg: np.ndarray = np.zeros(3)
        self.P = np.eye(N_ERR)
        self.omega_b = np.zeros(3)  # bias-corrected rate of the last IMU sample
        self.specific_force_b = np.zeros(3)
        self.t_s = 0.0
        self.initialised = False
        self.stats = InnovationStats()
        self._history = StateHistory(max(2, round(HISTORY_S / dt)))
        self._gps_rejected_since: float | None = None
        self._last_gps_accept_s: float | None = None
        _warm_up()

    # --- set-up ---------------------------------------------------------------------------------------
    def initialise(
        self,
        t_s: float,
        pos: Vec3,
        vel: Vec3,
        q: Quat,
        pos_sigma_m: Vec3,
        vel_sigma_m_s: float,
        att_sigma_rad: float,
        gyro_bias_rad_s: Vec3 = (0.0, 0.0, 0.0),
        gyro_bias_sigma_rad_s: float | None = None,
    ) -> None:
        """Start from a handover: the gyro bias is the datasheet's turn-on sigma about zero unless a calibration
        (`gyro_bias_rad_s` and its sigma, capped at the turn-on sigma) is given."""
        self.t_s = t_s
        self.p = np.array(pos, dtype=float)
        self.v = np.array(vel, dtype=float)
        self.q = _normalised(q)
        self.ba = np.zeros(3)
        self.bg = np.array(gyro_bias_rad_s, dtype=float)
        sigma = np.zeros(N_ERR)
        sigma[DP] = pos_sigma_m
        sigma[DV] = vel_sigma_m_s
        sigma[DTH] = att_sigma_rad
        sigma[DBA] = self._bias_sigma[0]
        # A calibration is never trusted less than the datasheet's turn-on sigma it improves on.
        turn_on = self._bias_sigma[1]
        sigma[DBG] = turn_on if gyro_bias_sigma_rad_s is None else min(gyro_bias_sigma_rad_s, turn_on)
        self.P = np.diag(sigma**2)
        self._history.clear()
        self.initialised = True

    # --- propagation ------------------------------------------------------------------------------------
    def propagate(self, imu: ImuReading, dt: float) -> bool:
        """One IMU step; False (and nothing changes) when the sample is not finite."""
        if not _finite(imu.accel_b_m_s2, imu.gyro_b_rad_s) or not math.isfinite(dt) or dt <= 0.0:
            self.stats.bad_frames += 1
            return False
        g = self.model.gravity_m_s2(-float(self.p[2]))
        # New arrays each step, never the old ones rewritten: the history and the telemetry hold on to them.
        p, v, P = np.empty(3), np.empty(3), np.empty((N_ERR, N_ERR))
        specific_force_b, omega_b = np.empty(3), np.empty(3)
        q = _propagate(
            self.p,
            self.v,
            self.q,
            self.ba,
            self.bg,
            self.P,
            imu.accel_b_m_s2,
            imu.gyro_b_rad_s,
            self.specific_force_b,
            self._q_diag,
            g,
            dt,
            p,
            v,
            P,
            specific_force_b,
            omega_b,
        )
        self.p, self.v, self.q, self.P, self.specific_force_b, self.omega_b = p, v, q, P, specific_force_b, omega_b
        self.t_s = imu.t_s
        self._history.append(imu.t_s, self.p, self.v, self.q)
        return True

    def _at(self, t_s: float) -> tuple[np.ndarray, np.ndarray]:
        """Position and velocity estimate at an earlier time of validity (nearest stored sample)."""
        slot = self._history.nearest(t_s)
        return (self.p, self.v) if slot is None else self._history.pos_vel(slot)

    def attitude_at(self, t_s: float) -> Quat:
        """The attitude estimate at an earlier time of validity (nearest stored sample): a delayed radar range
        is turned into height with the tilt it was measured at (0.3 deg of lean in its 50 ms is 0.45 m at
        500 m)."""
        slot = self._history.nearest(t_s)
        return self.q if slot is None else self._history.attitude(slot)

    # --- correction -----------------------------------------------------------------------------------
    def _update(self, kind: str, nu: np.ndarray, H: np.ndarray, R: np.ndarray) -> tuple[bool, float]:
        dx: np.ndarray = np.empty(N_ERR)
        P = np.empty((N_ERR, N_ERR))
        test = _correction(self.P, nu, H, R, CHI2_999[len(nu)], dx, P)
        if test > 1.0:
            self.stats.rejected[kind] += 1
            return False, test
        self.P = P
        self.p = self.p + dx[DP]
        self.v = self.v + dx[DV]
        # The stored past estimates take the same correction, or a delayed measurement would keep seeing
        # errors that have already been fixed.
        self._history.correct(dx[DP], dx[DV])
        self.q = _normalised(quat_multiply(self.q, quat_from_rotation_vector(dx[DTH])))
        self.ba = self.ba + dx[DBA]
        self.bg = self.bg + dx[DBG]
        self.stats.accepted[kind] += 1
        return True, test

    def update_gps(self, gps: GpsReading) -> bool:
        if not _finite(gps.pos_ned_m, gps.vel_ned_m_s):
            self.stats.bad_frames += 1
            return False
        p_then, v_then = self._at(gps.t_s)
        nu = np.concatenate((np.array(gps.pos_ned_m) - p_then, np.array(gps.vel_ned_m_s) - v_then))
        sh, sv, svel = max(gps.sigma_h_m, 0.1), max(gps.sigma_v_m, 0.1), max(gps.sigma_vel_m_s, 0.01)
        R = np.diag([sh**2, sh**2, sv**2, svel**2, svel**2, svel**2])
        ok, test = self._update("gps", nu, _H_GPS, R)
        self.stats.gps_pos = test
        self.stats.gps_vel = test
        if ok:
            self._gps_rejected_since = None
            self._last_gps_accept_s = gps.t_s
        else:
            if self._gps_rejected_since is None:
                self._gps_rejected_since = gps.t_s
            elif gps.t_s - self._gps_rejected_since > GPS_RESET_AFTER_S:
                # Rejected for seconds on end: the filter, not the receiver, is wrong. Start over from GPS.
                self.p = np.array(gps.pos_ned_m)
                self.v = np.array(gps.vel_ned_m_s)
                self.P[0:6, :] = 0.0
                self.P[:, 0:6] = 0.0
                self.P[DP, DP] = np.diag([sh**2, sh**2, sv**2])
                self.P[DV, DV] = np.eye(3) * svel**2
                self._gps_rejected_since = None
        return ok

    def _update_altitude(self, kind: str, reading: AltitudeReading) -> bool:
        if not math.isfinite(reading.alt_m):
            self.stats.bad_frames += 1
            return False
        p_then, _ = self._at(reading.t_s)
        nu = np.array([reading.alt_m - (-float(p_then[2]))])
        H = np.zeros((1, N_ERR))
        H[0, 2] = -1.0
        ok, test = self._update(kind, nu, H, np.array([[reading.sigma_m**2]]))
        setattr(self.stats, kind, test)
        return ok

    def update_baro(self, reading: AltitudeReading) -> bool:
        """A fallback only: the barometer's bias (metres at altitude) would otherwise outweigh GPS."""
        if self._last_gps_accept_s is not None and reading.t_s - self._last_gps_accept_s < BARO_FALLBACK_AFTER_S:
            return False
        return self._update_altitude("baro", reading)

    def update_radar(self, reading: AltitudeReading) -> bool:
        return self._update_altitude("radar", reading)

    def update_mag(self, mag_b_gauss: Vec3) -> bool:
        if not _finite(mag_b_gauss):
            self.stats.bad_frames += 1
            return False
        R = np.array(rotation_matrix(self.q))
        predicted = R.T @ self._mag_ned
        nu = np.array(mag_b_gauss) - predicted
        H = np.zeros((3, N_ERR))
        H[:, DTH] = _skew(predicted)
        ok, test = self._update("mag", nu, H, np.eye(3) * self._mag_sigma**2)
        self.stats.mag = test
        return ok

    # --- outputs --------------------------------------------------------------------------------------
    @property
    def pos_sigma_m(self) -> tuple[float, float]:
        """(horizontal, vertical) 1-sigma."""
        return math.sqrt(max(self.P[0, 0], self.P[1, 1])), math.sqrt(self.P[2, 2])

    def flags(self, radar_recent: bool) -> int:
        # The diagonal once, as floats (indexing the matrix element by element was most of this).
        d = self.P.diagonal().tolist()
        attitude = d[6:9]
        flags = 0
        if not any(math.isnan(x) for x in attitude) and max(attitude) < math.radians(3.0) ** 2:  # np.max's NaN
            flags |= EST_ATTITUDE
        if max(d[3], d[4]) < 1.0:
            flags |= EST_VELOCITY_HORIZ
        if d[5] < 1.0:
            flags |= EST_VELOCITY_VERT
        h, v = math.sqrt(max(d[0], d[1])), math.sqrt(d[2])  # pos_sigma_m
        if h < 10.0:
            flags |= EST_POS_HORIZ_ABS
        if v < 10.0:
            flags |= EST_POS_VERT_ABS
        if radar_recent:
            flags |= EST_POS_VERT_AGL
        if self._gps_rejected_since is not None:
            flags |= EST_GPS_GLITCH
        if self.stats.bad_frames:
            flags |= EST_ACCEL_ERROR
        return flags


@kernel(
    signature="UniTuple(f8, 4)(f8[::1], f8[::1], UniTuple(f8, 4), f8[::1], f8[::1], f8[:, ::1], UniTuple(f8, 3),"
    " UniTuple(f8, 3), f8[::1], f8[::1], f8, f8, f8[::1], f8[::1], f8[:, ::1], f8[::1], f8[::1])"
)
def _propagate(
    p: np.ndarray,
    v: np.ndarray,
    q: Quat,
    ba: np.ndarray,
    bg: np.ndarray,
    P: np.ndarray,
    accel_b_m_s2: Vec3,
    gyro_b_rad_s: Vec3,
    specific_force_prev_b: np.ndarray,
    q_diag: np.ndarray,
    g: float,
    dt: float,
    p_new: np.ndarray,
    v_new: np.ndarray,
    P_out: np.ndarray,
    a_b: np.ndarray,
    w_b: np.ndarray,
) -> Quat:
    """One IMU step of the nominal state and the error covariance: the new quaternion returned, the new p, v
    and P, the specific force and the rate written into the last five arrays (compiled: as numpy calls on
    3-vectors and 15 x 15 blocks it was the FSW's largest cost; into the caller's arrays: an array returned
    costs more to hand over than this to compute)."""
    # Unpacked, not indexed: a sample of ints and floats (a test's, never the wire's) is a tuple of mixed types.
    f_x, f_y, f_z = accel_b_m_s2
    g_x, g_y, g_z = gyro_b_rad_s
    a_b[0], a_b[1], a_b[2] = f_x - ba[0], f_y - ba[1], f_z - ba[2]
    w_b[0], w_b[1], w_b[2] = g_x - bg[0], g_y - bg[1], g_z - bg[2]
    qw, qx, qy, qz = q
    R = np.empty((3, 3))
    R[0, 0] = 1.0 - 2.0 * (qy * qy + qz * qz)
    R[0, 1] = 2.0 * (qx * qy - qw * qz)
    R[0, 2] = 2.0 * (qx * qz + qw * qy)
    R[1, 0] = 2.0 * (qx * qy + qw * qz)
    R[1, 1] = 1.0 - 2.0 * (qx * qx + qz * qz)
    R[1, 2] = 2.0 * (qy * qz - qw * qx)
    R[2, 0] = 2.0 * (qx * qz - qw * qy)
    R[2, 1] = 2.0 * (qy * qz + qw * qx)
    R[2, 2] = 1.0 - 2.0 * (qx * qx + qy * qy)
    for i in range(3):
        acc = R[i, 0] * a_b[0] + R[i, 1] * a_b[1] + R[i, 2] * a_b[2] + (g if i == 2 else 0.0)
        p_new[i] = p[i] + v[i] * dt + 0.5 * acc * dt * dt
        v_new[i] = v[i] + acc * dt
    step = quat_multiply_kernel(q, quat_from_rotation_vector_kernel((w_b[0] * dt, w_b[1] * dt, w_b[2] * dt)))
    norm = math.sqrt(step[0] * step[0] + step[1] * step[1] + step[2] * step[2] + step[3] * step[3])
    q_new = (step[0] / norm, step[1] / norm, step[2] / norm, step[3] / norm)
    # Error-state transition: F = I plus dp/dv, dv/dtheta = -R [a]x, dv/dba = -R, dtheta/dtheta = -[w]x,
    # dtheta/dbg = -I, each times dt.
    F = np.eye(N_ERR)
    ax, ay, az = a_b[0], a_b[1], a_b[2]
    wx, wy, wz = w_b[0], w_b[1], w_b[2]
    for i in range(3):
        F[i, 3 + i] = dt
        F[6 + i, 12 + i] = -dt
        r0, r1, r2 = R[i, 0], R[i, 1], R[i, 2]
        # -R [a]x: row i of R times the skew matrix of a
        F[3 + i, 6] = -(r1 * az - r2 * ay) * dt
        F[3 + i, 7] = -(-r0 * az + r2 * ax) * dt
        F[3 + i, 8] = -(r0 * ay - r1 * ax) * dt
        for j in range(3):
            F[3 + i, 9 + j] = -R[i, j] * dt
    F[6, 7], F[6, 8] = wz * dt, -wy * dt
    F[7, 6], F[7, 8] = -wz * dt, wx * dt
    F[8, 6], F[8, 7] = wy * dt, -wx * dt
    P_new = F @ P @ F.T
    for i in range(N_ERR):
        P_new[i, i] += q_diag[i]
    # A sample per frame misses how the specific force moved within the frame: about half the change since the
    # last sample, per axis (an engine lighting is tens of m/s^2 in a few frames); R diag(m) in NED.
    missed = np.empty((3, 3))
    for j in range(3):
        m = 0.5 * (a_b[j] - specific_force_prev_b[j]) * dt
        for i in range(3):
            missed[i, j] = R[i, j] * m
    for i in range(3):
        for j in range(3):
            P_new[3 + i, 3 + j] += (
                missed[i, 0] * missed[j, 0] + missed[i, 1] * missed[j, 1] + missed[i, 2] * missed[j, 2]
            )
    # Round-off must not make it asymmetric.
    P_out[:, :] = 0.5 * (P_new + P_new.T)
    return q_new


@kernel(signature="f8(f8[:, ::1], f8[::1], f8[:, ::1], f8[:, ::1], f8, f8[::1], f8[:, ::1])")
def _correction(
    P: np.ndarray, nu: np.ndarray, H: np.ndarray, R: np.ndarray, gate: float, dx: np.ndarray, P_out: np.ndarray
) -> float:
    """The normalised innovation test (over 1: outside the gate, and nothing written); inside it, the
    error-state correction into `dx` and the corrected covariance in Joseph form (it stays positive definite),
    symmetrised, into `P_out`; compiled for the FSW's cycle."""
    S = H @ P @ H.T + R
    S_inv = np.linalg.inv(S)
    test = float(nu @ S_inv @ nu) / gate
    if test > 1.0:
        return test
    K = P @ H.T @ S_inv
    dx[:] = K @ nu
    I_KH = np.eye(N_ERR) - K @ H
    P_new = I_KH @ P @ I_KH.T + K @ R @ K.T
    P_out[:, :] = 0.5 * (P_new + P_new.T)
    return test


def _warm_up() -> None:
    """Compile the kernels (or load them from the cache: a few tenths of a second) before the loop runs, not in
    its first cycle (in real time, a missed deadline)."""
    eye, zero, out = np.eye(N_ERR), np.zeros(3), np.empty(3)
    _propagate(zero, zero, (1.0, 0.0, 0.0, 0.0), zero, zero, eye, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), zero,
               np.zeros(N_ERR), 9.8, 0.01, out, out.copy(), eye.copy(), out.copy(), out.copy())  # fmt: skip
    H = np.zeros((1, N_ERR))
    H[0, 2] = 1.0
    _correction(eye, np.zeros(1), H, np.eye(1), 1.0, np.empty(N_ERR), eye.copy())
