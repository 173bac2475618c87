"""Guidance: what the stage should do in each mode, from the estimated state.

- Flip and coast: the stage axis retrograde (engines leading), by cold gas above the atmosphere.
- Entry burn: retrograde thrust on the entry engines until the drag-aware impact prediction reaches the target.
- Aero descent: engines-first, with an angle of attack that moves the predicted impact point onto the target.
  The normal force opposes the body's crossflow, so tilting the nose towards -e pushes the stage towards e.
- Landing burn: ignition when the stopping distance at the reference deceleration (with margin and the
  ignition delay) reaches the height of the feet; then a speed-against-height profile v(h)^2 = v_td^2 + 2 a h
  that a stage which cannot hover can follow (its deceleration stays between the throttle floor and full
  thrust), and horizontal position and velocity feedback through the tilt of the thrust, limited near the deck.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from booster.frames import Vec3
from fsw.params import ParamStore
from fsw.vehicle_model import VehicleModel, air_density_kg_m3

LIFT_JOIN_DEG = 15.0  # the vehicle's lift ramp below eq. 20's range (the plant reads the file the same way)
LANDING_THRUST_MARGIN = 0.8  # of one engine's full-thrust deceleration, kept for the feedback
LATERAL_GAIN_SOFT = 8.0  # m/s^2 per rad: below this net lateral gain the landing burn hardly leans
FIN_AXIAL_COEFFICIENT = 0.2  # eq. 28: pressure + interference drag of one fin, the skin friction aside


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

    @property
    def alt_m(self) -> float:
        return -float(self.pos_ned_m[2])

    @property
    def speed_m_s(self) -> float:
        v = self.vel_ned_m_s
        return math.sqrt(float(v @ v))

    def feet_height_m(self) -> float:
        """Height of the base above the deck, the stage taken as upright (what matters near the deck)."""
        return self.alt_m - self.x_cm_m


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


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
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


def predict_impact(model: VehicleModel, nav: NavState, fins_out: bool, dt_s: float = 0.5) -> Impact:
    """Where, how fast and in how long a coasting stage meets the deck: point mass, gravity and the axial drag
    of an engines-first stage in the FSW's exponential atmosphere. Heun's method; a few hundred steps."""
    cd_area = model.axial_drag_area_m2 + (4.0 * FIN_AXIAL_COEFFICIENT * model.fin_area_m2 if fins_out else 0.0)
    k = 0.5 * cd_area / nav.mass_kg
    p = nav.pos_ned_m.astype(float).copy()
    v = nav.vel_ned_m_s.astype(float).copy()

    def accel(p_: np.ndarray, v_: np.ndarray) -> np.ndarray:
        alt = -float(p_[2])
        speed = math.sqrt(float(v_ @ v_))
        drag = -k * air_density_kg_m3(alt) * speed * v_
        return drag + np.array([0.0, 0.0, model.gravity_m_s2(alt)])

    for step in range(4000):
        a0 = accel(p, v)
        p1, v1 = p + v * dt_s, v + a0 * dt_s
        a1 = accel(p1, v1)
        p_next = p + 0.5 * (v + v1) * dt_s
        v_next = v + 0.5 * (a0 + a1) * dt_s
        if p_next[2] >= 0.0:
            fraction = -p[2] / (p_next[2] - p[2]) if p_next[2] != p[2] else 1.0
            return Impact(p + (p_next - p) * fraction, v + (v_next - v) * fraction, (step + fraction) * dt_s)
        p, v = p_next, v_next
    return Impact(p, v, 4000 * dt_s)


def along_track(heading_rad: float, horizontal: np.ndarray) -> float:
    return float(horizontal[0] * math.cos(heading_rad) + horizontal[1] * math.sin(heading_rad))


# --- per mode ----------------------------------------------------------------------------------------------
class Guidance:
    def __init__(self, model: VehicleModel, params: ParamStore) -> None:
        self.model = model
        self.params = params
        self.target_ned_m = np.zeros(3)
        self.impact_ned_m: np.ndarray | None = None  # last prediction (updated at the predictor's rate)
        self.time_to_go_s = math.inf
        self.impact_vel_ned_m_s = np.zeros(3)
        self._last_axis: np.ndarray | None = None
        self._burn_tilt = np.zeros(2)
        self._burn_sign = 0.0
        self._predicted_at_s = 0.0
        self._tilt = np.zeros(2)  # aero steering: nose offset from retrograde, horizontal NED (tan of angle)
        # Body normal force per radian of angle of attack near axial flow (per unit dynamic pressure): the
        # lift ramp's slope below eq. 20's range plus CD0 (the vehicle file's coefficients).
        aero = model.body_aero
        join = math.radians(LIFT_JOIN_DEG)
        self._normal_area_per_rad_m2 = (
            (aero.cl0 + aero.cl_alpha_per_rad * join) / join + aero.cd0
        ) * aero.reference_area_m2

    def update_impact(self, nav: NavState, fins_out: bool) -> np.ndarray:
        impact = predict_impact(self.model, nav, fins_out)
        self.impact_ned_m, self.time_to_go_s = impact.pos_ned_m, impact.time_to_go_s
        self.impact_vel_ned_m_s = impact.vel_ned_m_s
        self._predicted_at_s = nav.t_s
        return self.impact_ned_m

    def impact_error_m(self) -> np.ndarray:
        """Target minus predicted impact, horizontal (zero before any prediction)."""
        if self.impact_ned_m is None:
            return np.zeros(2)
        return self.target_ned_m[:2] - self.impact_ned_m[:2]

    def coast(self, nav: NavState) -> GuidanceOutput:
        return GuidanceOutput(_vec3(retrograde(nav)), 0.0, 0, False, False, True)

    def entry_burn(self, nav: NavState) -> GuidanceOutput:
        engines = int(self.params["GDN_ENTRY_ENG"])
        engines = 3 if engines >= 2 else 1
        thrust = engines * self.model.thrust_per_engine_n
        return GuidanceOutput(_vec3(retrograde(nav)), thrust, engines, True, False, True)

    def aero_descent(self, nav: NavState, dt_s: float) -> GuidanceOutput:
        """Steer the predicted impact onto the target, arriving with no sideways speed: the zero-effort-miss and
        zero-effort-velocity law a = 6 ZEM / t^2 - 2 ZEV / t (times GDN_AERO_K), over the time to go to the
        ignition, from the drag-aware prediction. It is compared with the acceleration the accelerometers feel, and the
        nose's tilt from retrograde is integrated on the difference: the loop finds the angle of attack the
        air really needs, wind included, without a model of either. Tilting the nose towards -e pushes
        the stage towards e (the normal force opposes the crossflow)."""
        p = self.params
        axis = retrograde(nav)
        error = self.impact_error_m()
        miss_m = float(np.linalg.norm(error))
        t_go = max(self.time_to_go_s - (nav.t_s - self._predicted_at_s), 5.0)
        zev = -self.impact_vel_ned_m_s[:2]
        wanted = p["GDN_AERO_K"] * (6.0 * error / (t_go * t_go) + 2.0 * zev / t_go)
        size = float(np.linalg.norm(wanted))
        if size > p["GDN_AERO_MAXACC"]:
            wanted *= p["GDN_AERO_MAXACC"] / size
        # Only the push across the flow is the steering's: the drag along it is in the prediction already.
        along = -axis
        wanted_3 = np.array([wanted[0], wanted[1], 0.0])
        wanted_3 -= float(wanted_3 @ along) * along
        felt_3 = nav.specific_force_ned_m_s2 - float(nav.specific_force_ned_m_s2 @ along) * along
        if miss_m > 0.0 and self.impact_ned_m is not None:
            self._tilt = self._tilt - p["GDN_AERO_KI"] * (wanted_3 - felt_3)[:2] * dt_s
        limit = math.tan(math.radians(p["GDN_AERO_MAXAOA"]))
        norm = float(np.linalg.norm(self._tilt))
        if norm > limit:
            self._tilt *= limit / norm
        axis = _unit(axis + np.array([self._tilt[0], self._tilt[1], 0.0]))
        return GuidanceOutput(_vec3(axis), 0.0, 0, True, False, True)

    def reset_steering(self) -> None:
        self._tilt = np.zeros(2)
        self._last_axis = None

    def final_deceleration_m_s2(self, mass_kg: float) -> float:
        """The gentle last part of the profile: never below what the throttle floor gives (with margin), or
        a stage that cannot hover would stop above the deck."""
        floor = self.model.min_throttle * self.model.thrust_per_engine_n / mass_kg - self.model.gravity_m_s2(0.0)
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
        p = self.params
        h = max(height_m, 0.0)
        blend = p["GDN_BLEND_H_M"]
        a_final = self.final_deceleration_m_s2(mass_kg)
        a_ref = max(self.reference_deceleration_m_s2(mass_kg), a_final)
        low = min(h, blend)
        v_sq = p["GDN_TD_VEL"] ** 2 + 2.0 * a_final * low + (a_ref - a_final) * low * low / blend
        v_sq += 2.0 * a_ref * max(h - blend, 0.0)
        return math.sqrt(v_sq)

    def ignition_due(self, nav: NavState) -> bool:
        """The fall reaches the speed profile at the height it will be at once the engine has lit."""
        v_down = max(float(nav.vel_ned_m_s[2]), 0.0)
        height_at_light = nav.feet_height_m() - v_down * self.model.ignition_delay_s
        return v_down >= self.speed_profile_m_s(height_at_light, nav.mass_kg)

    def drag_n(self, nav: NavState) -> float:
        """Axial drag of the engines-first stage with its fins out, from the FSW's model."""
        cd_area = self.model.axial_drag_area_m2 + 4.0 * FIN_AXIAL_COEFFICIENT * self.model.fin_area_m2
        return 0.5 * air_density_kg_m3(nav.alt_m) * nav.speed_m_s**2 * cd_area

    def landing_burn(self, nav: NavState, legs: bool, dt_s: float) -> GuidanceOutput:
        """Vertical: track the speed profile. Horizontal: position and velocity feedback, turned into a tilt of
        the stage through the net lateral force per radian of tilt, thrust's share minus the body's normal
        force. Early in the burn the air wins (the stage is pushed away from where its engine points), near
        the deck the engine does; the sign of the gain says which way to lean."""
        p = self.params
        h = max(nav.feet_height_m(), 0.0)
        v_ref = self.speed_profile_m_s(h, nav.mass_kg)
        v_down = float(nav.vel_ned_m_s[2])
        a_up = self.profile_deceleration_m_s2(h, nav.mass_kg) + p["GDN_VZ_KP"] * (v_down - v_ref)
        g = self.model.gravity_m_s2(nav.alt_m)
        # Thrust supplies what drag does not: the vertical specific force wanted, less the drag's share.
        vertical = max(g + a_up - self.drag_n(nav) / nav.mass_kg, 0.2 * g)
        # Near the deck only the horizontal speed matters: the position gain fades out with height.
        position_gain = p["GDN_POS_KP"] * min(1.0, h / p["GDN_POS_FADE_H_M"])
        wanted = position_gain * (self.target_ned_m[:2] - nav.pos_ned_m[:2]) - p["GDN_VEL_KP"] * nav.vel_ned_m_s[:2]
        qbar = 0.5 * air_density_kg_m3(nav.alt_m) * nav.speed_m_s**2
        per_rad = vertical - qbar * self._normal_area_per_rad_m2 / nav.mass_kg
        # The lean allowed shrinks with height, so the stage is upright and still before the legs touch.
        share = min(1.0, h / p["GDN_TILT_H_M"])
        tilt_max = math.tan(math.radians(p["GDN_FINAL_TILT"] + (p["GDN_MAX_TILT"] - p["GDN_FINAL_TILT"]) * share))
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
        size = float(np.linalg.norm(tilt))
        if size > tilt_max:
            tilt *= tilt_max / size
            self._burn_tilt = tilt - feedforward  # anti-windup: the integral holds at the limit
        # Lean from the vertical, not from retrograde: slow near the deck, retrograde swings with every
        # metre per second of sideways speed.
        axis = self._rate_limited(_unit(np.array([tilt[0], tilt[1], -1.0])), dt_s)
        thrust = nav.mass_kg * vertical / max(-float(axis[2]), 0.5)
        return GuidanceOutput(_vec3(axis), thrust, 1, True, legs, True)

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
