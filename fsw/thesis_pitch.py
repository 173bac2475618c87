"""The thesis's section 6 set-up for `ideal_wrench` missions: pitch by the body-y moment, velocity by ideal forces.

The controller commands the resultant body force and moment (channels 0-5, booster.protocol.WrenchChannel); the
FSW still sees only its sensors (the EKF's estimate, never the truth).

Pitch setpoint (section 6.2.1; the figure with its timings did not survive the text extraction, so this is our
reading, set by the TP_* parameters): theta0 (the pitch at separation) ramped up at TP_RATE_UP to TP_PEAK_DEG,
just under 180 deg (section 6.2.2: the thesis's solver admitted pitch below 180 deg only, so the hold sits
slightly under it), held TP_HOLD_S ("a few seconds"), ramped down at TP_RATE_DOWN to TP_FINAL_DEG (90: vertical),
held to touchdown. 1 deg/s is the rate at which the thesis's own PID gains (eq. 43) give errors of the thesis's
order on the rigid body (max 0.9 deg against its 0.716); at 3 deg/s they give 2.7 deg.

Pitch control (the thesis's PID on the pitch angle, moment per radian): My = kp e + ki int(e) + kd (theta_sp_dot
- q), the derivative taken as the setpoint's rate minus the gyro's body rate (the thesis differentiated the error;
the same thing without differencing a noisy angle). With TP_DOB the disturbance observer's moment (the air's and
any constant disturbance) is cancelled. Or the attitude MPC (fsw/attitude_mpc.py) on the same setpoint, with the
profile's future setpoints over its horizon (TP_PREVIEW) and the observer's moment in its model (TP_DOB). The
thesis zeroes the x and z moments and cancels their disturbances; the disturbance here is on y only, and a PD,
the same for every setting, holds roll rate and the stage axis in the trajectory plane (the MPC does its own).

Velocity (section 6.2.3: per axis, a profile that brakes the stage to a safe landing speed, forces from a
proportional loop with the gravity and aerodynamic forces fed back): the horizontal speed follows a braking curve
towards the target at TP_ACC_H, the descent speed one towards the deck at TP_ACC_V ending at TP_TD_VEL; the
acceleration asked is the curve's own deceleration plus TP_VEL_K times the speed error, and the force is
m (a - g) less the air's force, which the accelerometers measure (specific force times mass, less the force
commanded).

Modes, as for the full vehicle where they mean something: STANDBY until armed and started (separation), COAST for
the separation frame, FLIP while the pitch profile ramps and holds, AERO_DESCENT once it holds its final value,
LANDING_BURN once the legs are due (the final braking), LANDED at touchdown and SAFED 2 s later. ABORT and SAFED
command no wrench at all.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from booster.frames import Vec3, rotation_matrix, thesis_pitch_rad
from booster.mission import Mission
from booster.protocol import N_CHANNELS, Channel, FlightMode, WrenchChannel
from fsw import vehicle_model
from fsw.attitude_mpc import MpcSettings
from fsw.control import pointing_error_b
from fsw.flight_software import FlightSoftware
from fsw.guidance import GuidanceOutput, NavState
from fsw.params import ParamStore
from fsw.sequencer import Decision, legs_due

AERO_FILTER_TAU_S = 0.5  # the measured air force is smoothed: accelerometer noise times 228 t is 5 kN
HORIZONTAL_K_POS = 0.2  # 1/s: the braking curves turn linear near their goal (no infinite slope at zero)
VERTICAL_K_POS = 0.2  # 1/s
# Roll and yaw hold (every setting): natural frequency 1 rad/s, critically damped; roll rate damped at 2 /s.
YAW_OMEGA_RAD_S = 1.0
ROLL_KD_PER_S = 2.0

# The two settings of the comparison, as parameter overrides (applied over the mission's `fsw.parameters`).
# Thesis: eq. 43 gains, no observer; MPC sample 0.1 s, horizon 5, control horizon 2 (section 6.3.1) with
# Matlab's cost shape (no terminal term) and no preview (the Simulink MPC block's default), our weights (the
# thesis gives none). Ours: the parameter defaults (PID 3 rad/s critically damped with the observer; MPC 20 ms,
# horizon 25, control horizon 5, LQR terminal cost, preview and observer).
SETTINGS: dict[str, dict[str, dict[str, float]]] = {
    "pid": {
        "thesis": {"TP_KP": 3.066e6, "TP_KI": 3.448e4, "TP_KD": 6.060e7, "TP_DOB": 0.0},
        "ours": {"TP_KP": 2.8e8, "TP_KI": 2.1e8, "TP_KD": 1.9e8, "TP_DOB": 1.0},
    },
    "mpc": {
        "thesis": {"MPC_TS_S": 0.1, "MPC_N": 5.0, "MPC_NC": 2.0, "TP_MPC_TERM": 0.0, "TP_PREVIEW": 0.0, "TP_DOB": 0.0},
        "ours": {"MPC_TS_S": 0.02, "MPC_N": 25.0, "MPC_NC": 5.0, "TP_MPC_TERM": 1.0, "TP_PREVIEW": 1.0, "TP_DOB": 1.0},
    },
}


# --- the setpoint profile ------------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class PitchProfile:
    """Ramp up, hold, ramp down, hold; time since separation, angles in rad (the thesis's pitch)."""

    theta0_rad: float
    peak_rad: float
    hold_s: float
    final_rad: float
    rate_up_rad_s: float
    rate_down_rad_s: float

    @staticmethod
    def from_params(theta0_rad: float, params: ParamStore) -> PitchProfile:
        return PitchProfile(
            theta0_rad=theta0_rad,
            peak_rad=math.radians(params["TP_PEAK_DEG"]),
            hold_s=params["TP_HOLD_S"],
            final_rad=math.radians(params["TP_FINAL_DEG"]),
            rate_up_rad_s=math.radians(params["TP_RATE_UP"]),
            rate_down_rad_s=math.radians(params["TP_RATE_DOWN"]),
        )

    @property
    def corners_s(self) -> tuple[float, float, float]:
        """End of the ramp up, of the hold, of the ramp down (a theta0 above the peak skips the ramp up)."""
        up = max(self.peak_rad - self.theta0_rad, 0.0) / self.rate_up_rad_s
        hold = up + self.hold_s
        down = hold + abs(self.peak_rad - self.final_rad) / self.rate_down_rad_s
        return up, hold, down

    def at(self, t_s: float) -> tuple[float, float]:
        """(setpoint, its rate) at t_s since separation; before separation theta0."""
        up, hold, down = self.corners_s
        if t_s <= 0.0:
            return self.theta0_rad, 0.0
        if t_s < up:
            return self.theta0_rad + self.rate_up_rad_s * t_s, self.rate_up_rad_s
        if t_s < hold:
            return self.peak_rad, 0.0
        if t_s < down:
            sign = 1.0 if self.final_rad >= self.peak_rad else -1.0
            return self.peak_rad + sign * self.rate_down_rad_s * (t_s - hold), sign * self.rate_down_rad_s
        return self.final_rad, 0.0


def pitch_axis_ned(pitch_rad: float, heading_rad: float) -> Vec3:
    """The stage axis at the thesis's pitch in the vertical plane of the heading (0 along it, pi/2 up)."""
    c = math.cos(pitch_rad)
    return c * math.cos(heading_rad), c * math.sin(heading_rad), -math.sin(pitch_rad)


def wrap_pi(angle_rad: float) -> float:
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


# --- the velocity profile ------------------------------------------------------------------------------------
def braking_curve(distance_m: float, accel_m_s2: float, k_pos_per_s: float) -> tuple[float, float]:
    """Speed towards a goal `distance_m` away that stops exactly on it at constant deceleration, turning linear
    (k_pos) near it; and the deceleration that following the curve takes, (speed m/s, deceleration m/s2)."""
    d = max(distance_m, 0.0)
    root = math.sqrt(2.0 * accel_m_s2 * d)
    linear = k_pos_per_s * d
    if linear <= root:
        return linear, k_pos_per_s * linear  # ds/dt = k * (-s)
    return root, accel_m_s2


@dataclass(frozen=True, slots=True)
class VelocityGains:
    accel_h_m_s2: float
    accel_v_m_s2: float
    accel_max_m_s2: float
    k_vel_per_s: float
    touchdown_m_s: float
    qbar_max_pa: float

    @staticmethod
    def from_params(params: ParamStore) -> VelocityGains:
        return VelocityGains(
            params["TP_ACC_H"],
            params["TP_ACC_V"],
            params["TP_ACC_MAX"],
            params["TP_VEL_K"],
            params["TP_TD_VEL"],
            params["TP_QBAR_MAX"],
        )


def velocity_accel_cmd_ned(
    pos_from_target_ned_m: np.ndarray,
    vel_ned_m_s: np.ndarray,
    feet_height_m: float,
    air_density_kg_m3: float,
    gravity_m_s2: float,
    gains: VelocityGains,
) -> np.ndarray:
    """The acceleration (NED, gravity not included) that keeps the stage on its braking curves, its descent slowed
    so the dynamic pressure stays under qbar_max (the horizontal speed counted: it may stop the descent)."""
    offset = pos_from_target_ned_m[:2]
    distance = float(np.hypot(offset[0], offset[1]))
    speed_h, decel_h = braking_curve(distance, gains.accel_h_m_s2, HORIZONTAL_K_POS)
    towards = -offset / distance if distance > 1e-6 else np.zeros(2)
    v_sp = np.zeros(3)
    a_ff = np.zeros(3)
    v_sp[:2] = towards * speed_h
    a_ff[:2] = -towards * decel_h
    speed_v, decel_v = braking_curve(feet_height_m, gains.accel_v_m_s2, VERTICAL_K_POS)
    v_sp[2] = gains.touchdown_m_s + speed_v
    a_ff[2] = -decel_v
    speed_sq_max = 2.0 * gains.qbar_max_pa / max(air_density_kg_m3, 1e-12)
    descent_max = math.sqrt(max(speed_sq_max - float(vel_ned_m_s[0] ** 2 + vel_ned_m_s[1] ** 2), 0.0))
    if v_sp[2] > descent_max:
        v_sp[2], a_ff[2] = descent_max, 0.0
    accel = a_ff + gains.k_vel_per_s * (v_sp - vel_ned_m_s)
    accel = np.clip(accel, -gains.accel_max_m_s2, gains.accel_max_m_s2)
    # Vertically the forces only brake: gravity does the accelerating, so the stage first flies the ballistic
    # arc of its 707 m/s climb (the thesis's figure 34: speed down, then up in the fall, then braked).
    accel[2] = min(float(accel[2]), gravity_m_s2)
    return accel


# --- the flight software -------------------------------------------------------------------------------------
@dataclass(slots=True)
class PitchPid:
    """The thesis's PID on the pitch angle, in moment per radian, with the integral bounded (anti-windup)."""

    kp: float
    ki: float
    kd: float
    integral_limit_rad_s: float = 0.5
    integral: float = 0.0

    def reset(self) -> None:
        self.integral = 0.0

    def update(self, error_rad: float, rate_error_rad_s: float, dt_s: float) -> float:
        if not (math.isfinite(error_rad) and math.isfinite(rate_error_rad_s)):
            return 0.0
        self.integral = max(
            -self.integral_limit_rad_s, min(self.integral_limit_rad_s, self.integral + error_rad * dt_s)
        )
        return self.kp * error_rad + self.ki * self.integral + self.kd * rate_error_rad_s


class ThesisPitchSoftware(FlightSoftware):
    """FlightSoftware for `ideal_wrench` missions: the estimator, sequencer commands, observer, MPC and outputs
    are the base class's; sequencing, guidance, control and command are the thesis set-up's."""

    ACTUATORS = "ideal_wrench"
    # Its guidance is a lookup of the pitch profile, and `booster compare` scores the pitch against the setpoint
    # of the same frame: no guidance ahead.
    GUIDE_AHEAD = False

    def can_hover(self, nav: NavState) -> bool:
        """The ideal forces reach zero: the set-up brakes to a standstill and sinks onto the deck."""
        return True

    def __init__(self, mission: Mission, params: ParamStore) -> None:
        wrench = mission.vehicle.ideal_wrench
        if wrench is None:
            raise ValueError(f"{mission.name}: ideal_wrench limits missing")
        self.force_max_n = np.array(wrench.force_max_n)
        self.moment_max_n_m = np.array(wrench.moment_max_n_m)
        self.pid = PitchPid(params["TP_KP"], params["TP_KI"], params["TP_KD"])
        self.profile: PitchProfile | None = None  # fixed at separation (theta0 is the pitch there)
        self.velocity_gains = VelocityGains.from_params(params)
        self.wrench_b = np.zeros(6)  # the last command, physical units (N, N m)
        self._force_ned_n = np.zeros(3)
        self._aero_ned_n: np.ndarray | None = None
        self._mpc_next_cycle = 0
        self._mpc_hold: np.ndarray | None = None
        self.setpoint_rad = math.nan
        super().__init__(mission, params)

    def _mpc_settings(self) -> MpcSettings:
        settings = FlightSoftware._mpc_settings(self)
        return MpcSettings(
            sample_time_s=settings.sample_time_s,
            horizon=settings.horizon,
            control_horizon=settings.control_horizon,
            w_att=settings.w_att,
            w_rate=settings.w_rate,
            w_accel=settings.w_accel,
            w_jerk=settings.w_jerk,
            max_iter=settings.max_iter,
            terminal_cost=self.params["TP_MPC_TERM"] >= 0.5,
        )

    def params_changed(self) -> None:
        super().params_changed()
        self.pid.kp, self.pid.ki, self.pid.kd = self.params["TP_KP"], self.params["TP_KI"], self.params["TP_KD"]
        self.velocity_gains = VelocityGains.from_params(self.params)

    def mission_start(self) -> Decision:
        decision = super().mission_start()
        if self.separated and self.profile is None:
            theta0 = thesis_pitch_rad(self.ekf.q, self.plane_heading_rad)
            self.profile = PitchProfile.from_params(theta0, self.params)
        return decision

    # --- tasks --------------------------------------------------------------------------------------------
    def task_predict(self) -> None:
        """No impact prediction: the velocity profile aims at the target directly."""

    def task_plan(self) -> None:
        """No landing plan: the braking curves are the plan."""

    def _profile_time_s(self) -> float:
        return self.t_s - self.separation_t_s if self.separation_t_s is not None else 0.0

    def task_sequence(self) -> None:
        nav, seq, p = self._nav, self.sequencer, self.params
        if nav is None:
            return
        t = self.t_s
        mode = seq.mode
        if self._autostarted():
            return
        profile = self.profile
        if mode == FlightMode.COAST:
            seq.enter(FlightMode.FLIP, t, "thesis pitch profile: ramp from separation")
        elif mode in (FlightMode.FLIP, FlightMode.AERO_DESCENT) and legs_due(nav, p):
            seq.enter(FlightMode.LANDING_BURN, t, f"final braking at {nav.feet_height_m():.0f} m")
        elif mode == FlightMode.FLIP and profile is not None and self._profile_time_s() >= profile.corners_s[2]:
            seq.enter(FlightMode.AERO_DESCENT, t, f"pitch profile holds {math.degrees(profile.final_rad):.0f} deg")
        else:
            self._sequence_touchdown(nav)

    def task_guide(self) -> None:
        nav, mode, profile = self._nav, self.sequencer.mode, self.profile
        if nav is None or profile is None or mode == FlightMode.STANDBY:
            self.out.guidance = None
            return
        self.setpoint_rad, _ = profile.at(self._profile_time_s())
        legs = self._legs_commanded or legs_due(nav, self.params)
        x_des = pitch_axis_ned(self.setpoint_rad, self.plane_heading_rad)
        self.out.guidance = GuidanceOutput(x_des, 0.0, 0, False, legs, False)

    def task_control_and_allocate(self) -> None:
        nav, out, profile = self._nav, self.out.guidance, self.profile
        mode = self.sequencer.mode
        if nav is None or out is None or profile is None or mode in (FlightMode.SAFED, FlightMode.ABORT):
            self.wrench_b = np.zeros(6)
            self._force_ned_n = np.zeros(3)
            return
        inertia = self.model.inertia_kg_m2(nav.mass_kg)
        moment = self._moment_b_n_m(nav, profile, inertia)
        moment = np.clip(moment, -self.moment_max_n_m, self.moment_max_n_m)
        self.observer.applied(moment)
        if self.mpc is not None:
            self.mpc.applied(moment)
        R = np.array(rotation_matrix(nav.q_wxyz))
        force_b = np.clip(R.T @ self._force_ned(nav), -self.force_max_n, self.force_max_n)
        self._force_ned_n = R @ force_b
        self.wrench_b = np.concatenate((force_b, moment))
        self.out.moment_cmd_n_m = (float(moment[0]), float(moment[1]), float(moment[2]))

    def _moment_b_n_m(self, nav: NavState, profile: PitchProfile, inertia: tuple[float, float, float]) -> np.ndarray:
        t = self._profile_time_s()
        setpoint, setpoint_rate = profile.at(t)
        x_des = pitch_axis_ned(setpoint, self.plane_heading_rad)
        omega = nav.omega_b_rad_s
        theta_b, angle = pointing_error_b(nav.q_wxyz, x_des)
        self.out.pointing_error_rad = angle
        disturbance = self.observer.update(omega, inertia, self.frame_dt_s)
        use_dob = self.params["TP_DOB"] >= 0.5
        known = disturbance if use_dob else np.zeros(3)
        error = wrap_pi(setpoint - thesis_pitch_rad(nav.q_wxyz, self.plane_heading_rad))
        pid = np.array(
            (
                -inertia[0] * ROLL_KD_PER_S * float(omega[0]),
                self.pid.update(error, setpoint_rate - float(omega[1]), self.frame_dt_s),
                inertia[2] * YAW_OMEGA_RAD_S * (YAW_OMEGA_RAD_S * float(theta_b[2]) - 2.0 * float(omega[2])),
            )
        )
        self.out.mpc_flying = False
        if self.mpc is None:
            return pid - known
        mpc_moment = self._mpc_solve(nav, profile, t, x_des, inertia, known)
        if mpc_moment is None:
            return pid - known  # the fallback: the PID flies this sample, counted by the MPC
        self.out.mpc_flying = True
        self.pid.reset()  # it takes over from zero, not from an integral of errors it did not fly
        return mpc_moment

    def _mpc_solve(
        self,
        nav: NavState,
        profile: PitchProfile,
        t_s: float,
        x_des: Vec3,
        inertia: tuple[float, float, float],
        disturbance: np.ndarray,
    ) -> np.ndarray | None:
        """Re-solved every MPC_TS_S and held in between (its QP assumes one call per sample); None: fall back."""
        mpc = self.mpc
        assert mpc is not None
        if self._cycles >= self._mpc_next_cycle or self._mpc_hold is None:
            ts = mpc.settings.sample_time_s
            self._mpc_next_cycle = self._cycles + max(1, round(ts / self.frame_dt_s))
            ahead = None
            if self.params["TP_PREVIEW"] >= 0.5:
                ahead = [
                    pitch_axis_ned(profile.at(t_s + k * ts)[0], self.plane_heading_rad)
                    for k in range(1, mpc.settings.horizon + 1)
                ]
            omega = nav.omega_b_rad_s
            limit = (float(self.moment_max_n_m[0]), float(self.moment_max_n_m[1]), float(self.moment_max_n_m[2]))
            result = mpc.update(
                nav.q_wxyz,
                (float(omega[0]), float(omega[1]), float(omega[2])),
                x_des,
                inertia,
                limit,
                None,
                (float(disturbance[0]), float(disturbance[1]), float(disturbance[2])),
                ahead,
            )
            self.mpc_solve_times_s.append(result.solve_time_s)
            self._mpc_hold = np.array(result.moment_b_n_m) if result.valid and not result.fallback else None
        return None if self._mpc_hold is None else self._mpc_hold.copy()

    def _force_ned(self, nav: NavState) -> np.ndarray:
        """m (a - g) less the air's force; the air's force is what the accelerometers felt beyond the command."""
        measured = nav.mass_kg * nav.specific_force_ned_m_s2 - self._force_ned_n
        if self._aero_ned_n is None:
            self._aero_ned_n = np.zeros(3)  # the first frame's force is not yet the command's
        else:
            alpha = self.frame_dt_s / (AERO_FILTER_TAU_S + self.frame_dt_s)
            self._aero_ned_n = self._aero_ned_n + alpha * (measured - self._aero_ned_n)
        g = self.model.gravity_m_s2(nav.alt_m)
        accel = velocity_accel_cmd_ned(
            nav.pos_ned_m - self.guidance.target_ned_m,
            nav.vel_ned_m_s,
            nav.feet_height_m(),
            vehicle_model.air_density_kg_m3(nav.alt_m),
            g,
            self.velocity_gains,
        )
        force: np.ndarray = nav.mass_kg * (accel - np.array((0.0, 0.0, g))) - self._aero_ned_n
        return force

    def task_command(self) -> None:
        out = self.out.guidance
        controls = [0.0] * N_CHANNELS
        controls[Channel.SEPARATION] = 1.0 if self.separated else 0.0
        self.released = self.separated
        self.engines, self.thrust_cmd_n = 0, 0.0
        if out is not None and self.sequencer.mode not in (FlightMode.SAFED, FlightMode.ABORT):
            scale = np.concatenate((self.force_max_n, self.moment_max_n_m))
            for channel, value in zip(WrenchChannel, self.wrench_b / scale, strict=True):
                controls[channel] = min(1.0, max(-1.0, float(value)))
        self._legs_commanded = self._legs_commanded or (out is not None and out.legs_deploy)
        controls[Channel.LEGS_DEPLOY] = 1.0 if self._legs_commanded else 0.0  # deployment latches
        self.controls = controls

    # --- derived ------------------------------------------------------------------------------------------
    def pitch_setpoint_deg(self) -> float:
        return math.degrees(self.setpoint_rad) if math.isfinite(self.setpoint_rad) else self.pitch_deg()


def build_flight_software(mission: Mission, params: ParamStore) -> FlightSoftware:
    """The flight software for the mission's actuator model."""
    if mission.vehicle.actuators == ThesisPitchSoftware.ACTUATORS:
        return ThesisPitchSoftware(mission, params)
    return FlightSoftware(mission, params)
