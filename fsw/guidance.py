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

    @property
    def alt_m(self) -> float:
        return -float(self.pos_ned_m[2])

    @property
    def speed_m_s(self) -> float:
        return float(np.linalg.norm(self.vel_ned_m_s))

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
def predict_impact(model: VehicleModel, nav: NavState, fins_out: bool, dt_s: float = 0.5) -> np.ndarray:
    """Where a coasting stage meets the deck: point mass, gravity and the axial drag of an engines-first stage
    in the FSW's exponential atmosphere. Heun's method; a few hundred steps."""
    cd_area = model.axial_drag_area_m2 + (4.0 * FIN_AXIAL_COEFFICIENT * model.fin_area_m2 if fins_out else 0.0)
    k = 0.5 * cd_area / nav.mass_kg
    p = nav.pos_ned_m.astype(float).copy()
    v = nav.vel_ned_m_s.astype(float).copy()

    def accel(p_: np.ndarray, v_: np.ndarray) -> np.ndarray:
        alt = -float(p_[2])
        drag = -k * air_density_kg_m3(alt) * float(np.linalg.norm(v_)) * v_
        return drag + np.array([0.0, 0.0, model.gravity_m_s2(alt)])

    for _ in range(4000):
        a0 = accel(p, v)
        p1, v1 = p + v * dt_s, v + a0 * dt_s
        a1 = accel(p1, v1)
        p_next = p + 0.5 * (v + v1) * dt_s
        v_next = v + 0.5 * (a0 + a1) * dt_s
        if p_next[2] >= 0.0:
            fraction = -p[2] / (p_next[2] - p[2]) if p_next[2] != p[2] else 1.0
            return p + (p_next - p) * fraction
        p, v = p_next, v_next
    return p


def along_track(heading_rad: float, horizontal: np.ndarray) -> float:
    return float(horizontal[0] * math.cos(heading_rad) + horizontal[1] * math.sin(heading_rad))


# --- per mode ----------------------------------------------------------------------------------------------
class Guidance:
    def __init__(self, model: VehicleModel, params: ParamStore) -> None:
        self.model = model
        self.params = params
        self.target_ned_m = np.zeros(3)
        self.impact_ned_m: np.ndarray | None = None  # last prediction (updated at the predictor's rate)

    def update_impact(self, nav: NavState, fins_out: bool) -> np.ndarray:
        self.impact_ned_m = predict_impact(self.model, nav, fins_out)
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

    def aero_descent(self, nav: NavState) -> GuidanceOutput:
        axis = retrograde(nav)
        error = self.impact_error_m()
        miss_km = float(np.linalg.norm(error)) / 1000.0
        aoa = math.radians(min(self.params["GDN_AERO_K"] * miss_km, self.params["GDN_AERO_MAXAOA"]))
        if aoa > 0.0 and miss_km > 0.0:
            e = np.array([error[0], error[1], 0.0]) / (miss_km * 1000.0)
            e_perp = e - float(e @ axis) * axis  # the part of the wanted push across the flow
            if float(np.linalg.norm(e_perp)) > 1e-6:
                axis = _unit(axis - math.tan(aoa) * _unit(e_perp))
        return GuidanceOutput(_vec3(axis), 0.0, 0, True, False, True)

    def speed_profile_m_s(self, height_m: float) -> float:
        """Descent speed the landing burn tracks: v^2 = v_td^2 + 2 a h."""
        p = self.params
        return math.sqrt(p["GDN_TD_VEL"] ** 2 + 2.0 * p["GDN_LAND_ACC"] * max(height_m, 0.0))

    def ignition_due(self, nav: NavState) -> bool:
        """The fall reaches the speed profile at the height it will be at once the engine has lit."""
        v_down = max(float(nav.vel_ned_m_s[2]), 0.0)
        height_at_light = nav.feet_height_m() - v_down * self.model.ignition_delay_s
        return v_down >= self.speed_profile_m_s(height_at_light)

    def drag_n(self, nav: NavState) -> float:
        """Axial drag of the engines-first stage with its fins out, from the FSW's model."""
        cd_area = self.model.axial_drag_area_m2 + 4.0 * FIN_AXIAL_COEFFICIENT * self.model.fin_area_m2
        return 0.5 * air_density_kg_m3(nav.alt_m) * nav.speed_m_s**2 * cd_area

    def landing_burn(self, nav: NavState, legs: bool) -> GuidanceOutput:
        p = self.params
        h = max(nav.feet_height_m(), 0.0)
        v_ref = self.speed_profile_m_s(h)
        v_down = float(nav.vel_ned_m_s[2])
        a_up = p["GDN_LAND_ACC"] + p["GDN_VZ_KP"] * (v_down - v_ref)
        g = self.model.gravity_m_s2(nav.alt_m)
        # Thrust supplies what drag does not: the vertical specific force wanted, less the drag's share.
        vertical = max(g + a_up - self.drag_n(nav) / nav.mass_kg, 0.2 * g)
        horizontal = (
            p["GDN_POS_KP"] * (self.target_ned_m[:2] - nav.pos_ned_m[:2]) - p["GDN_VEL_KP"] * nav.vel_ned_m_s[:2]
        )
        tilt_max = math.radians(p["GDN_FINAL_TILT"] if h < p["GDN_FINAL_H_M"] else p["GDN_MAX_TILT"])
        limit = vertical * math.tan(tilt_max)
        size = float(np.linalg.norm(horizontal))
        if size > limit:
            horizontal = horizontal * (limit / size)
        accel = np.array([horizontal[0], horizontal[1], -vertical])
        thrust = nav.mass_kg * float(np.linalg.norm(accel))
        return GuidanceOutput(_vec3(_unit(accel)), thrust, 1, True, legs, True)

    def safe(self, nav: NavState) -> GuidanceOutput:
        return GuidanceOutput((0.0, 0.0, -1.0), 0.0, 0, True, True, False)
