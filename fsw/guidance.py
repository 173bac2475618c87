"""Guidance: what the stage should do in each mode, from the estimated state.

- Flip and coast: the stage axis retrograde (engines leading), by cold gas above the atmosphere.
- Entry burn: retrograde thrust on the entry engines until the drag-aware impact prediction reaches the target.
- Aero descent: engines-first, with an angle of attack that brings the predicted state at the landing burn's
  ignition over the target with no sideways speed (a predictor-corrector on three drag-aware coasts). The
  normal force opposes the body's crossflow, so tilting the nose towards -e pushes the stage towards e.
- Landing burn: ignition when the stopping distance at the reference deceleration (with margin and the
  ignition delay) reaches the height of the feet; then a speed-against-height profile v(h)^2 = v_td^2 + 2 a h
  that a stage which cannot hover can follow (its deceleration stays between the throttle floor and full
  thrust). Horizontally, the lean of the thrust follows a plan re-solved by OSQP over the time left
  (fsw/landing_planner.py); a position and velocity feedback law stands in when there is no plan.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Generator
from dataclasses import dataclass, field
from typing import TypeVar

import numpy as np

from booster.frames import Vec3, rotation_matrix
from fsw.burn_guidance import BurnGuidance, lean_now_m_s2
from fsw.landing_planner import (
    PLAN_MIN_TIME_TO_GO_S,
    DescentNodes,
    DescentReference,
    LateralPlan,
    LateralPlanner,
    PlannerWeights,
)
from fsw.params import ParamStore
from fsw.vehicle_model import LEG_AZIMUTHS_RAD, VehicleModel, air_density_array, air_density_kg_m3
from fsw.wind_estimate import WindEstimator, crossflow_gain_per_s, crossflow_wind

LIFT_JOIN_DEG = 15.0  # the vehicle's lift ramps outside eq. 20's range, at 0 and 90 deg (the plant's, the same way)
LANDING_THRUST_MARGIN = 0.8  # of one engine's full-thrust deceleration, kept for the feedback
LATERAL_GAIN_SOFT = 8.0  # m/s^2 per rad: below this net lateral gain the landing burn hardly leans
PLAN_PROFILE_POINTS = 65  # heights at which the time along the speed profile is integrated
DRAG_SCALE_MIN_M_S2 = 0.5  # drag below this is not measured (accelerometer bias and noise would dominate)
DRAG_SCALE_LIMITS = (0.7, 1.5)  # the measured drag against the model's, as far as it is believed
DRAG_SCALE_TAU_S = 2.0  # low-pass of the measured drag ratio
TERMINAL_POINTS = 17  # heights at which the terminal hold integrates its time and reach to touchdown
DEG_TO_RAD = math.pi / 180.0  # as math.radians multiplies, so arrays and floats agree to the bit
TERMINAL_MIN_S = 2.0  # the terminal hold spreads its speed change over no less than this
STEER_PROBE_M_S2 = 1.0  # sideways push of the steering's sensitivity coasts (the response is near linear)
# Longer coasts take longer steps: the drag's time constant is 10 s or more all the way down (k rho |v| stays
# under 0.1 /s), so Heun's method at 2-3 s steps is still well inside its accuracy; it halves the predictor.
STEER_MAX_STEPS = 40
# The predictor is spread over frames (each under a millisecond): Heun steps per frame of the impact coast,
# and of the three steering coasts side by side.
IMPACT_SLICE_STEPS = 60
STEER_SLICE_STEPS = 10

T = TypeVar("T")
Sliced = Generator[None, None, T]  # a computation that yields between slices and returns its answer


def run_to_end(job: Sliced[T]) -> T:
    """A sliced computation's answer, all slices at once."""
    while True:
        try:
            next(job)
        except StopIteration as finished:
            result: T = finished.value
            return result


@dataclass(frozen=True, slots=True)
class NavState:
    """The estimate every downstream task works from (never the truth)."""

    t_s: float
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    q_wxyz: tuple[float, float, float, float]
    omega_b_rad_s: np.ndarray
    mass_kg: float
    x_cm_m: float
    specific_force_ned_m_s2: np.ndarray  # what the accelerometers feel, in NED (no gravity in it)
    # Once, not per use: the tasks of a cycle asked for it several times each (3 % of the guidance's time).
    speed_m_s: float = field(init=False)

    def __post_init__(self) -> None:
        v = self.vel_ned_m_s
        object.__setattr__(self, "speed_m_s", math.sqrt(float(v @ v)))

    @property
    def alt_m(self) -> float:
        return -float(self.pos_ned_m[2])

    def feet_height_m(self) -> float:
        """Height of the base above the deck, the stage taken as upright (what matters near the deck)."""
        return self.alt_m - self.x_cm_m

    def lowest_foot_height_m(self, footprint_radius_m: float) -> float:
        """Height of the lowest foot, the tilt included: at 5 deg a foot of a 9 m footprint can hang 0.8 m below
        the base, and it is the one that meets the deck. The legs stand at LEG_AZIMUTHS_RAD about the body
        axis, so a tilt between two of them lowers the lowest by less (overstating it stops the stage above
        the deck, where one that cannot hover climbs away)."""
        down = np.array(rotation_matrix(self.q_wxyz))[2]  # NED down component of the body axes
        base_down = float(self.pos_ned_m[2]) - down[0] * self.x_cm_m
        lowest_down = max(
            base_down + footprint_radius_m * (down[1] * math.cos(a) + down[2] * math.sin(a)) for a in LEG_AZIMUTHS_RAD
        )
        return -lowest_down


@dataclass(frozen=True, slots=True)
class GuidanceOutput:
    x_des_ned: Vec3  # where the stage axis (nose) should point
    thrust_n: float  # wanted thrust of the lit engines (0: engines off)
    engines: int
    fins_deploy: bool
    legs_deploy: bool
    cold_gas: bool


def _vec3(v: np.ndarray) -> Vec3:
    return float(v[0]), float(v[1]), float(v[2])


def vector_norm(v: np.ndarray) -> float:
    """np.linalg.norm of a vector to the bit (it is the root of the vector's dot), without its 2 us of dispatch:
    the guidance takes several a cycle (tests/fsw/test_guidance.py checks the identity)."""
    return math.sqrt(float(v.dot(v)))


def _unit(v: np.ndarray) -> np.ndarray:
    n = vector_norm(v)
    return v / n if n > 1e-9 else np.array([0.0, 0.0, -1.0])


def retrograde(nav: NavState) -> np.ndarray:
    """The stage axis against the velocity; straight up when nearly stopped."""
    if nav.speed_m_s < 5.0:
        return np.array([0.0, 0.0, -1.0])
    return -_unit(nav.vel_ned_m_s)


# --- impact prediction ---------------------------------------------------------------------------------
@dataclass(frozen=True, slots=True)
class Impact:
    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    time_to_go_s: float


@dataclass(frozen=True, slots=True)
class Prediction:
    impact: Impact  # where a coasting stage meets the deck
    ignition: Impact | None  # where the landing burn will light on the way (None: not before the deck)


IgnitionMargin = Callable[[float, float], float]  # (pos down, vel down) -> > 0 once the burn is due


def impact_coast(
    model: VehicleModel,
    nav: NavState,
    fins_out: bool,
    dt_s: float = 0.5,
    drag_scale: float = 1.0,
    ignition_margin: IgnitionMargin | None = None,
) -> Sliced[Prediction]:
    """Where, how fast and in how long a coasting stage meets the deck, and the state at which the landing
    burn lights on the way (the first step where `ignition_margin` turns positive, interpolated): point mass,
    gravity and the axial drag of an engines-first stage in the FSW's exponential atmosphere, scaled by what
    the accelerometers measured. Heun's method; a few hundred steps, IMPACT_SLICE_STEPS a slice. In plain
    floats, not arrays: numpy's per-call cost on 3-vectors was four fifths of a slice."""
    cd_area = model.drag_area_m2(fins_out)
    k = 0.5 * drag_scale * cd_area / nav.mass_kg
    p, v = nav.pos_ned_m, nav.vel_ned_m_s
    pn, pe, pd = float(p[0]), float(p[1]), float(p[2])
    vn, ve, vd = float(v[0]), float(v[1]), float(v[2])
    ignition: Impact | None = None
    margin = ignition_margin(pd, vd) if ignition_margin is not None else -math.inf
    if margin > 0.0:
        ignition = Impact(np.array((pn, pe, pd)), np.array((vn, ve, vd)), 0.0)

    def accel(pd_: float, vn_: float, ve_: float, vd_: float) -> tuple[float, float, float]:
        alt = -pd_
        drag = -k * air_density_kg_m3(alt) * math.sqrt(vn_ * vn_ + ve_ * ve_ + vd_ * vd_)
        return drag * vn_, drag * ve_, drag * vd_ + model.gravity_m_s2(alt)

    def between(share: float, t_s: float, nxt: tuple[float, ...]) -> Impact:
        now = (pn, pe, pd, vn, ve, vd)
        mixed = [a + (b - a) * share for a, b in zip(now, nxt, strict=True)]
        return Impact(np.array(mixed[:3]), np.array(mixed[3:]), t_s)

    for step in range(4000):
        if step and step % IMPACT_SLICE_STEPS == 0:
            yield
        an0, ae0, ad0 = accel(pd, vn, ve, vd)
        vn1, ve1, vd1 = vn + an0 * dt_s, ve + ae0 * dt_s, vd + ad0 * dt_s
        an1, ae1, ad1 = accel(pd + vd * dt_s, vn1, ve1, vd1)
        nxt = (
            pn + 0.5 * (vn + vn1) * dt_s,
            pe + 0.5 * (ve + ve1) * dt_s,
            pd + 0.5 * (vd + vd1) * dt_s,
            vn + 0.5 * (an0 + an1) * dt_s,
            ve + 0.5 * (ae0 + ae1) * dt_s,
            vd + 0.5 * (ad0 + ad1) * dt_s,
        )
        if ignition is None and ignition_margin is not None:
            margin_next = ignition_margin(nxt[2], nxt[5])
            if margin_next > 0.0:
                share = margin / (margin - margin_next) if margin < margin_next else 1.0
                share = min(max(share, 0.0), 1.0)
                ignition = between(share, (step + share) * dt_s, nxt)
            margin = margin_next
        if nxt[2] >= 0.0:
            fraction = -pd / (nxt[2] - pd) if nxt[2] != pd else 1.0
            return Prediction(between(fraction, (step + fraction) * dt_s, nxt), ignition)
        pn, pe, pd, vn, ve, vd = nxt
    return Prediction(Impact(np.array((pn, pe, pd)), np.array((vn, ve, vd)), 4000 * dt_s), ignition)


@dataclass(frozen=True, slots=True)
class Steering:
    """The coasting state at the aim time and how a sideways acceleration from now changes it: per horizontal
    axis, the response of (position, velocity) to a constant 1 m/s^2 and to one ramping from 0 to 1 m/s^2."""

    pos_ned_m: np.ndarray
    vel_ned_m_s: np.ndarray
    response: np.ndarray  # 2 x 2: rows position (m), velocity (m/s); columns constant, ramp


def steering_coasts(
    model: VehicleModel, nav: NavState, fins_out: bool, horizon_s: float, drag_scale: float = 1.0, dt_s: float = 0.5
) -> Sliced[Steering]:
    """Three coasts side by side, as in `impact_coast`: the free one, one pushed sideways by a constant
    acceleration and one by a ramping acceleration (the same push on both horizontal axes; each axis's own
    response is read, the cross terms being second order). Drag damps the sideways speed, so the answer is
    not the double integrator's. STEER_SLICE_STEPS a slice, in plain floats as `impact_coast`."""
    cd_area = model.drag_area_m2(fins_out)
    k = 0.5 * drag_scale * cd_area / nav.mass_kg
    steps = min(max(1, math.ceil(horizon_s / dt_s)), STEER_MAX_STEPS)
    dt = horizon_s / steps
    probe = STEER_PROBE_M_S2
    start = [float(x) for x in (*nav.pos_ned_m, *nav.vel_ned_m_s)]
    coasts = [list(start), list(start), list(start)]  # free, constant push, ramping push: p then v, NED

    def accel(y: list[float], push: float) -> tuple[float, float, float]:
        alt = -y[2]
        drag = -k * air_density_kg_m3(alt) * math.sqrt(y[3] * y[3] + y[4] * y[4] + y[5] * y[5])
        return drag * y[3] + push, drag * y[4] + push, drag * y[5] + model.gravity_m_s2(alt)

    for step in range(steps):
        if step and step % STEER_SLICE_STEPS == 0:
            yield
        t = step * dt
        # The pushes at the step's start and end: none, the constant one, the ramp at t/T.
        pushes = ((0.0, 0.0), (probe, probe), (probe * t / horizon_s, probe * (t + dt) / horizon_s))
        for y, (push0, push1) in zip(coasts, pushes, strict=True):
            a0 = accel(y, push0)
            y1 = [y[0] + y[3] * dt, y[1] + y[4] * dt, y[2] + y[5] * dt]
            y1 += [y[3] + a0[0] * dt, y[4] + a0[1] * dt, y[5] + a0[2] * dt]
            a1 = accel(y1, push1)
            y[:3] = [y[j] + 0.5 * (y[3 + j] + y1[3 + j]) * dt for j in range(3)]
            y[3:] = [y[3 + j] + 0.5 * (a0[j] + a1[j]) * dt for j in range(3)]
    free, constant, ramp = coasts
    response = (
        np.array(
            [
                [_mean_pair(constant, free, 0), _mean_pair(ramp, free, 0)],
                [_mean_pair(constant, free, 3), _mean_pair(ramp, free, 3)],
            ]
        )
        / STEER_PROBE_M_S2
    )
    return Steering(np.array(free[:3]), np.array(free[3:]), response)


def _mean_pair(pushed: list[float], free: list[float], at: int) -> float:
    """The mean over the two horizontal axes of a pushed coast's lead over the free one (from index `at`)."""
    return 0.5 * ((pushed[at] - free[at]) + (pushed[at + 1] - free[at + 1]))


def along_track(heading_rad: float, horizontal: np.ndarray) -> float:
    return float(horizontal[0] * math.cos(heading_rad) + horizontal[1] * math.sin(heading_rad))


# --- per mode ----------------------------------------------------------------------------------------------
class Guidance:
    def __init__(self, model: VehicleModel, params: ParamStore) -> None:
        self.model = model
        self.params = params
        self.target_ned_m: np.ndarray = np.zeros(3)
        self.impact_ned_m: np.ndarray | None = None  # last prediction (updated at the predictor's rate)
        self._last_axis: np.ndarray | None = None
        self._burn_tilt = np.zeros(2)
        self._burn_sign = 0.0
        self.ignition: Impact | None = None  # predicted state at the landing burn's ignition
        self.steering: Steering | None = None  # the coast to the ignition and its response to a sideways push
        self.drag_scale = 1.0  # measured drag / modelled drag (aero descent)
        # aero steering: nose offset from retrograde, horizontal NED (tan of angle)
        self._tilt: np.ndarray = np.zeros(2)
        # Body normal force per radian of angle of attack near axial flow (per unit dynamic pressure): the
        # lift ramp's slope below eq. 20's range plus CD0 (the vehicle file's coefficients).
        aero = model.body_aero
        join = math.radians(LIFT_JOIN_DEG)
        self._normal_area_per_rad_m2 = (
            (aero.cl0 + aero.cl_alpha_per_rad * join) / join + aero.cd0
        ) * aero.reference_area_m2
        # Across the flow (lift alone: the drag of a near-axial flow acts along it, not sideways).
        self._lift_area_per_rad_m2 = (aero.cl0 + aero.cl_alpha_per_rad * join) / join * aero.reference_area_m2
        self.planner = LateralPlanner(int(params["GDN_PLAN_N"]), self._planner_weights())
        self.plan: LateralPlan | None = None
        self.plan_solves = 0
        self.plan_solve_times_s: list[float] = []
        self._lateral_disturbance = np.zeros(2)
        self._lean_accel = np.zeros(2)  # the horizontal thrust specific force commanded last
        self.wind = WindEstimator(params["GDN_WIND_TAU"])
        self.burn = BurnGuidance(self)  # the 3-D problem's burn (GDN_PDG)

    @property
    def three_d(self) -> bool:
        return self.params["GDN_PDG"] >= 0.5

    @property
    def lateral_disturbance_m_s2(self) -> np.ndarray:
        """The landing burn's measured sideways push beyond its model (north, east), for telemetry."""
        return self._lateral_disturbance.copy()

    @property
    def lean_accel_m_s2(self) -> np.ndarray:
        """The thrust's horizontal specific force the landing burn commanded last (north, east)."""
        return self._lean_accel.copy()

    def update_impact(self, nav: NavState, fins_out: bool, steer: bool = True) -> np.ndarray:
        """`impact_job` at once; the new coasting impact."""
        run_to_end(self.impact_job(nav, fins_out, steer))
        assert self.impact_ned_m is not None
        return self.impact_ned_m

    def impact_job(self, nav: NavState, fins_out: bool, steer: bool = True) -> Sliced[None]:
        """The coasting impact from `nav`; with `steer` (the aero descent) also the ignition on the way and the
        steering coasts, which the entry burn does not use (they are two thirds of the predictor's time).
        Sliced: the executive advances it a slice a frame, and its answers replace the last ones together
        when it ends, so the steering never mixes two predictions."""
        mass, x_cm = nav.mass_kg, nav.x_cm_m

        ceiling_m = self.params["SEQ_LAND_MAX_ALT"]

        if steer and self.three_d:
            self.burn.update_curve(nav)
            yield

        def margin(pos_down_m: float, vel_down_m_s: float) -> float:
            if -pos_down_m > ceiling_m:
                return -1.0  # the sequencer never lights the burn up there
            return self._ignition_margin_m_s(-pos_down_m - x_cm, vel_down_m_s, mass)

        prediction = yield from impact_coast(
            self.model, nav, fins_out, drag_scale=self.drag_scale, ignition_margin=margin if steer else None
        )
        steering: Steering | None = None
        if steer:
            aim = prediction.ignition if prediction.ignition is not None else prediction.impact
            horizon = max(aim.time_to_go_s, self.params["GDN_AERO_TGO_MIN"])
            yield
            steering = yield from steering_coasts(self.model, nav, fins_out, horizon, self.drag_scale)
        self.impact_ned_m = prediction.impact.pos_ned_m
        self.ignition = prediction.ignition
        self.steering = steering

    def observe_wind(self, nav: NavState, dt_s: float, thrust_accel_ned_m_s2: np.ndarray | None = None) -> None:
        """One crossflow sample of the wind (fsw/wind_estimate.py), the thrust's specific force taken out."""
        gain = crossflow_gain_per_s(
            air_density_kg_m3(nav.alt_m), nav.speed_m_s, self._normal_area_per_rad_m2, nav.mass_kg
        )
        r0, r1, r2 = rotation_matrix(nav.q_wxyz)
        axis = np.array((r0[0], r1[0], r2[0]))  # body x in NED: R's first column
        if thrust_accel_ned_m_s2 is None:
            sample = crossflow_wind(nav.specific_force_ned_m_s2, nav.vel_ned_m_s, axis, gain)
        else:
            thrust = thrust_accel_ned_m_s2
            size = math.sqrt(float(thrust[0]) ** 2 + float(thrust[1]) ** 2 + float(thrust[2]) ** 2)
            sample = crossflow_wind(nav.specific_force_ned_m_s2 - thrust, nav.vel_ned_m_s, axis, gain, size)
        self.wind.update(sample, dt_s)

    def impact_error_m(self) -> np.ndarray:
        """Target minus predicted impact, horizontal (zero before any prediction)."""
        if self.impact_ned_m is None:
            return np.zeros(2)
        return self.target_ned_m[:2] - self.impact_ned_m[:2]

    def observe_drag(self, nav: NavState, dt_s: float) -> None:
        """With the engines off, the accelerometers feel the drag itself: its ratio to the FSW's model (the fins'
        induced drag, the angle of attack, the air's departure from the standard) scales the prediction. Low-passed, and
        only where the drag is large enough to measure."""
        modelled = self.drag_n(nav, scaled=False) / nav.mass_kg
        if modelled < DRAG_SCALE_MIN_M_S2 or nav.speed_m_s < 1.0:
            return
        felt = -float(nav.specific_force_ned_m_s2 @ nav.vel_ned_m_s) / nav.speed_m_s
        ratio = min(max(felt / modelled, DRAG_SCALE_LIMITS[0]), DRAG_SCALE_LIMITS[1])
        self.drag_scale += min(1.0, dt_s / DRAG_SCALE_TAU_S) * (ratio - self.drag_scale)

    def coast(self, nav: NavState) -> GuidanceOutput:
        return GuidanceOutput(_vec3(retrograde(nav)), 0.0, 0, False, False, True)

    def entry_burn(self, nav: NavState) -> GuidanceOutput:
        engines = int(self.params["GDN_ENTRY_ENG"])
        engines = 3 if engines >= 2 else 1
        thrust = engines * self.model.thrust_per_engine_n
        return GuidanceOutput(_vec3(retrograde(nav)), thrust, engines, True, False, True)

    def aero_descent(self, nav: NavState, dt_s: float) -> GuidanceOutput:
        """Steer the state at the landing burn's ignition onto the target with no sideways speed: the burn
        then starts over the deck, and its plan has only the residuals to fly. The pushes come from the
        steering coasts (`steering_coasts`, at the predictor's rate; the coasting impact is the aim while no
        ignition is predicted), times GDN_AERO_K. The push wanted is compared with the one the accelerometers
        feel across the flow, and the nose's tilt from retrograde is integrated on the difference: the loop
        finds the angle of attack the air really needs, wind included, without a model of either. Tilting the
        nose towards -e pushes the stage towards e (the normal force opposes the crossflow)."""
        p = self.params
        self.observe_drag(nav, dt_s)
        self.observe_wind(nav, dt_s)
        # In floats, not two dozen numpy calls on 2- and 3-vectors (a third of this 100 Hz task's 82 us in
        # flight), in numpy's order: its dot of a 3-vector is the running sum of the products, so every value
        # keeps its bits.
        a_n, a_e, a_d = retrograde(nav).tolist()
        steering = self.steering
        wanted_n = wanted_e = 0.0
        if steering is not None:
            # Per axis: the constant and ramping pushes that bring the coast to the target, stopped sideways; the
            # constant one is flown. Cramer's rule on the 2 x 2 response (numpy's solve cost 30 us a cycle).
            (r_pc, r_pr), (r_vc, r_vr) = steering.response.tolist()
            det = r_pc * r_vr - r_pr * r_vc
            if det != 0.0:
                target_n, target_e = self.target_ned_m[:2].tolist()
                end_n, end_e = steering.pos_ned_m[:2].tolist()
                end_vn, end_ve = steering.vel_ned_m_s[:2].tolist()
                gain = p["GDN_AERO_K"]
                wanted_n = gain * (r_vr * (target_n - end_n) - r_pr * -end_vn) / det
                wanted_e = gain * (r_vr * (target_e - end_e) - r_pr * -end_ve) / det
        miss_m = 0.0
        if self.impact_ned_m is not None:
            miss_n, miss_e = (self.target_ned_m[:2] - self.impact_ned_m[:2]).tolist()
            miss_m = math.sqrt(miss_n * miss_n + miss_e * miss_e)
        size = math.sqrt(wanted_n * wanted_n + wanted_e * wanted_e)
        if size > p["GDN_AERO_MAXACC"]:
            scale = p["GDN_AERO_MAXACC"] / size
            wanted_n, wanted_e = wanted_n * scale, wanted_e * scale
        # Only the push across the flow is the steering's: the drag along it is in the prediction already.
        along_n, along_e, along_d = -a_n, -a_e, -a_d
        dot = wanted_n * along_n + wanted_e * along_e + 0.0 * along_d
        across_n, across_e = wanted_n - dot * along_n, wanted_e - dot * along_e
        f_n, f_e, f_d = nav.specific_force_ned_m_s2.tolist()
        dot = f_n * along_n + f_e * along_e + f_d * along_d
        felt_n, felt_e = f_n - dot * along_n, f_e - dot * along_e
        tilt_n, tilt_e = self._tilt.tolist()
        if miss_m > 0.0 and self.impact_ned_m is not None:
            ki = p["GDN_AERO_KI"]
            tilt_n = tilt_n - ki * (across_n - felt_n) * dt_s
            tilt_e = tilt_e - ki * (across_e - felt_e) * dt_s
        limit = math.tan(math.radians(p["GDN_AERO_MAXAOA"]))
        norm = math.sqrt(tilt_n * tilt_n + tilt_e * tilt_e)
        if norm > limit:
            scale = limit / norm
            tilt_n, tilt_e = tilt_n * scale, tilt_e * scale
        self._tilt = np.array((tilt_n, tilt_e), dtype=float)
        x_n, x_e, x_d = a_n + tilt_n, a_e + tilt_e, a_d + 0.0
        n = math.sqrt(x_n * x_n + x_e * x_e + x_d * x_d)
        axis: Vec3 = (x_n / n, x_e / n, x_d / n) if n > 1e-9 else (0.0, 0.0, -1.0)
        return GuidanceOutput(axis, 0.0, 0, True, False, True)

    def reset_steering(self) -> None:
        self._tilt = np.zeros(2)
        self._last_axis = None
        self.plan = None
        self._lateral_disturbance = np.zeros(2)
        self._lean_accel = np.zeros(2)

    def _planner_weights(self) -> PlannerWeights:
        p = self.params
        return PlannerWeights(
            accel=1.0,
            untrusted=p["GDN_PLAN_WUNTR"],
            trusted=p["GDN_PLAN_CMIN"],
            accel_change=p["GDN_PLAN_WJERK"],
            position=p["GDN_PLAN_WPOS"],
            terminal_position=p["GDN_PLAN_WTPOS"],
            terminal_velocity=p["GDN_PLAN_WTVEL"],
            terminal_lean=p["GDN_PLAN_WTLEAN"],
            settle_s=p["GDN_PLAN_SETTLE"],
            glide_slack=1000.0,
        )

    def params_changed(self) -> None:
        if int(self.params["GDN_PLAN_N"]) != self.planner.steps:
            self.planner = LateralPlanner(int(self.params["GDN_PLAN_N"]), self._planner_weights())
            self.plan = None
        else:
            self.planner.weights = self._planner_weights()
        self.burn.params_changed()
        self.wind.tau_s = self.params["GDN_WIND_TAU"]

    def final_deceleration_m_s2(self, mass_kg: float) -> float:
        """The gentle last part of the profile: never below what the throttle floor gives (with margin), or
        a stage that cannot hover would stop above the deck."""
        floor = self.model.floor_thrust_n / mass_kg - self.model.gravity_m_s2(0.0)
        return max(self.params["GDN_FINAL_ACC"], 1.2 * floor)

    def reference_deceleration_m_s2(self, mass_kg: float) -> float:
        """GDN_LAND_ACC, or what full thrust can give this mass with a margin if that is less."""
        full = self.model.thrust_per_engine_n / mass_kg - self.model.gravity_m_s2(0.0)
        return min(self.params["GDN_LAND_ACC"], LANDING_THRUST_MARGIN * full)

    def profile_deceleration_m_s2(self, height_m: float, mass_kg: float) -> float:
        """Deceleration along the profile: the reference one high up, easing linearly to the final one at the
        deck over GDN_BLEND_H_M, slowly enough for the throttle's rate limit."""
        p = self.params
        a_final = self.final_deceleration_m_s2(mass_kg)
        share = min(1.0, max(height_m, 0.0) / p["GDN_BLEND_H_M"])
        return a_final + (max(self.reference_deceleration_m_s2(mass_kg), a_final) - a_final) * share

    def speed_profile_m_s(self, height_m: float, mass_kg: float) -> float:
        """Descent speed the landing burn tracks against the height of the feet: v^2 = v_td^2 + 2 int a dh."""
        h = max(height_m, 0.0)
        blend = self.params["GDN_BLEND_H_M"]
        return math.sqrt(float(self._speed_sq(min(h, blend), max(h - blend, 0.0), mass_kg)))

    def speed_profile_array_m_s(self, heights_m: np.ndarray, mass_kg: float) -> np.ndarray:
        """`speed_profile_m_s` at many heights at once (the terminal hold's, every frame below the gate)."""
        h = np.maximum(np.asarray(heights_m, dtype=float), 0.0)
        blend = self.params["GDN_BLEND_H_M"]
        result: np.ndarray = np.sqrt(self._speed_sq(np.minimum(h, blend), np.maximum(h - blend, 0.0), mass_kg))
        return result

    def _speed_sq(self, low: float | np.ndarray, above: float | np.ndarray, mass_kg: float) -> float | np.ndarray:
        """v^2 of the profile from the height's share below GDN_BLEND_H_M and the rest above it."""
        p = self.params
        blend = p["GDN_BLEND_H_M"]
        a_final = self.final_deceleration_m_s2(mass_kg)
        a_ref = max(self.reference_deceleration_m_s2(mass_kg), a_final)
        v_sq = p["GDN_TD_VEL"] ** 2 + 2.0 * a_final * low + (a_ref - a_final) * low * low / blend
        return v_sq + 2.0 * a_ref * above

    def _ignition_margin_m_s(self, feet_height_m: float, v_down_m_s: float, mass_kg: float) -> float:
        """How much faster the fall is than the speed profile at the height it will be at once the engine
        has lit (positive: the burn is due)."""
        if self.three_d:
            return self.burn.ignition_margin_m_s(feet_height_m, v_down_m_s, mass_kg)
        v_down = max(v_down_m_s, 0.0)
        height_at_light = feet_height_m - v_down * self.model.ignition_delay_s
        return v_down - self.speed_profile_m_s(height_at_light, mass_kg)

    def ignition_due(self, nav: NavState) -> bool:
        """The fall reaches the speed profile at the height it will be at once the engine has lit."""
        return self._ignition_margin_m_s(nav.feet_height_m(), float(nav.vel_ned_m_s[2]), nav.mass_kg) >= 0.0

    def drag_n(self, nav: NavState, scaled: bool = True) -> float:
        """Axial drag of the engines-first stage with its fins out, from the FSW's model (times the measured
        scale unless `scaled` is off)."""
        cd_area = self.model.drag_area_m2(fins_out=True)
        scale = self.drag_scale if scaled else 1.0
        return 0.5 * scale * air_density_kg_m3(nav.alt_m) * nav.speed_m_s**2 * cd_area

    def tilt_limit_rad(self, height_m: float) -> float:
        """The lean allowed shrinks with height, so the stage is upright and still before the legs touch: to
        GDN_FINAL_TILT over GDN_TILT_H_M, reached GDN_UPRIGHT_H_M above the deck. The last metres (a second or
        two at touchdown speed) let the attitude loop, whose pointing lags a turning command by its rate over
        ATT_KP, catch up: shrunk at the deck itself, the lean was 0.6-0.8 deg over the limit at touchdown."""
        p = self.params
        return float(self._tilt_from_share(min(1.0, max(height_m - p["GDN_UPRIGHT_H_M"], 0.0) / p["GDN_TILT_H_M"])))

    def tilt_limit_array_rad(self, heights_m: np.ndarray) -> np.ndarray:
        """`tilt_limit_rad` at many heights at once."""
        p = self.params
        share = np.minimum(
            1.0, np.maximum(np.asarray(heights_m, dtype=float) - p["GDN_UPRIGHT_H_M"], 0.0) / p["GDN_TILT_H_M"]
        )
        return np.asarray(self._tilt_from_share(share), dtype=float)

    def _tilt_from_share(self, share: float | np.ndarray) -> float | np.ndarray:
        p = self.params
        return (p["GDN_FINAL_TILT"] + (p["GDN_MAX_TILT"] - p["GDN_FINAL_TILT"]) * share) * DEG_TO_RAD

    def vertical_specific_force_m_s2(self, height_m: float, speed_m_s: float, mass_kg: float) -> float:
        """What the thrust must give vertically on the profile at this height: gravity plus the profile's
        deceleration, less what the axial drag gives."""
        alt = height_m + self.model.x_cm_m(mass_kg)
        g = self.model.gravity_m_s2(alt)
        cd_area = self.model.drag_area_m2(fins_out=True)
        drag = 0.5 * self.drag_scale * air_density_kg_m3(alt) * speed_m_s * speed_m_s * cd_area / mass_kg
        return max(g + self.profile_deceleration_m_s2(height_m, mass_kg) - drag, 0.2 * g)

    def lean_effectiveness(
        self, alt_m: float, speed_m_s: float, thrust_n: float, planned_thrust_n: float
    ) -> tuple[float, float]:
        """Net horizontal force per unit of the planned thrust's horizontal share, i.e. per radian of lean times
        the planned thrust: the thrust acting, less the body's lift across the flow the lean causes, and the
        crossflow's damping force per m/s of horizontal speed. The grid fins' lift is left out: they sit 26 m
        from the centre of mass, so the attitude loop trims them to the moment it needs, and the force that
        comes with it is small (measured in the plant: under a tenth of the body's at 15 deg of lean). A lean
        in a vertical flow is pushed by the lift alone (the drag is along the flow); a flow tilted across the
        upright body pushes by the lift and the drag's share across it: the damping has the normal area."""
        qbar = 0.5 * air_density_kg_m3(alt_m) * speed_m_s * speed_m_s
        lift = qbar * self._lift_area_per_rad_m2
        c = (thrust_n - lift) / planned_thrust_n if planned_thrust_n > 0.0 else 0.0
        return c, qbar * self._normal_area_per_rad_m2 / max(speed_m_s, 1.0)

    def descent_reference(self, nav: NavState, unlit_s: float = 0.0) -> tuple[DescentReference, float, DescentNodes]:
        """The vertical plan from here down to the low gate along the speed profile, sampled at the planner's
        steps, the time to go, and the plan's nodes. Heights at the nodes come from t(h) = int dh / v(h). For
        `unlit_s` more seconds the engine is still starting: a lean then acts through the air alone."""
        p, model, n = self.params, self.model, self.planner.steps
        h0 = max(nav.feet_height_m(), 0.0)
        mass = nav.mass_kg
        gate = p["GDN_GATE_H_M"]
        heights = np.linspace(gate, max(h0, gate), PLAN_PROFILE_POINTS)
        slowness = 1.0 / self.speed_profile_array_m_s(heights, mass)  # elementwise: the scalar profile's bits
        t_of_h = np.concatenate(([0.0], np.cumsum(0.5 * (slowness[1:] + slowness[:-1]) * np.diff(heights))))
        t_go = max(float(t_of_h[-1]), PLAN_MIN_TIME_TO_GO_S)
        dt = t_go / n
        node_t_go = t_go - dt * np.arange(n + 1)
        node_h = np.interp(node_t_go, t_of_h, heights)  # at the gate at the end of the horizon
        c = np.empty(n)
        damping = np.empty(n)
        lean_max = np.empty(n)
        lean_rate = np.empty(n)
        alt = np.empty(n)
        descent = np.empty(n)
        masses = np.empty(n)
        axis_rate = math.radians(p["GDN_AXIS_RATE"])
        m_k = mass
        for k in range(n):
            h = 0.5 * float(node_h[k] + node_h[k + 1])
            speed = self.speed_profile_m_s(h, mass)
            alt[k], descent[k], masses[k] = h + model.x_cm_m(m_k), speed, m_k
            up = self.vertical_specific_force_m_s2(h, speed, m_k)
            acting = 0.0 if (k + 0.5) * dt < unlit_s else up * m_k
            c[k], damping[k] = self.lean_effectiveness(float(alt[k]), speed, acting, up * m_k)
            damping[k] /= m_k
            lean_max[k] = math.tan(self.tilt_limit_rad(h)) * up
            lean_rate[k] = axis_rate * up
            m_k = max(model.dry_mass_kg, m_k - model.mdot_per_n * m_k * up * dt)  # the burn's mass flow
        ref = DescentReference(
            dt_s=dt,
            height_m=node_h,
            lean_effectiveness=c,
            damping_per_s=damping,
            lean_max_m_s2=lean_max,
            lean_rate_m_s3=lean_rate,
            glide_cot=1.0 / math.tan(math.radians(p["GDN_GLIDE_DEG"])),
            glide_floor_m=p["GDN_GLIDE_FLOOR"],
            lean_lag_s=p["GDN_PLAN_LAG_S"],
        )
        return ref, t_go, DescentNodes(alt, descent, masses)

    def plan_landing(self, nav: NavState, unlit_s: float = 0.0) -> LateralPlan | None:
        """Re-solve the horizontal plan from the estimate (the guidance's slow task, in the landing burn)."""
        if nav.feet_height_m() <= self.params["GDN_GATE_H_M"]:
            self.plan = None  # below the gate: the terminal hold
            return None
        if self.three_d:
            up = self.vertical_specific_force_m_s2(nav.feet_height_m(), nav.speed_m_s, nav.mass_kg)
            self.burn.solve(nav, unlit_s, lean_now_m_s2(nav, up), self._lean_accel)
            return None
        ref, t_go, nodes = self.descent_reference(nav, unlit_s)
        if t_go <= PLAN_MIN_TIME_TO_GO_S and self.plan is not None:
            return self.plan  # the last second to the gate flies the plan already made
        up = self.vertical_specific_force_m_s2(nav.feet_height_m(), nav.speed_m_s, nav.mass_kg)
        push = self.planned_disturbance(nav, nodes)
        # The wind's push alone: what else the accelerometers miss up here (the lean's lift, mostly) is no
        # guide to the deck, and it swung the handover by metres per second from one solve to the next.
        end_pos, end_vel = self.gate_handover(np.zeros(2), nav.mass_kg)
        plan = self.planner.solve(
            nav.t_s,
            nav.pos_ned_m[:2] - self.target_ned_m[:2],
            nav.vel_ned_m_s[:2],
            lean_now_m_s2(nav, up),
            self._lean_accel,
            push,
            ref,
            end_pos,
            end_vel,
        )
        self.plan_solves += 1
        if plan.ok:
            self.plan_solve_times_s.append(plan.solve_time_s)
            self.plan = plan
        return plan

    def wind_push_m_s2(self, alt_m: np.ndarray, descent_m_s: np.ndarray, mass_kg: np.ndarray) -> np.ndarray:
        """Per row, the horizontal force per unit mass of eq. 20's body aerodynamics on an upright stage with no
        horizontal speed, falling at `descent_m_s` through the estimated wind (N x 2). The flow meets the
        body at atan(wind / descent): near the deck it is nearly across the body, where the drag's fit is
        largest (CD 3.6 at 80 deg, where the lift is 1.3, on its ramp to zero at broadside), and the push stays
        at 1.4-2.0 m/s^2 in a 10-12 m/s wind (30 t falling at 2 m/s) however slowly the stage falls. Drag acts
        along the flow, its horizontal share sin(angle); lift across it, in the plane of axis and flow,
        downwind with the share cos(angle)."""
        return self._crossflow(alt_m, descent_m_s, mass_kg)[0]

    def wind_push_slope_m_s2(self, alt_m: np.ndarray, descent_m_s: np.ndarray, mass_kg: np.ndarray) -> np.ndarray:
        """Per row, how much the wind's push grows per radian the stage leans into the wind (per unit mass):
        the flow then meets the body at a larger angle, where eq. 20's fits give more lift and drag. Near the
        deck in a crosswind it is an eighth of the thrust's own share (1.35 against 11.3 m/s^2 per rad, 30 t
        falling at 2 m/s in a 10 m/s wind), which the axial-flow lift of `lean_effectiveness` does not see."""
        return self._crossflow(alt_m, descent_m_s, mass_kg)[1]

    def _crossflow(
        self, alt_m: np.ndarray, descent_m_s: np.ndarray, mass_kg: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(`wind_push_m_s2`, `wind_push_slope_m_s2`) together: one pass over the coefficients."""
        wind = np.asarray(self.wind.wind_ne_m_s, dtype=float)[:2]
        across = vector_norm(wind)
        alt = np.atleast_1d(np.asarray(alt_m, dtype=float))
        aero = self.model.body_aero
        fall = np.maximum(np.atleast_1d(np.asarray(descent_m_s, dtype=float)), 0.0)
        angle = np.arctan2(across, fall)
        join = math.radians(LIFT_JOIN_DEG)
        above = angle >= join
        cl_join = aero.cl0 + aero.cl_alpha_per_rad * join
        cl = np.where(above, aero.cl0 + aero.cl_alpha_per_rad * angle, cl_join * angle / join)
        cl_slope = np.where(above, aero.cl_alpha_per_rad, cl_join / join)
        # And towards broadside it falls to zero at 90 deg, as the plant's does.
        top = 0.5 * math.pi - join
        cl_top = aero.cl0 + aero.cl_alpha_per_rad * top
        broadside = angle > top
        cl = np.where(broadside, cl_top * (0.5 * math.pi - angle) / join, cl)
        cl_slope = np.where(broadside, -cl_top / join, cl_slope)
        cd = aero.cd0 + aero.cd_alpha_per_rad * angle + aero.cd_alpha2_per_rad2 * angle * angle
        cd_slope = aero.cd_alpha_per_rad + 2.0 * aero.cd_alpha2_per_rad2 * angle
        q_s = 0.5 * air_density_array(alt) * (fall * fall + across * across) * aero.reference_area_m2
        mass = np.asarray(mass_kg, dtype=float)
        sin, cos = np.sin(angle), np.cos(angle)
        slope: np.ndarray = q_s * (cd_slope * sin + cl_slope * cos) / mass
        if not across > 0.0:
            return np.zeros((len(alt), 2)), slope
        push: np.ndarray = np.outer(q_s * (cd * sin + cl * cos) / mass, wind / across)
        return push, slope

    def _wind_push_now_m_s2(self, nav: NavState) -> np.ndarray:
        push_n, push_e = self._crossflow_push_at(nav.alt_m, float(nav.vel_ned_m_s[2]), nav.mass_kg)
        return np.array((push_n, push_e))

    def _crossflow_push_at(self, alt_m: float, descent_m_s: float, mass_kg: float) -> tuple[float, float]:
        """`wind_push_m_s2` of one row, in floats: each frame of the landing burn asks for it, and `_crossflow`
        on one-element arrays cost 80 us. The same operations in the same order, numpy's own arctan2, sin and
        cos on the floats, and the density whose bits `air_density_array` gives (tests/fsw/test_guidance.py
        holds the two to the bit)."""
        wind_n, wind_e = (float(w) for w in np.asarray(self.wind.wind_ne_m_s, dtype=float)[:2])
        across = math.sqrt(wind_n * wind_n + wind_e * wind_e)
        if not across > 0.0:
            return 0.0, 0.0
        aero = self.model.body_aero
        fall = descent_m_s if descent_m_s >= 0.0 else 0.0
        angle = float(np.arctan2(across, fall))
        join = math.radians(LIFT_JOIN_DEG)
        top = 0.5 * math.pi - join
        if angle > top:  # towards broadside the lift falls to zero at 90 deg, as the plant's does
            cl = (aero.cl0 + aero.cl_alpha_per_rad * top) * (0.5 * math.pi - angle) / join
        elif angle >= join:
            cl = aero.cl0 + aero.cl_alpha_per_rad * angle
        else:
            cl = (aero.cl0 + aero.cl_alpha_per_rad * join) * angle / join
        cd = aero.cd0 + aero.cd_alpha_per_rad * angle + aero.cd_alpha2_per_rad2 * angle * angle
        q_s = 0.5 * air_density_kg_m3(alt_m) * (fall * fall + across * across) * aero.reference_area_m2
        per_mass = q_s * (cd * float(np.sin(angle)) + cl * float(np.cos(angle))) / mass_kg
        return per_mass * (wind_n / across), per_mass * (wind_e / across)

    def planned_disturbance(self, nav: NavState, nodes: DescentNodes) -> np.ndarray:
        """The push a plan expects at each of its steps: what the accelerometers miss now, held, with the
        wind's share changed by as much as eq. 20 says it changes between here and the step (it falls, then
        grows again near the deck, where the flow comes nearly across the body)."""
        pushed = self.wind_push_m_s2(nodes.alt_m, nodes.descent_m_s, nodes.mass_kg)
        result: np.ndarray = self._lateral_disturbance + pushed - self._wind_push_now_m_s2(nav)
        return result

    def _observe_lateral_disturbance(
        self, nav: NavState, thrust_now_n: float, thrust_dir_ned: np.ndarray, dt_s: float
    ) -> None:
        """What the horizontal accelerometers feel beyond the planner's model (wind, fins, model error),
        low-passed: the plan carries it as a constant push, which makes it offset-free. The thrust's own
        direction (body axis and gimbal) is modelled: the gimbal's sideways kick while the stage turns is the
        attitude loop's doing, not a disturbance. Not observed in the aero descent: there the grid fins steer
        with forces of their own, and seeding the burn with that estimate threw one stage 24 m off."""
        if thrust_now_n <= 0.0:
            # Until the engine has lit, what the air does is the wind's push on a stage at rest in the air.
            self._lateral_disturbance = self._wind_push_now_m_s2(nav)
            return
        x_axis = np.array(rotation_matrix(nav.q_wxyz))[:, 0]
        thrust_accel = thrust_now_n / nav.mass_kg * thrust_dir_ned[:2]
        _, damping = self.lean_effectiveness(nav.alt_m, nav.speed_m_s, thrust_now_n, thrust_now_n)
        lift_per_rad = 0.5 * air_density_kg_m3(nav.alt_m) * nav.speed_m_s**2 * self._lift_area_per_rad_m2
        modelled = thrust_accel - (lift_per_rad * x_axis[:2] + damping * nav.vel_ned_m_s[:2]) / nav.mass_kg
        felt = nav.specific_force_ned_m_s2[:2]
        blend = min(1.0, dt_s / self.params["GDN_DIST_TAU"])
        self._lateral_disturbance = self._lateral_disturbance + blend * (felt - modelled - self._lateral_disturbance)

    def landing_burn(
        self,
        nav: NavState,
        legs: bool,
        dt_s: float,
        thrust_now_n: float = 0.0,
        thrust_dir_ned: np.ndarray | None = None,
    ) -> GuidanceOutput:
        """Vertical: track the speed profile. Horizontal: the plan's lean, or the feedback law without one."""
        p = self.params
        h = max(nav.lowest_foot_height_m(self.model.legs_footprint_m if legs else 0.0), 0.0)
        # The profile's deck lies a margin below the estimated one: a stage that cannot hover and stops a
        # little above the deck climbs away.
        h_profile = h + p["GDN_DECK_MARGIN"]
        v_ref = self.speed_profile_m_s(h_profile, nav.mass_kg)
        v_down = float(nav.vel_ned_m_s[2])
        a_up = self.profile_deceleration_m_s2(h_profile, nav.mass_kg) + p["GDN_VZ_KP"] * (v_down - v_ref)
        g = self.model.gravity_m_s2(nav.alt_m)
        # Thrust supplies what drag does not: the vertical specific force wanted, less the drag's share.
        vertical = max(g + a_up - self.drag_n(nav) / nav.mass_kg, 0.2 * g)
        if thrust_dir_ned is not None:
            self._observe_lateral_disturbance(nav, thrust_now_n, thrust_dir_ned, dt_s)
            self.observe_wind(nav, dt_s, thrust_now_n / nav.mass_kg * thrust_dir_ned)
        tilt_max = math.tan(self.tilt_limit_rad(h))
        planned = self.burn.command(nav, h) if self.three_d else None
        if planned is not None:
            vertical, lean = planned
        elif h <= p["GDN_GATE_H_M"]:
            lean = self._terminal_hold(nav, vertical, h)
        elif self.plan is not None and self.plan.ok:
            lean = self.plan.accel_at(nav.t_s) / vertical
        else:
            lean = self._lateral_feedback(nav, h, vertical, tilt_max, dt_s)
        size = vector_norm(lean)
        if size > tilt_max:
            lean = lean * (tilt_max / size)
        self._lean_accel = lean * vertical
        # Lean from the vertical, not from retrograde: slow near the deck, retrograde swings with every
        # metre per second of sideways speed.
        axis = self._rate_limited(_unit(np.array([lean[0], lean[1], -1.0])), dt_s)
        thrust = nav.mass_kg * vertical / max(-float(axis[2]), 0.5)
        return GuidanceOutput(_vec3(axis), thrust, 1, True, legs, True)

    def _terminal_hold(self, nav: NavState, vertical: float, height_m: float) -> np.ndarray:
        """Below the low gate: the plan has put the stage over the target, slow and upright; what is left is
        to arrive there with no sideways speed. The lean must give, by touchdown, the speed change from now to
        a creep back to the target (capped at GDN_TERM_VMAX: a plain position gain on a stage 23 m off had it
        cross the deck at 1.9 m/s, and the touchdown allows 1), and cancel the push the accelerometers feel
        for the time left. It is spread over that time in proportion to the lean the tilt limit allows, which
        shrinks towards the deck: in a crosswind stronger than the last degrees of lean can hold, the stage
        leans into it early, while it may, and drifts back to rest at touchdown instead of away."""
        p = self.params
        offset = nav.pos_ned_m[:2] - self.target_ned_m[:2]
        creep = -p["GDN_TERM_CREEP"] * offset
        size = vector_norm(creep)
        if size > p["GDN_TERM_VMAX"]:
            creep *= p["GDN_TERM_VMAX"] / size
        residual = self._lateral_disturbance - self._wind_push_now_m_s2(nav)
        _, reach_m_s, pushed_m_s = self._terminal_reach(max(height_m, 0.0), nav.mass_kg, vertical, residual)
        needed = creep - nav.vel_ned_m_s[:2] - pushed_m_s
        reach_now = math.tan(self.tilt_limit_rad(height_m)) * vertical
        return reach_now * needed / reach_m_s / vertical

    def _terminal_profile(
        self, height_m: float, mass_kg: float, vertical: float, residual_m_s2: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """From this height to touchdown along the speed profile: the duration of each of its intervals, the
        lean's reach (tilt limit times the vertical specific force) and the push over each (N x 2): eq. 20's
        wind push at the interval's fall, plus the residual the accelerometers say the model misses."""
        margin = self.params["GDN_DECK_MARGIN"]
        heights = np.linspace(height_m, 0.0, TERMINAL_POINTS)
        speeds = self.speed_profile_array_m_s(heights + margin, mass_kg)
        reach = np.array([math.tan(float(limit)) for limit in self.tilt_limit_array_rad(heights)]) * vertical
        dt = -np.diff(heights) * 2.0 / (speeds[1:] + speeds[:-1])
        mid_alt = 0.5 * (heights[1:] + heights[:-1]) + self.model.x_cm_m(mass_kg)
        mid_fall, masses = 0.5 * (speeds[1:] + speeds[:-1]), np.full(len(dt), mass_kg)
        pushed, slope = self._crossflow(mid_alt, mid_fall, masses)
        # The lean into the wind buys its thrust's share less the push it adds (eq. 20 across the flow).
        effective = np.clip(1.0 - slope / vertical, 0.0, 1.0)
        return dt, 0.5 * (reach[1:] + reach[:-1]) * effective, pushed + np.asarray(residual_m_s2, dtype=float)[:2]

    def _terminal_reach(
        self, height_m: float, mass_kg: float, vertical: float, residual_m_s2: np.ndarray | None = None
    ) -> tuple[float, float, np.ndarray]:
        """Time to touchdown along the speed profile, the speed change the tilt limit allows over it (its
        integral), and the one the push gives. A floor of TERMINAL_MIN_S on the time, the push's mean and the
        present reach held over it, keeps the law finite at the deck."""
        residual = np.zeros(2) if residual_m_s2 is None else residual_m_s2
        dt, reach, push = self._terminal_profile(height_m, mass_kg, vertical, residual)
        duration = float(dt.sum())
        time_to_go = max(duration, TERMINAL_MIN_S)
        reach_now = math.tan(self.tilt_limit_rad(height_m)) * vertical
        total = max(float((reach * dt).sum()), reach_now * TERMINAL_MIN_S)
        mean_push = (push * dt[:, None]).sum(axis=0) / duration if duration > 0.0 else push[0]
        return time_to_go, total, mean_push * time_to_go

    def gate_handover(self, residual_m_s2: np.ndarray, mass_kg: float) -> tuple[np.ndarray, np.ndarray]:
        """Where the landing plan should leave the stage at the gate, relative to the target, and how fast, for
        the terminal hold to cope with the push it will meet (eq. 20's wind push along the speed profile, plus
        the residual the accelerometers say the model misses). Below the gate the lean's limit shrinks to a
        few degrees: in a 10-12 m/s deck wind the body's crossflow force (1.6-2.1 m/s^2) outgrows the 4.5 deg
        of lean at the deck (about 1 m/s^2), and a stage handed over at rest drifts downwind at 2 m/s by
        touchdown. If the push's speed change over the hold is more than GDN_TERM_SHARE of the lean's reach,
        the stage arrives moving upwind by the excess, and downwind of the target by as far as the hold then
        carries it (the hold spreads its lean over the time left in proportion to the reach)."""
        zero = np.zeros(2)
        residual = np.asarray(residual_m_s2, dtype=float)[:2]
        if not np.all(np.isfinite(residual)):
            return zero, zero
        gate = self.params["GDN_GATE_H_M"]
        speed = self.speed_profile_m_s(gate + self.params["GDN_DECK_MARGIN"], mass_kg)
        vertical = self.vertical_specific_force_m_s2(gate, speed, mass_kg)
        dt, reach, push = self._terminal_profile(gate, mass_kg, vertical, residual)
        gained = (push * dt[:, None]).sum(axis=0)
        size = vector_norm(gained)
        share = self.params["GDN_TERM_SHARE"]
        excess = size - share * float((reach * dt).sum())
        if excess <= 0.0:
            return zero, zero
        direction = gained / size
        # The hold's speed along the push, from -excess at the gate to zero at touchdown.
        along = -excess + np.concatenate(([0.0], np.cumsum(push @ direction * dt - share * reach * dt)))
        travel = float((0.5 * (along[1:] + along[:-1]) * dt).sum())
        return -travel * direction, -excess * direction

    def _lateral_feedback(self, nav: NavState, h: float, vertical: float, tilt_max: float, dt_s: float) -> np.ndarray:
        """Without a plan: position and velocity feedback, turned into a lean through the net lateral force per
        radian of tilt, thrust's share minus the body's normal force. Early in the burn the air wins (the
        stage is pushed away from where its engine points), near the deck the engine does; the sign of the
        gain says which way to lean."""
        p = self.params
        # Near the deck only the horizontal speed matters: the position gain fades out with height.
        position_gain = p["GDN_POS_KP"] * min(1.0, h / p["GDN_POS_FADE_H_M"])
        wanted = position_gain * (self.target_ned_m[:2] - nav.pos_ned_m[:2]) - p["GDN_VEL_KP"] * nav.vel_ned_m_s[:2]
        qbar = 0.5 * air_density_kg_m3(nav.alt_m) * nav.speed_m_s**2
        per_rad = vertical - qbar * self._normal_area_per_rad_m2 / nav.mass_kg
        # A regularised inverse: 1 / gain where the gain is large, easing to no lean at all where thrust and
        # air cancel (the sign changes there, and a plain inverse would throw the stage from side to side).
        feedforward = wanted * per_rad / (per_rad * per_rad + LATERAL_GAIN_SOFT**2)
        # The model's gain is rough (wind, the fins' share): integrate what the accelerometers say is still
        # missing, on the side the gain's sign says, and start over where thrust and air trade places.
        sign = 1.0 if per_rad >= 0.0 else -1.0
        if sign != self._burn_sign:
            self._burn_sign = sign
            self._burn_tilt = np.zeros(2)
        felt = nav.specific_force_ned_m_s2[:2]
        self._burn_tilt = self._burn_tilt + sign * p["GDN_LAT_KI"] * (wanted - felt) * dt_s
        tilt = feedforward + self._burn_tilt
        size = vector_norm(tilt)
        if size > tilt_max:
            tilt *= tilt_max / size
            self._burn_tilt = tilt - feedforward  # anti-windup: the integral holds at the limit
        return tilt

    def _rate_limited(self, axis: np.ndarray, dt_s: float) -> np.ndarray:
        """Turn the commanded axis no faster than GDN_AXIS_RATE: the attitude loop follows, never chases steps."""
        last = self._last_axis
        if last is None:
            self._last_axis = axis
            return axis
        angle = math.acos(max(-1.0, min(1.0, float(axis @ last))))
        step = math.radians(self.params["GDN_AXIS_RATE"]) * dt_s
        if angle > step:
            axis = _unit(last + (axis - last) * (step / angle))
        self._last_axis = axis
        return axis

    def safe(self, nav: NavState) -> GuidanceOutput:
        return GuidanceOutput((0.0, 0.0, -1.0), 0.0, 0, True, True, False)
