"""The flight software's cycle, as tasks the executive runs in data-flow order (see fsw/executive.py's table):
estimate, predict, sequence, guide, control, allocate, command. No sockets and no clocks here: sensor readings
come in, HIL actuator channels go out.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from booster.frames import Quat, Vec3, body_x_ned, quat_from_euler_rad, rotation_matrix, thesis_pitch_rad, tilt_rad
from booster.mission import Mission
from booster.protocol import N_CHANNELS, Channel, FlightMode
from fsw.allocation import (
    GIMBAL,
    N_U,
    Effectiveness,
    EffectivenessCache,
    FlightCondition,
    PinvAllocator,
    QpAllocator,
)
from fsw.attitude_mpc import AttitudeMpc, MpcOutput, MpcSettings, attitude_ahead
from fsw.control import AttitudeController, AttitudeGains, DisturbanceObserver, attitude_gains
from fsw.estimator import AltitudeReading, Ekf, GpsReading, ImuReading
from fsw.guidance import Guidance, GuidanceOutput, NavState, Sliced, along_track
from fsw.params import ParamStore
from fsw.sequencer import (
    MAV_RESULT_ACCEPTED,
    Decision,
    Sequencer,
    aero_descent_direct,
    climbing_away,
    entry_burn_done,
    entry_burn_due,
    landing_burn_due,
    legs_due,
    separation_clear,
    stopped_above_deck,
    tilt_abort_due,
    touched_down,
)
from fsw.vehicle_model import VehicleModel, air_density_kg_m3, speed_of_sound_m_s

LANDING_RESERVE_KG = 6000.0  # propellant the entry burn must leave for the landing burn
LANDED_TO_SAFED_S = 2.0
PREDICT_PERIOD_S = 0.5  # a new impact prediction this often (each takes about 20 frames, a slice a frame)
# The MPC does not fly the cold-gas flip, nor any frame with less authority than MPC_MIN_AUTH: with a few
# 1e-3 rad/s^2, saturated for many seconds, it overshoots and drifts where the PID's rate shaping does not
# (the flip in tests; after the entry burn, above 50 km, it lost 4 of 16 f9 flights before this limit).
PID_ONLY_MODES = frozenset({FlightMode.COAST, FlightMode.FLIP})
_ENGINES, _THROTTLE = int(Channel.ENGINES), int(Channel.THROTTLE)  # plain ints: an IntEnum compares slowly
# The wire channel of each allocator variable, in fsw.allocation's order: gimbal, fins, cold gas.
_ALLOCATED_CHANNELS = tuple(
    int(c)
    for c in (
        Channel.GIMBAL_PITCH,
        Channel.GIMBAL_YAW,
        Channel.FIN_1,
        Channel.FIN_2,
        Channel.FIN_3,
        Channel.FIN_4,
        Channel.COLD_GAS_1_Z,
        Channel.COLD_GAS_1_Y,
        Channel.COLD_GAS_2_Z,
        Channel.COLD_GAS_2_Y,
    )
)
assert len(_ALLOCATED_CHANNELS) == N_U
GEOPOTENTIAL_R_M = 6_356_766.0  # US76's radius for the geopotential altitude a barometer reports
BARO_MAX_ALT_M = 20_000.0  # the ISA inversion a barometer uses is meaningful below this


@dataclass(slots=True)
class CycleOutputs:
    """What one cycle decided, kept for telemetry and logging."""

    guidance: GuidanceOutput | None = None
    moment_cmd_n_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    unallocated_n_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    pointing_error_rad: float = math.pi
    dynamic_pressure_pa: float = 0.0
    mach: float = 0.0
    alloc_solve_s: float = 0.0
    alloc_ok: bool = True
    mpc_flying: bool = False  # the MPC's moment went to the allocator this frame (else the PID's)


@dataclass(frozen=True, slots=True)
class _MpcNext:
    """What the attitude MPC's next sample, due next frame, is solved from after this frame's answer."""

    inertia_kg_m2: tuple[float, float, float]
    reach_b_n_m: np.ndarray
    effectiveness: Effectiveness
    disturbance_b_n_m: np.ndarray


@dataclass(frozen=True, slots=True)
class _MpcAhead:
    """A sample solved ahead (`task_control_ahead`), for the frame `cycle` by the MPC `mpc`."""

    cycle: int
    mpc: AttitudeMpc
    result: MpcOutput


class FlightSoftware:
    ACTUATORS = "full"  # the actuator model this class flies (fsw.thesis_pitch: ideal_wrench)
    # Guidance for the next cycle, after the answer (`task_guide_ahead`), except in a cycle whose mode is new.
    GUIDE_AHEAD = True

    def __init__(self, mission: Mission, params: ParamStore) -> None:
        if mission.vehicle.actuators != self.ACTUATORS:
            raise ValueError(
                f"{mission.name}: {type(self).__name__} flies the {self.ACTUATORS} actuator model, not "
                f"{mission.vehicle.actuators} (fsw.thesis_pitch.build_flight_software picks the right one)"
            )
        self.mission = mission
        self.params = params
        self.frame_dt_s = 1.0 / mission.fsw.rate_hz
        if mission.fsw.controller == "mpc":
            params.set("ATT_CTRL", 1.0)
        self._mpc_settings_used: MpcSettings | None = None
        self.mpc: AttitudeMpc | None = None
        self._mpc_moment: np.ndarray = np.zeros(3)
        self._mpc_due_frame = 0
        self._mpc_next: _MpcNext | None = None
        self._achieved_n_m: np.ndarray | None = None  # the moment allocated last frame
        self._mpc_ahead: _MpcAhead | None = None
        self._predict_job: Sliced[None] | None = None
        self._predict_due_frame = 0
        self._guided_mode: FlightMode | None = None  # the mode the guidance output was made in
        self._guided_now = False  # this cycle's guidance already ran before the control
        self.mpc_solve_times_s: list[float] = []
        self.mpc_samples = 0  # the MPC's samples flown or fallen back from (a solve ahead not used: none)
        self.mpc_samples_ahead = 0  # of them, solved in the frame before (task_control_ahead)
        self._mpc_ok = False
        self.model = VehicleModel(mission)
        self.ekf = Ekf(mission.sensors, self.model, self.frame_dt_s)
        self.sequencer = Sequencer()
        self.guidance = Guidance(self.model, params)
        self.attitude = AttitudeController(self._gains())
        self.observer = DisturbanceObserver(params["ATT_DOB_TAU_S"])
        self.qp = QpAllocator(params["ALLOC_W_EFFORT"], params["ALLOC_W_RATE"], params["ALLOC_W_GIMBAL"])
        self.pinv = PinvAllocator()
        self._effectiveness = EffectivenessCache(self.model)
        init = mission.initial_state
        roll, pitch, yaw = (math.radians(a) for a in init.euler_deg)
        self._handover_q = quat_from_euler_rad(roll, pitch, yaw)  # the upper stage's attitude at handover
        self.mass_kg = init.mass_kg  # the nominal handover mass; dispersions are the plant's secret
        self.t_s = 0.0
        self.u = np.zeros(N_U)
        self.engines = 0
        self.thrust_cmd_n = 0.0
        self.separated = False  # separation commanded
        self.released = False  # the command has gone out: the plant integrates from the next frame on
        self.separation_t_s: float | None = None
        self.plant_touchdown = False
        self.out = CycleOutputs()
        self._imu: ImuReading | None = None
        self._gps: list[GpsReading] = []
        self._handover_fixes = 0  # GPS fixes averaged while attached
        self._handover_pos_m = np.zeros(3)
        self._handover_vel_m_s = np.zeros(3)
        self._handover_gyro_samples = 0  # IMU samples averaged while attached
        self._handover_gyro_rad_s = np.zeros(3)
        self._handover_rate_rad_s = np.radians(mission.initial_state.omega_b_deg_s)  # the upper stage's rate
        self._alts: list[tuple[str, AltitudeReading]] = []
        self._last_radar_t_s = -math.inf
        self._nav: NavState | None = None
        self._cycles = 0
        self._engine_on_since_s: float | None = None
        self.plane_heading_rad = 0.0
        self._fins_commanded = False
        self._legs_commanded = False
        self.controls: list[float] = [0.0] * N_CHANNELS
        self._update_mpc()

    def _gains(self) -> AttitudeGains:
        return attitude_gains(self.params)

    def _mpc_settings(self) -> MpcSettings:
        p = self.params
        frames = max(1, round(p["MPC_TS_S"] / self.frame_dt_s))
        horizon = int(p["MPC_N"])
        return MpcSettings(
            sample_time_s=frames * self.frame_dt_s,
            horizon=horizon,
            control_horizon=min(int(p["MPC_NC"]), horizon),
            w_att=p["MPC_W_ATT"],
            w_rate=p["MPC_W_RATE"],
            w_accel=p["MPC_W_ACC"],
            w_jerk=p["MPC_W_JERK"],
            max_iter=int(p["MPC_MAX_ITER"]),
        )

    def _update_mpc(self) -> None:
        """Build the MPC when it is chosen or its settings change (a new QP structure); drop it for PID."""
        if self.params["ATT_CTRL"] < 0.5:
            self.mpc, self._mpc_settings_used = None, None
            return
        settings = self._mpc_settings()
        if settings != self._mpc_settings_used:
            self.mpc, self._mpc_settings_used = AttitudeMpc(settings), settings
            self._mpc_due_frame = self._cycles

    def params_changed(self) -> None:
        self._update_mpc()
        self.attitude.gains = self._gains()
        self.observer.tau_s = self.params["ATT_DOB_TAU_S"]
        self.qp.w_effort = self.params["ALLOC_W_EFFORT"]
        self.qp.w_rate = self.params["ALLOC_W_RATE"]
        self.qp.w_gimbal = self.params["ALLOC_W_GIMBAL"]
        self.guidance.params_changed()

    # --- inputs -------------------------------------------------------------------------------------------
    def on_imu(self, imu: ImuReading, pressure_alt_m: float | None) -> None:
        self._imu = imu
        if pressure_alt_m is not None and math.isfinite(pressure_alt_m) and 0.0 < pressure_alt_m < BARO_MAX_ALT_M:
            geometric = GEOPOTENTIAL_R_M * pressure_alt_m / (GEOPOTENTIAL_R_M - pressure_alt_m)
            self._alts.append(("baro", AltitudeReading(imu.t_s, geometric, 5.0)))

    def on_gps(self, gps: GpsReading) -> None:
        self._gps.append(gps)

    def on_radar(self, t_s: float, range_m: float, noise_m: float) -> None:
        tilt = self._tilt_rad(t_s)
        if tilt is not None and math.isfinite(range_m):
            self._alts.append(("radar", AltitudeReading(t_s, range_m * math.cos(tilt), max(noise_m, 0.05))))
            self._last_radar_t_s = t_s

    def _tilt_rad(self, t_s: float) -> float | None:
        """The body axis's angle from the vertical at `t_s` (a sensor's time of validity)."""
        if not self.ekf.initialised:
            return None
        bd = body_x_ned(self.ekf.attitude_at(t_s))[2]
        return math.acos(max(-1.0, min(1.0, -bd)))

    @property
    def nav_ready(self) -> bool:
        """An estimate to fly on: initialised, and before separation the handover's mean of fixes settled to
        EKF_READY_POS_M (one GPS fix left metres of error at separation)."""
        if not self.ekf.initialised:
            return False
        if self.released:
            return True
        sigma_m = float(np.sqrt(np.max(np.diag(self.ekf.P)[:3])))
        return sigma_m <= self.params["EKF_READY_POS_M"]

    @property
    def nav(self) -> NavState | None:
        return self._nav

    # --- commands -----------------------------------------------------------------------------------------
    def arm(self, arm: bool, force: bool) -> Decision:
        return self.sequencer.arm(arm, force, self.nav_ready)

    def mission_start(self) -> Decision:
        decision = self.sequencer.mission_start(self.t_s)
        if decision.result == MAV_RESULT_ACCEPTED:
            self.separated = True
            self.separation_t_s = self.t_s
        return decision

    def request_mode(self, mode: FlightMode) -> Decision:
        return self.sequencer.request_mode(mode, self.t_s)

    def safe(self) -> Decision:
        return self.sequencer.safe(self.t_s)

    # --- tasks --------------------------------------------------------------------------------------------
    def task_estimate(self) -> None:
        imu = self._imu
        gps, self._gps = self._gps, []
        alts, self._alts = self._alts, []
        if imu is None:
            return
        self.t_s = imu.t_s
        if not self.released:
            # Attached to the second stage, which holds the stage at the handover state: nothing to propagate,
            # and every fix measures the same state, so their mean is the handover (its sigma falls as 1/sqrt(n);
            # the first fix alone left metres of error at separation).
            # The gyros measure the upper stage's known rate too: their mean less it is their bias (a transfer
            # alignment), which no sensor can tell in free fall about the magnetic field's own axis.
            if all(math.isfinite(w) for w in imu.gyro_b_rad_s):
                self._handover_gyro_samples += 1
                share = 1.0 / self._handover_gyro_samples
                self._handover_gyro_rad_s += share * (np.array(imu.gyro_b_rad_s) - self._handover_gyro_rad_s)
            for fix in gps:
                if not (np.all(np.isfinite(fix.pos_ned_m)) and np.all(np.isfinite(fix.vel_ned_m_s))):
                    self.ekf.stats.bad_frames += 1  # rejected and flagged, as the estimator's own updates do
                    continue
                self._handover_fixes += 1
                share = 1.0 / self._handover_fixes
                self._handover_pos_m += share * (fix.pos_ned_m - self._handover_pos_m)
                self._handover_vel_m_s += share * (fix.vel_ned_m_s - self._handover_vel_m_s)
            if gps and self._handover_fixes:
                fix, root_n = gps[-1], math.sqrt(self._handover_fixes)
                pos, vel = self._handover_pos_m, self._handover_vel_m_s
                self.ekf.initialise(
                    imu.t_s,
                    (float(pos[0]), float(pos[1]), float(pos[2])),
                    (float(vel[0]), float(vel[1]), float(vel[2])),
                    self._handover_q,
                    (fix.sigma_h_m / root_n, fix.sigma_h_m / root_n, fix.sigma_v_m / root_n),
                    fix.sigma_vel_m_s / root_n,
                    math.radians(self.params["EKF_HO_ATT_DEG"]),
                    *self._gyro_calibration(),
                )
                vn, ve = self._handover_vel_m_s[0], self._handover_vel_m_s[1]
                self.plane_heading_rad = math.atan2(ve, vn) if math.hypot(vn, ve) > 1.0 else 0.0
        elif self.ekf.initialised:
            self.ekf.propagate(imu, self.frame_dt_s)
            for fix in gps:
                self.ekf.update_gps(fix)
            for kind, reading in alts:
                if kind == "baro":
                    self.ekf.update_baro(reading)
                else:
                    self.ekf.update_radar(reading)
            if self._cycles % 10 == 0:
                self.ekf.update_mag(imu.mag_b_gauss)
        self._integrate_mass()
        if self.ekf.initialised:
            self._nav = NavState(
                t_s=self.t_s,
                pos_ned_m=self.ekf.p.copy(),
                vel_ned_m_s=self.ekf.v.copy(),
                q_wxyz=self.ekf.q,
                omega_b_rad_s=self.ekf.omega_b.copy(),
                mass_kg=self.mass_kg,
                x_cm_m=self.model.x_cm_m(self.mass_kg),
                specific_force_ned_m_s2=np.array(rotation_matrix(self.ekf.q)) @ self.ekf.specific_force_b,
            )
        self._cycles += 1

    def _gyro_calibration(self) -> tuple[Vec3, float | None]:
        """The gyro bias from the attached samples and its sigma (the white noise over their number); none
        without samples."""
        n = self._handover_gyro_samples
        if n == 0:
            return (0.0, 0.0, 0.0), None
        bias = self._handover_gyro_rad_s - self._handover_rate_rad_s
        sigma = max(self.mission.sensors.imu.gyro_noise_rad_s, 1e-7) / math.sqrt(n)
        return (float(bias[0]), float(bias[1]), float(bias[2])), sigma

    def _integrate_mass(self) -> None:
        """Mass from the commanded thrust once the engines should be burning (ignition delay modelled)."""
        if self.engines == 0:
            self._engine_on_since_s = None
            return
        if self._engine_on_since_s is None:
            self._engine_on_since_s = self.t_s
        if self.t_s - self._engine_on_since_s >= self.model.ignition_delay_s:
            self.mass_kg = max(
                self.model.dry_mass_kg, self.mass_kg - self.thrust_cmd_n * self.model.mdot_per_n * self.frame_dt_s
            )

    def task_predict(self) -> None:
        """In the entry burn and the aero descent, a new prediction every PREDICT_PERIOD_S, each advanced a slice
        a frame (a whole one is a few milliseconds; its slices are under one)."""
        nav = self._nav
        mode = self.sequencer.mode
        if nav is None or mode not in (FlightMode.ENTRY_BURN, FlightMode.AERO_DESCENT):
            self._predict_job = None
            return
        if self._predict_job is None and self._cycles >= self._predict_due_frame:
            self._predict_job = self.guidance.impact_job(nav, fins_out=True, steer=mode == FlightMode.AERO_DESCENT)
            self._predict_due_frame = self._cycles + max(1, round(PREDICT_PERIOD_S / self.frame_dt_s))
        if self._predict_job is not None:
            try:
                next(self._predict_job)
            except StopIteration:
                self._predict_job = None

    def task_plan(self) -> None:
        nav = self._nav
        if nav is not None and self.sequencer.mode == FlightMode.LANDING_BURN:
            on = self._engine_on_since_s
            unlit = self.model.ignition_delay_s - (self.t_s - on) if on is not None else self.model.ignition_delay_s
            self.guidance.plan_landing(nav, max(unlit, 0.0))

    def _autostarted(self) -> bool:
        """Unattended runs (tests, Monte Carlo): arm and start at SEQ_AUTOSTART_S once navigation is ready, the
        same start frame whatever the wall clock does. True in the frame it did."""
        autostart = self.params["SEQ_AUTOSTART_S"]
        if self.sequencer.mode == FlightMode.STANDBY and 0.0 < autostart <= self.t_s and self.nav_ready:
            self.arm(True, False)
            self.mission_start()
            return True
        return False

    def task_sequence(self) -> None:
        nav, seq, p = self._nav, self.sequencer, self.params
        if nav is None:
            return
        t = self.t_s
        mode = seq.mode
        if self._autostarted():
            return
        if mode == FlightMode.COAST and separation_clear(seq.time_in_mode(t), p):
            seq.enter(FlightMode.FLIP, t, "clear of the second stage")
        elif mode == FlightMode.FLIP and aero_descent_direct(nav, self.out.pointing_error_rad, p):
            seq.enter(FlightMode.AERO_DESCENT, t, f"no entry burn needed at {nav.speed_m_s:.0f} m/s")
            self.guidance.reset_steering()
        elif mode == FlightMode.FLIP and entry_burn_due(nav, self.out.pointing_error_rad, p):
            seq.enter(FlightMode.ENTRY_BURN, t, f"entry burn at {nav.alt_m / 1000:.1f} km")
        elif mode == FlightMode.ENTRY_BURN and seq.time_in_mode(t) > self.model.ignition_delay_s + 1.0:
            error = self.guidance.impact_error_m()
            along = along_track(self.plane_heading_rad, error)
            propellant = self.mass_kg - self.model.dry_mass_kg
            if entry_burn_done(nav, along, propellant, LANDING_RESERVE_KG, p):
                seq.enter(FlightMode.AERO_DESCENT, t, f"entry burn cut-off at {nav.speed_m_s:.0f} m/s")
                self.guidance.reset_steering()
        elif mode == FlightMode.AERO_DESCENT and landing_burn_due(self.guidance.ignition_due(nav), nav, p):
            seq.enter(FlightMode.LANDING_BURN, t, f"landing burn at {nav.feet_height_m():.0f} m")
        else:
            self._sequence_touchdown(nav)

    def can_hover(self, nav: NavState) -> bool:
        """Whether one engine at its throttle floor pushes no harder than the stage weighs: if it pushes harder,
        the stage cannot stop and stay stopped, only stop and climb."""
        return self.model.floor_thrust_n <= nav.mass_kg * self.model.gravity_m_s2(nav.alt_m)

    def _sequence_touchdown(self, nav: NavState) -> None:
        """The end of every flight, whatever flew it: touchdown from the landing burn (or a drop from just above
        the deck, or an abort when it climbs away or tilts past the limit), safed after it."""
        seq, t = self.sequencer, self.t_s
        burning = seq.mode == FlightMode.LANDING_BURN
        # The drop and the climb's cut are for a stage that cannot hover: one that can stops and sinks to the
        # deck (the thesis set-up's ideal forces settle at 0.05 m/s; dropped from 0.42 m, it hit at 2.9 m/s).
        floored = burning and not self.can_hover(nav)
        if burning and touched_down(nav, self.params, self.plant_touchdown):
            seq.enter(FlightMode.LANDED, t, "touchdown")
        elif floored and stopped_above_deck(nav, self.params):
            h, vz = nav.feet_height_m(), float(nav.vel_ned_m_s[2])
            seq.enter(FlightMode.LANDED, t, f"stopped {h:.2f} m above the deck ({vz:+.2f} m/s): engine cut, dropped")
        elif floored and climbing_away(nav, self.params):
            h, vz = nav.feet_height_m(), float(nav.vel_ned_m_s[2])
            seq.enter(FlightMode.ABORT, t, f"climbing away {h:.1f} m above the deck ({-vz:.1f} m/s up): engine cut")
        elif burning and tilt_abort_due(nav, self.params):
            seq.enter(FlightMode.ABORT, t, f"tilt {math.degrees(tilt_rad(nav.q_wxyz)):.0f} deg in the landing burn")
        elif seq.mode == FlightMode.LANDED and seq.time_in_mode(t) >= LANDED_TO_SAFED_S:
            seq.armed = False
            seq.enter(FlightMode.SAFED, t, "safed after touchdown")

    def task_guide_now(self) -> None:
        """The guidance before the control, where it must be: in a cycle whose mode is not the one the last
        output was made in (an ignition, an engine cut, an abort go out in the frame they are decided), and
        always for a set-up that does not guide ahead. Otherwise the last cycle's `task_guide_ahead` made it."""
        self._guided_now = not self.GUIDE_AHEAD or self._guided_mode != self.sequencer.mode
        if self._guided_now:
            self.task_guide()

    def task_guide_ahead(self) -> None:
        """The guidance after the answer, from this cycle's estimate, for the next cycle's control: an outer
        loop a frame behind its inner one, as a slower rate group's output is. It ran 60-150 us a cycle on the
        lockstep's critical path, the plant waiting; here the plant's step hides it. Once a cycle: not again
        after `task_guide_now` ran it."""
        if not self._guided_now:
            self.task_guide()
        self._guided_now = False

    def task_guide(self) -> None:
        nav, mode = self._nav, self.sequencer.mode
        self._guided_mode = mode
        if nav is None or mode == FlightMode.STANDBY:
            self.out.guidance = None
            return
        g = self.guidance
        if mode in (FlightMode.COAST, FlightMode.FLIP):
            out = g.coast(nav)
            if mode == FlightMode.COAST:
                # No cold gas until clear of the second stage; fins already out may steer.
                out = GuidanceOutput(out.x_des_ned, 0.0, 0, self._fins_out(), False, False)
        elif mode == FlightMode.ENTRY_BURN:
            out = g.entry_burn(nav)
        elif mode == FlightMode.AERO_DESCENT:
            out = g.aero_descent(nav, self.frame_dt_s)
        elif mode == FlightMode.LANDING_BURN:
            thrust = self._thrust_lit_n()
            out = g.landing_burn(nav, legs_due(nav, self.params), self.frame_dt_s, thrust, self._thrust_dir_ned(nav))
        else:
            out = g.safe(nav)  # LANDED, SAFED, ABORT: engines cut, surfaces neutral
        self.out.guidance = out

    def _fins_out(self) -> bool:
        return self._fins_commanded or self.mission.initial_state.fins_deployed

    def _flight_condition(self, nav: NavState, out: GuidanceOutput) -> FlightCondition:
        r00, r10, r20 = body_x_ned(nav.q_wxyz)  # R's first column
        # The air's speed, the wind estimate taken out: near the deck it is the wind, not the descent, that
        # blows past the fins and sets which way they work.
        wind_ne = self.guidance.wind.wind_ne_m_s
        vel = nav.vel_ned_m_s
        air_n, air_e, air_d = float(vel[0]) - float(wind_ne[0]), float(vel[1]) - float(wind_ne[1]), float(vel[2])
        u_body = r00 * air_n + r10 * air_e + r20 * air_d  # along the body axis
        rho = air_density_kg_m3(nav.alt_m)
        speed = math.sqrt(air_n * air_n + air_e * air_e + air_d * air_d)
        qbar = 0.5 * rho * speed * speed
        self.out.dynamic_pressure_pa = qbar
        self.out.mach = speed / speed_of_sound_m_s(nav.alt_m)
        return FlightCondition(
            thrust_n=self._thrust_lit_n(),
            dynamic_pressure_pa=qbar,
            mach=self.out.mach,
            flow_sign=1.0 if u_body >= 0.0 else -1.0,
            axial_airspeed_m_s=abs(u_body),
            x_cm_m=nav.x_cm_m,
            fins_deployed=self._fins_out(),
            cold_gas=out.cold_gas,
        )

    def _thrust_dir_ned(self, nav: NavState) -> np.ndarray:
        """The thrust's direction as commanded: the body axis turned by the gimbal (the plant's eq. 19)."""
        pitch = float(self.u[GIMBAL][0]) * self.model.gimbal_max_rad
        yaw = float(self.u[GIMBAL][1]) * self.model.gimbal_max_rad
        body = np.array((math.cos(pitch) * math.cos(yaw), -math.cos(pitch) * math.sin(yaw), math.sin(pitch)))
        return np.array(rotation_matrix(nav.q_wxyz)) @ body

    def _thrust_lit_n(self) -> float:
        """The thrust the FSW believes is acting: the command, once the ignition delay has passed."""
        on = self._engine_on_since_s
        lit = on is not None and self.t_s - on >= self.model.ignition_delay_s
        return self.thrust_cmd_n if lit else 0.0

    def task_control_and_allocate(self) -> None:
        nav, out = self._nav, self.out.guidance
        if nav is None or out is None or self.sequencer.mode in (FlightMode.SAFED, FlightMode.STANDBY):
            self.u = np.zeros(N_U)
            return
        fc = self._flight_condition(nav, out)
        eff, reach = self._effectiveness(fc)
        inertia = self.model.inertia_kg_m2(nav.mass_kg)
        authority = (float(reach[0]) / inertia[0], float(reach[1]) / inertia[1], float(reach[2]) / inertia[2])
        # The PID runs every frame even when the MPC flies: it is the fallback.
        att = self.attitude.update(nav.q_wxyz, nav.omega_b_rad_s, out.x_des_ned, inertia, authority, self.frame_dt_s)
        if att.valid:
            self.out.pointing_error_rad = att.pointing_error_rad
        # The airflow's own moment (weathervane stiffness, wind, model error) as the disturbance observer sees
        # it, cancelled; the FSW cannot model the air it does not measure.
        disturbance = self.observer.update(nav.omega_b_rad_s, inertia, self.frame_dt_s)
        wanted = np.array(att.moment_b_n_m) - disturbance
        self.out.mpc_flying = False
        mpc_usable = (
            self.mpc is not None
            and self.sequencer.mode not in PID_ONLY_MODES
            and min(authority[1], authority[2]) >= self.params["MPC_MIN_AUTH"]
        )
        if self.mpc is not None and not mpc_usable and self._mpc_ok:
            self.mpc.reset()  # its warm start and last moment are stale when it resumes
            self._mpc_ok = False
            self._mpc_due_frame = self._cycles
            self._mpc_ahead = None
        if mpc_usable:
            mpc_moment = self._mpc_step(nav, out, inertia, reach, eff, disturbance)
            if mpc_moment is not None:
                wanted = mpc_moment  # the MPC's plan already counts the disturbance in its dynamics
                self.out.mpc_flying = True
                # The PID's integral would wind up on errors it does not fly; it takes over from zero.
                self.attitude.reset()
        allocator = self.pinv if self.params["ALLOC_PINV"] >= 0.5 else self.qp
        result = allocator.allocate(wanted, eff, self.u, self.frame_dt_s)
        self.observer.applied(result.achieved_n_m)
        # The MPC's next increment starts from the moment applied last: handed to it before each solve only
        # (every frame, even while the PID flies, it cost 4 us a frame for a value overwritten unread).
        self._achieved_n_m = result.achieved_n_m
        self._mpc_next = None
        next_due = mpc_usable and self._mpc_due_frame == self._cycles + 1  # mpc_usable: there is an MPC
        if next_due and self.GUIDE_AHEAD and self.params["MPC_AHEAD"] >= 0.5:
            self._mpc_next = _MpcNext(inertia, reach, eff, disturbance)
        self.u = result.u
        # The controller's own moment, as before the MPC: the PID's before the disturbance is cancelled.
        flown = wanted if self.out.mpc_flying else np.array(att.moment_b_n_m)
        self.out.moment_cmd_n_m = (float(flown[0]), float(flown[1]), float(flown[2]))
        self.out.unallocated_n_m = (
            float(result.unallocated_n_m[0]),
            float(result.unallocated_n_m[1]),
            float(result.unallocated_n_m[2]),
        )
        self.out.alloc_solve_s = result.solve_time_s
        self.out.alloc_ok = result.ok

    def _mpc_step(
        self,
        nav: NavState,
        out: GuidanceOutput,
        inertia: tuple[float, float, float],
        reach: np.ndarray,
        eff: Effectiveness,
        disturbance: np.ndarray,
    ) -> np.ndarray | None:
        """The MPC's moment, re-solved every MPC_TS_S and held between (its QP assumes one call per sample);
        None when it falls back (solver failure, bad input), so the PID flies that sample, flagged. Its
        limits are the allocator's: the summed reach of every actuator and how fast that reach can swing
        (the actuators' rate limits; without them it asked the fins for bang-bang they cannot follow)."""
        mpc = self.mpc
        assert mpc is not None
        if self._cycles >= self._mpc_due_frame:
            frames = max(1, round(mpc.settings.sample_time_s / self.frame_dt_s))
            self._mpc_due_frame = self._cycles + frames
            ahead, self._mpc_ahead = self._mpc_ahead, None
            # Solved ahead for this frame, from the guidance it flies (a new mode guides afresh: solve again).
            self.mpc_samples += 1
            if ahead is not None and ahead.cycle == self._cycles and ahead.mpc is mpc and not self._guided_now:
                result = ahead.result
                self.mpc_samples_ahead += 1
            else:
                omega = (float(nav.omega_b_rad_s[0]), float(nav.omega_b_rad_s[1]), float(nav.omega_b_rad_s[2]))
                result = self._solve_mpc_sample(mpc, nav.q_wxyz, omega, out.x_des_ned, inertia, reach, eff, disturbance)
            self._mpc_ok = result.valid and not result.fallback
            if self._mpc_ok:
                self._mpc_moment = np.array(result.moment_b_n_m)
        return self._mpc_moment.copy() if self._mpc_ok else None

    def _solve_mpc_sample(
        self,
        mpc: AttitudeMpc,
        q: Quat,
        omega_b_rad_s: Vec3,
        x_des_ned: Vec3,
        inertia: tuple[float, float, float],
        reach: np.ndarray,
        eff: Effectiveness,
        disturbance: np.ndarray,
    ) -> MpcOutput:
        """One MPC solve from the moment allocated last (its increment starts there), with the allocator's limits."""
        if self._achieved_n_m is not None:
            mpc.applied(self._achieved_n_m)
        limit, rate = self._mpc_limits(reach, eff)
        d = (float(disturbance[0]), float(disturbance[1]), float(disturbance[2]))
        result = mpc.update(q, omega_b_rad_s, x_des_ned, inertia, limit, rate, d)
        self.mpc_solve_times_s.append(result.solve_time_s)
        return result

    def _mpc_limits(self, reach: np.ndarray, eff: Effectiveness) -> tuple[Vec3, Vec3]:
        """The MPC's moment limit and moment-rate limit (body, N m and N m/s), from the allocator's reach."""
        # MPC_AUTH_SHARE can plan on less than the summed best cases; the default is all of it: 0.35 (the
        # PID's stop margin) saturated it in the landing burn, and the rate limit was what mattered.
        share = self.params["MPC_AUTH_SHARE"]
        reach_rate = np.abs(eff.B) @ eff.rate_per_s  # on the sample's frames only, not on the held ones
        return (
            (float(reach[0]) * share, float(reach[1]) * share, float(reach[2]) * share),
            (float(reach_rate[0]), float(reach_rate[1]), float(reach_rate[2])),
        )

    def task_control_ahead(self) -> None:
        """The attitude MPC's next sample, solved after the answer while the plant steps (as the guidance is,
        `task_guide_ahead`), when the next frame is one. It plans from this frame's estimate carried one frame
        ahead under the moment just allocated and the disturbance observed (`attitude_ahead`): where the stage
        will be when the moment applies. In the control phase a solve cost 90 us of the lockstep's critical
        path every sample. The next frame solves for itself when this did not run for it (the first sample, a
        new mode, new settings)."""
        ahead, self._mpc_next = self._mpc_next, None
        mpc, nav, out = self.mpc, self._nav, self.out.guidance
        if ahead is None or mpc is None or nav is None or out is None:
            return
        applied = self._achieved_n_m  # this frame's: set with _mpc_next
        assert applied is not None
        d = ahead.disturbance_b_n_m
        q, omega = attitude_ahead(
            nav.q_wxyz,
            (float(nav.omega_b_rad_s[0]), float(nav.omega_b_rad_s[1]), float(nav.omega_b_rad_s[2])),
            (float(applied[0] + d[0]), float(applied[1] + d[1]), float(applied[2] + d[2])),
            ahead.inertia_kg_m2,
            self.frame_dt_s,
        )
        result = self._solve_mpc_sample(
            mpc, q, omega, out.x_des_ned, ahead.inertia_kg_m2, ahead.reach_b_n_m, ahead.effectiveness, d
        )
        self._mpc_ahead = _MpcAhead(self._cycles + 1, mpc, result)

    def task_command(self) -> None:
        out = self.out.guidance
        controls = [0.0] * N_CHANNELS
        controls[Channel.SEPARATION] = 1.0 if self.separated else 0.0
        # This answer applies to the coming frame interval: the stage moves from now on, and so does the estimate.
        self.released = self.separated
        if out is None or self.sequencer.mode == FlightMode.SAFED:
            self.engines, self.thrust_cmd_n = 0, 0.0
            if out is not None:
                controls[Channel.FINS_DEPLOY] = 1.0
                controls[Channel.LEGS_DEPLOY] = 1.0 if out.legs_deploy else 0.0
            self.controls = controls
            return
        self.engines = out.engines
        full = out.engines * self.model.thrust_per_engine_n
        throttle = min(1.0, max(0.0, out.thrust_n / full)) if full > 0.0 else 0.0
        self.thrust_cmd_n = max(throttle, self.model.min_throttle) * full if full > 0.0 else 0.0
        controls[_THROTTLE] = throttle
        controls[_ENGINES] = float(out.engines)
        for channel, value in zip(_ALLOCATED_CHANNELS, self.u.tolist(), strict=True):
            controls[channel] = value
        self._fins_commanded = self._fins_commanded or out.fins_deploy
        self._legs_commanded = self._legs_commanded or out.legs_deploy
        controls[Channel.FINS_DEPLOY] = 1.0 if self._fins_out() else 0.0
        controls[Channel.LEGS_DEPLOY] = 1.0 if self._legs_commanded else 0.0  # deployment latches
        # Never send what the plant would refuse: the limits are the wire's (booster.protocol).
        clipped = [min(1.0, max(-1.0, c)) for c in controls]
        clipped[_ENGINES] = controls[_ENGINES]  # a count, not a normalised value
        clipped[_THROTTLE] = min(1.0, max(0.0, clipped[_THROTTLE]))
        self.controls = clipped

    # --- derived ------------------------------------------------------------------------------------------
    def pitch_deg(self) -> float:
        return math.degrees(thesis_pitch_rad(self.ekf.q, self.plane_heading_rad)) if self.ekf.initialised else 0.0

    def pitch_setpoint_deg(self) -> float:
        out = self.out.guidance
        if out is None:
            return self.pitch_deg()
        x = out.x_des_ned
        along = x[0] * math.cos(self.plane_heading_rad) + x[1] * math.sin(self.plane_heading_rad)
        return math.degrees(math.atan2(-x[2], along))
