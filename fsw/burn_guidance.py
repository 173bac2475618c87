"""The landing burn flown from the 3-D convex problem (fsw/powered_descent.py), when GDN_PDG is 1.

- Ignition: the problem's fuel-optimal burn for a stage that cannot hover is a coast, then its ceiling
  (GDN_PDG_CEIL of full thrust, the rest kept for the feedback). The braking curve of that ceiling, with the
  FSW's drag and the mass now, says when: a falling stage lights when its speed reaches the curve at the height
  where its engine will have lit (the ignition delay's fall taken off). The curve also gives the burn's length,
  so the end time is fixed at ignition, and from then on the horizon only shrinks.
- The burn: the 3-D QP from the estimate to the aim (over the target at the low gate, at the speed profile's
  speed there), re-solved at the planner's rate, linearised about the last plan (the braking curve before
  the first). The vertical channel flies the plan's thrust plus a gain on the speed off the plan's speed at
  this height; the horizontal flies the plan's lean. Below the gate the terminal phase of fsw/guidance.py
  takes over, as with the speed profile.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from booster.frames import rotation_matrix
from fsw.landing_planner import PLAN_MIN_TIME_TO_GO_S, DescentNodes
from fsw.powered_descent import (
    BrakingCurve,
    BurnPlan,
    BurnReference,
    BurnWeights,
    PoweredDescentQP,
    braking_curve,
    even_burn,
)
from fsw.vehicle_model import air_density_kg_m3

if TYPE_CHECKING:
    from fsw.guidance import Guidance, NavState

CURVE_TOP_MARGIN_M = 500.0  # the braking curve reaches this far above the highest ignition allowed
VERTICAL_MISS_RETIME = 2.0  # m and m/s the plan misses the aim's height and speed by before it is re-timed


class BurnGuidance:
    """The ignition and the burn from the 3-D problem; `Guidance` owns one and asks it when GDN_PDG is set."""

    def __init__(self, guidance: Guidance) -> None:
        self.g = guidance
        self.qp = PoweredDescentQP(int(guidance.params["GDN_PLAN_N"]), self.weights())
        self.curve: BrakingCurve | None = None
        self.end_time_s: float | None = None  # fixed at ignition
        self.plan: BurnPlan | None = None
        self.solves = 0
        self.solve_times_s: list[float] = []
        self.retimed = 0
        self._up_last = 0.0  # the upward specific force commanded last

    def weights(self) -> BurnWeights:
        p = self.g.params
        return BurnWeights(
            fuel=1.0,
            up_effort=1.0,
            up_change=0.05,
            lean_effort=1.0,
            lean_change=p["GDN_PLAN_WJERK"],
            # Horizontally the lateral plan's touchdown weights: an exact aim there would steer hard where the air's
            # share of the lean (and its sign) is least sure. Vertically the aim is exact.
            end_linear=(0.0, 0.0, p["GDN_PDG_WEND"], 0.0, 0.0, p["GDN_PDG_WEND"]),
            end_quadratic=(0.0, 0.0, p["GDN_PDG_WEND"], 0.0, 0.0, p["GDN_PDG_WEND"]),
            position=p["GDN_PLAN_WPOS"],
            settle_s=p["GDN_PLAN_SETTLE"],
            settle_position=p["GDN_PLAN_WTPOS"],
            settle_velocity=p["GDN_PLAN_WTVEL"],
            end_lean=p["GDN_PLAN_WTLEAN"],
            end_up=p["GDN_PDG_WEND"],
            glide_slack=1000.0,
            lean_untrusted=p["GDN_PLAN_WUNTR"],
            trusted=p["GDN_PLAN_CMIN"],
        )

    def params_changed(self) -> None:
        if int(self.g.params["GDN_PLAN_N"]) != self.qp.steps:
            self.qp = PoweredDescentQP(int(self.g.params["GDN_PLAN_N"]), self.weights())
            self.plan = None
        else:
            self.qp.weights = self.weights()

    # --- the flight condition ----------------------------------------------------------------------------
    def _gate_m(self) -> float:
        return self.g.params["GDN_GATE_H_M"]

    def _aim_speed_m_s(self, mass_kg: float) -> float:
        """The speed profile's speed at the gate: below it the terminal phase flies that profile."""
        return self.g.speed_profile_m_s(self._gate_m() + self.g.params["GDN_DECK_MARGIN"], mass_kg)

    def _drag_per_m(self, height_above_aim_m: float, mass_kg: float) -> float:
        """k of the axial drag k v^2 per unit mass, at a height above the aim."""
        model = self.g.model
        cd_area = model.drag_area_m2(fins_out=True)  # the fins stay out through the burn
        alt = height_above_aim_m + self._gate_m() + model.x_cm_m(mass_kg)
        return 0.5 * self.g.drag_scale * cd_area * air_density_kg_m3(alt) / mass_kg

    def ceiling_m_s2(self, mass_kg: float) -> float:
        return self.g.params["GDN_PDG_CEIL"] * self.g.model.thrust_per_engine_n / mass_kg

    def update_curve(self, nav: NavState) -> BrakingCurve:
        """The ceiling's braking curve for the mass and drag of now (the predictor's rate)."""
        mass = nav.mass_kg
        top = self.g.params["SEQ_LAND_MAX_ALT"] + CURVE_TOP_MARGIN_M
        self.curve = braking_curve(
            self._aim_speed_m_s(mass),
            top,
            self.ceiling_m_s2(mass),
            self.g.model.gravity_m_s2(0.0),
            lambda h: self._drag_per_m(h, mass),
        )
        return self.curve

    def ignition_margin_m_s(self, feet_height_m: float, v_down_m_s: float, mass_kg: float) -> float:
        """How much faster the fall is than the braking curve where the engine will have lit (> 0: light)."""
        curve = self.curve
        if curve is None:
            return -1.0
        v_down = max(v_down_m_s, 0.0)
        height_at_light = feet_height_m - v_down * self.g.model.ignition_delay_s - self._gate_m()
        return v_down - curve.speed_at(height_at_light)

    # --- the burn -----------------------------------------------------------------------------------------
    def time_to_go_s(self, nav: NavState, unlit_s: float) -> float:
        """To the aim, by the even burn from where the engine will have lit (`unlit_s` from now): the burn the
        vertical channel's effort weight prefers. Re-found at every solve, so the horizon shrinks as the burn
        follows its plan and moves only as far as the stage strays from it."""
        model, mass = self.g.model, nav.mass_kg
        v_down = max(float(nav.vel_ned_m_s[2]), 0.0)
        light = nav.feet_height_m() - v_down * unlit_s - self._gate_m()
        bounds = (model.floor_thrust_n / mass, model.thrust_per_engine_n / mass)
        burn = even_burn(
            light,
            v_down,
            self._aim_speed_m_s(mass),
            model.gravity_m_s2(nav.alt_m),
            lambda h: self._drag_per_m(h, mass),
            bounds,
        )
        return unlit_s + burn.time_s

    def solve(self, nav: NavState, unlit_s: float, lean_now_m_s2: np.ndarray, lean_last_m_s2: np.ndarray) -> None:
        """Re-solve from the estimate (the planner's rate)."""
        if nav.feet_height_m() <= self._gate_m() or (
            self.end_time_s is not None and self.end_time_s - nav.t_s <= PLAN_MIN_TIME_TO_GO_S
        ):
            return  # the last second to the gate flies the plan already made
        plan = self.plan
        if self.end_time_s is None:
            self._up_last = self.ceiling_m_s2(nav.mass_kg)
            self.end_time_s = nav.t_s + self.time_to_go_s(nav, unlit_s)
        elif plan is not None and plan.ok and plan.vertical_miss > VERTICAL_MISS_RETIME:
            # The stage strayed from the plan so far that its end time is out of reach: the even burn's again.
            self.end_time_s = nav.t_s + self.time_to_go_s(nav, unlit_s)
            self.retimed += 1
        t_go = self.end_time_s - nav.t_s
        ref, nodes = self.reference(nav, t_go, unlit_s)
        target = self.g.target_ned_m
        height = nav.feet_height_m() - self._gate_m()
        pos = np.array([nav.pos_ned_m[0] - target[0], nav.pos_ned_m[1] - target[1], -height])
        u_prev = np.array([lean_last_m_s2[0], lean_last_m_s2[1], self._up_last])
        guess = None if self.plan is not None else self._guess(nav, pos, t_go)
        disturbance = self._disturbance(nav, nodes)
        plan = self.qp.solve(nav.t_s, pos, nav.vel_ned_m_s, lean_now_m_s2, u_prev, ref, disturbance, guess)
        self.solves += 1
        if plan.ok:
            self.solve_times_s.append(plan.solve_time_s)
            self.plan = plan

    def _reference_path(self, nav: NavState, times_s: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Height above the aim, speed and upward specific force expected at these times: along the last plan,
        or along the braking curve before there is one."""
        plan = self.plan
        if plan is not None and plan.ok:
            node_t = plan.t0_s + plan.dt_s * np.arange(len(plan.states))
            heights = np.interp(times_s, node_t, -plan.states[:, 2])
            speeds = np.interp(times_s, node_t, np.linalg.norm(plan.states[:, 3:6], axis=1))
            ups = np.array([float(plan.input_at(float(t))[2]) for t in times_s])
            return heights, speeds, ups
        curve = self.curve if self.curve is not None else self.update_curve(nav)
        assert self.end_time_s is not None
        to_go = np.maximum(self.end_time_s - times_s, 0.0)
        heights = np.interp(to_go, curve.time_to_aim_s, curve.height_m)
        speeds = np.interp(to_go, curve.time_to_aim_s, curve.speed_m_s)
        return heights, speeds, np.full(len(times_s), self.ceiling_m_s2(nav.mass_kg))

    def _guess(self, nav: NavState, pos_rel_m: np.ndarray, t_go_s: float) -> tuple[np.ndarray, np.ndarray]:
        """A first iterate along the braking curve, the horizontal offset and speed fading linearly to zero."""
        n = self.qp.steps
        node_t = nav.t_s + t_go_s / n * np.arange(n + 1)
        heights, speeds, ups = self._reference_path(nav, node_t)
        fade = 1.0 - np.arange(n + 1) / n
        states = np.zeros((n + 1, 8))
        states[:, 0:2] = np.outer(fade, pos_rel_m[:2])
        states[:, 2] = -heights
        states[:, 3:5] = np.outer(fade, nav.vel_ned_m_s[:2])
        states[:, 5] = speeds
        inputs = np.zeros((n, 3))
        inputs[:, 2] = ups[:n]
        return states, inputs

    def reference(self, nav: NavState, t_go_s: float, unlit_s: float) -> tuple[BurnReference, DescentNodes]:
        g, model, p = self.g, self.g.model, self.g.params
        n = self.qp.steps
        dt = t_go_s / n
        mid_t = nav.t_s + dt * (np.arange(n) + 0.5)
        heights, speeds, ups = self._reference_path(nav, mid_t)
        c = np.empty(n)
        k_h = np.empty(n)
        k_d = np.empty(n)
        up_min = np.empty(n)
        up_max = np.empty(n)
        tilt = np.empty(n)
        rate = np.empty(n)
        up_rate = np.empty(n)
        axis_rate = math.radians(p["GDN_AXIS_RATE"])
        full = model.thrust_per_engine_n
        m_k = nav.mass_kg
        alts = np.empty(n)
        masses = np.empty(n)
        for k in range(n):
            h, speed, up = float(heights[k]), float(speeds[k]), max(float(ups[k]), 1.0)
            feet = h + self._gate_m()
            alt = feet + model.x_cm_m(m_k)
            alts[k], masses[k] = alt, m_k
            lit = (k + 0.5) * dt >= unlit_s
            c[k], damping = g.lean_effectiveness(alt, speed, up * m_k if lit else 0.0, up * m_k)
            k_h[k] = damping / m_k
            k_d[k] = self._drag_per_m(h, m_k) * speed
            tilt[k] = math.tan(g.tilt_limit_rad(feet))
            up_min[k] = model.floor_thrust_n / m_k if lit else 0.0
            up_max[k] = full / m_k * math.cos(math.atan(tilt[k])) if lit else 0.0
            rate[k] = axis_rate * up
            # The throttle's rate limit; none across the step the engine lights (it starts at its floor).
            started = (k > 0 and (k - 0.5) * dt >= unlit_s) or (k == 0 and unlit_s <= 0.0)
            up_rate[k] = model.throttle_rate_per_s * full / m_k if started else math.inf
            if lit:
                m_k = max(model.dry_mass_kg, m_k - model.mdot_per_n * m_k * up * dt)
        aim_speed = self._aim_speed_m_s(m_k)
        return BurnReference(
            dt_s=dt,
            gravity_m_s2=model.gravity_m_s2(nav.alt_m),
            lean_effectiveness=c,
            damping_h_per_s=k_h,
            damping_d_per_s=k_d,
            up_min_m_s2=up_min,
            up_max_m_s2=up_max,
            tilt_tan=tilt,
            lean_rate_m_s3=rate,
            up_rate_m_s3=up_rate,
            lean_lag_s=p["GDN_PLAN_LAG_S"],
            glide_cot=1.0 / math.tan(math.radians(p["GDN_GLIDE_DEG"])),
            glide_floor_m=p["GDN_GLIDE_FLOOR"],
            end_vel_ned_m_s=np.array([0.0, 0.0, aim_speed]),
            end_up_m_s2=g.vertical_specific_force_m_s2(self._gate_m(), aim_speed, m_k),
        ), DescentNodes(alts, np.asarray(speeds[:n], dtype=float), masses)

    def _disturbance(self, nav: NavState, nodes: DescentNodes) -> np.ndarray:
        """As the lateral planner's: the wind's share follows eq. 20 down the plan, the rest of what the
        accelerometers miss is held. Vertically the drag's measured scale is the model's."""
        horizontal = self.g.planned_disturbance(nav, nodes)
        return np.column_stack((horizontal, np.zeros(len(horizontal))))

    def command(self, nav: NavState, height_m: float) -> tuple[float, np.ndarray] | None:
        """(upward specific force, lean as tan of the tilt per axis) from the plan, or None without one."""
        plan = self.plan
        if plan is None or not plan.ok or height_m <= self._gate_m() or nav.t_s >= plan.end_time_s:
            return None  # past its end the plan holds its last input: the speed profile flies the rest
        u = plan.input_at(nav.t_s)
        v_plan = plan.velocity_at_height(height_m - self._gate_m())
        up = float(u[2]) + self.g.params["GDN_VZ_KP"] * (float(nav.vel_ned_m_s[2]) - v_plan)
        up = max(up, 0.2 * self.g.model.gravity_m_s2(nav.alt_m))
        self._up_last = up
        return up, np.asarray(u[:2], dtype=float) / up


def lean_now_m_s2(nav: NavState, up_m_s2: float) -> np.ndarray:
    """The horizontal thrust specific force the stage's axis gives at this upward one."""
    x_axis = np.array(rotation_matrix(nav.q_wxyz))[:, 0]
    return up_m_s2 * x_axis[:2] / max(-float(x_axis[2]), 0.5)
