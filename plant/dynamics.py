"""6-DOF equations of motion of the variable-mass stage and the fixed-step RK4 integrator.

State (one flat list, laid out by the index constants below): position and velocity in NED, attitude as a
unit quaternion body-to-NED, body rates, mass. Translational motion is integrated in the (flat,
non-rotating, so inertial) NED frame; that is eq. 9-10 written in Earth axes, without the Euler-angle
singularity of eq. 12 (errata). Rotation: Euler's equations with the diagonal inertia of eq. 39; the
inertia-rate and jet-damping terms of a variable-mass body are neglected, as the thesis does.
Mass: eq. 11 with the lit engines' thrust.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from booster.mission import Mission
from plant.atmosphere import AirState, atmosphere_model
from plant.body_aero import BodyAeroModel
from plant.cold_gas import ColdGasModel
from plant.gravity import gravity_m_s2
from plant.grid_fins import GridFinModel
from plant.mass_properties import MassModel

# --- state layout: the one place that knows where each quantity sits --------------------------------------
POS_N, POS_E, POS_D = 0, 1, 2
VEL_N, VEL_E, VEL_D = 3, 4, 5
Q_W, Q_X, Q_Y, Q_Z = 6, 7, 8, 9
RATE_P, RATE_Q, RATE_R = 10, 11, 12
MASS = 13
STATE_SIZE = 14

G0_M_S2 = 9.80665  # standard gravity in eq. 11 (specific impulse), not the local field


@dataclass(frozen=True, slots=True)
class StepInputs:
    """Everything held constant over one physics step (zero-order hold of actuators and wind)."""

    thrust_n: float
    gimbal_pitch_rad: float
    gimbal_yaw_rad: float
    fins_rad: tuple[float, float, float, float]
    fins_deployed: float
    cold_gas: tuple[float, float, float, float]
    wrench_b: tuple[float, float, float, float, float, float]  # ideal_wrench force (N) and moment (N m)
    wind_ned_m_s: tuple[float, float, float]
    disturbance_b_n_m: tuple[float, float, float]


@dataclass(frozen=True, slots=True)
class Loads:
    """What the forces look like at one state: for sensors, the truth log and the tests."""

    air: AirState
    gravity_m_s2: float
    alpha_rad: float  # atan2(w, u) of the air-relative velocity, full range
    beta_rad: float
    airspeed_m_s: float
    mach: float
    dynamic_pressure_pa: float
    specific_force_b_m_s2: tuple[float, float, float]  # non-gravitational force / mass, body axes
    force_b_n: tuple[float, float, float]  # non-gravitational
    moment_b_n_m: tuple[float, float, float]
    x_cm_m: float


class RigidBodyModel:
    """Forces, moments and the state derivative; pure functions of (state, inputs)."""

    def __init__(self, mission: Mission) -> None:
        vehicle, env = mission.vehicle, mission.environment
        self._atmosphere = atmosphere_model(env.atmosphere)
        self._aero_on = env.aerodynamics
        self._g_surface = env.gravity_surface_m_s2
        self._earth_radius = env.earth_radius_m
        self.mass_model = MassModel(vehicle)
        self._body_aero = BodyAeroModel(vehicle.aero)
        self._fins = GridFinModel(vehicle.grid_fins)
        self._cold_gas = ColdGasModel(vehicle.cold_gas)
        self._x_engine_m = vehicle.engines.x_m
        self._mdot_per_n = 1.0 / (G0_M_S2 * vehicle.engines.isp_s)
        self._dry_mass_kg = vehicle.dry_mass_kg

    def air(self, alt_m: float) -> AirState:
        return self._atmosphere(alt_m)

    def derivative(self, y: list[float], inp: StepInputs) -> list[float]:
        return self._terms(y, inp, want_loads=False)[0]

    def loads(self, y: list[float], inp: StepInputs) -> Loads:
        loads = self._terms(y, inp, want_loads=True)[1]
        assert loads is not None
        return loads

    def _terms(self, y: list[float], inp: StepInputs, want_loads: bool) -> tuple[list[float], Loads | None]:
        _, _, pd, vn, ve, vd, qw, qx, qy, qz, p, q, r, m = y
        # Body-to-NED rotation from the quaternion (normalised by the integrator after each step).
        r00 = 1.0 - 2.0 * (qy * qy + qz * qz)
        r01 = 2.0 * (qx * qy - qw * qz)
        r02 = 2.0 * (qx * qz + qw * qy)
        r10 = 2.0 * (qx * qy + qw * qz)
        r11 = 1.0 - 2.0 * (qx * qx + qz * qz)
        r12 = 2.0 * (qy * qz - qw * qx)
        r20 = 2.0 * (qx * qz - qw * qy)
        r21 = 2.0 * (qy * qz + qw * qx)
        r22 = 1.0 - 2.0 * (qx * qx + qy * qy)
        alt = -pd
        g = gravity_m_s2(alt, self._g_surface, self._earth_radius)
        mass = m if m > self._dry_mass_kg else self._dry_mass_kg
        mp = self.mass_model.at(mass)
        x_cm = mp.x_cm_m

        fx = fy = fz = 0.0
        mx, my, mz = inp.disturbance_b_n_m
        wfx, wfy, wfz, wmx, wmy, wmz = inp.wrench_b
        fx += wfx
        fy += wfy
        fz += wfz
        mx += wmx
        my += wmy
        mz += wmz

        # Thrust, eq. 19, with the gimbal signed so that positive pitch/yaw angles give positive moments.
        thrust = inp.thrust_n if m > self._dry_mass_kg else 0.0
        if thrust > 0.0:
            cp, sp = math.cos(inp.gimbal_pitch_rad), math.sin(inp.gimbal_pitch_rad)
            cy, sy = math.cos(inp.gimbal_yaw_rad), math.sin(inp.gimbal_yaw_rad)
            tx, ty, tz = thrust * cp * cy, -thrust * cp * sy, thrust * sp
            arm = self._x_engine_m - x_cm
            fx += tx
            fy += ty
            fz += tz
            my += -arm * tz
            mz += arm * ty

        # Cold gas, eq. 24.
        g1z, g1y, g2z, g2y = inp.cold_gas
        if g1z != 0.0 or g1y != 0.0 or g2z != 0.0 or g2y != 0.0:
            cfx, cfy, cfz, cmx, cmy, cmz = self._cold_gas.wrench(g1z, g1y, g2z, g2y, x_cm)
            fx += cfx
            fy += cfy
            fz += cfz
            mx += cmx
            my += cmy
            mz += cmz

        # Air-relative velocity in body axes: v_b = R^T (v - wind).
        wn, we, wd = inp.wind_ned_m_s
        an, ae, ad = vn - wn, ve - we, vd - wd
        u = r00 * an + r10 * ae + r20 * ad
        v = r01 * an + r11 * ae + r21 * ad
        w = r02 * an + r12 * ae + r22 * ad
        air: AirState | None = None
        if self._aero_on or want_loads:
            air = self._atmosphere(alt)
        if self._aero_on and air is not None:
            afx, afy, afz, amx, amy, amz = self._body_aero.wrench(u, v, w, air.density_kg_m3, x_cm)
            fx += afx
            fy += afy
            fz += afz
            mx += amx
            my += amy
            mz += amz
            if inp.fins_deployed > 0.0:
                gfx, gfy, gfz, gmx, gmy, gmz = self._fins.wrench(
                    u,
                    v,
                    w,
                    inp.fins_rad,
                    inp.fins_deployed,
                    air.density_kg_m3,
                    air.dynamic_viscosity_pa_s,
                    air.speed_of_sound_m_s,
                    x_cm,
                )
                fx += gfx
                fy += gfy
                fz += gfz
                mx += gmx
                my += gmy
                mz += gmz

        inv_m = 1.0 / mass
        # Translational: NED acceleration = R F_b / m + gravity (down).
        acc_n = (r00 * fx + r01 * fy + r02 * fz) * inv_m
        acc_e = (r10 * fx + r11 * fy + r12 * fz) * inv_m
        acc_d = (r20 * fx + r21 * fy + r22 * fz) * inv_m + g
        # Rotational: I w_dot = M - w x (I w), diagonal inertia with Iyy = Izz.
        ixx, iyy = mp.ixx_kg_m2, mp.iyy_kg_m2
        izz = iyy
        p_dot = (mx - (izz - iyy) * q * r) / ixx
        q_dot = (my - (ixx - izz) * p * r) / iyy
        r_dot = (mz - (iyy - ixx) * p * q) / izz
        # Quaternion kinematics: q_dot = 0.5 q (x) (0, omega).
        dqw = 0.5 * (-qx * p - qy * q - qz * r)
        dqx = 0.5 * (qw * p + qy * r - qz * q)
        dqy = 0.5 * (qw * q - qx * r + qz * p)
        dqz = 0.5 * (qw * r + qx * q - qy * p)
        m_dot = -thrust * self._mdot_per_n
        dy = [vn, ve, vd, acc_n, acc_e, acc_d, dqw, dqx, dqy, dqz, p_dot, q_dot, r_dot, m_dot]
        if not want_loads:
            return dy, None
        assert air is not None
        airspeed = math.sqrt(u * u + v * v + w * w)
        loads = Loads(
            air=air,
            gravity_m_s2=g,
            alpha_rad=math.atan2(w, u),
            beta_rad=math.asin(max(-1.0, min(1.0, v / airspeed))) if airspeed > 0.0 else 0.0,
            airspeed_m_s=airspeed,
            mach=airspeed / air.speed_of_sound_m_s,
            dynamic_pressure_pa=0.5 * air.density_kg_m3 * airspeed * airspeed,
            specific_force_b_m_s2=(fx * inv_m, fy * inv_m, fz * inv_m),
            force_b_n=(fx, fy, fz),
            moment_b_n_m=(mx, my, mz),
            x_cm_m=x_cm,
        )
        return dy, loads


def normalise_quaternion(y: list[float]) -> None:
    n = math.sqrt(y[Q_W] ** 2 + y[Q_X] ** 2 + y[Q_Y] ** 2 + y[Q_Z] ** 2)
    y[Q_W] /= n
    y[Q_X] /= n
    y[Q_Y] /= n
    y[Q_Z] /= n


def rk4_step(model: RigidBodyModel, y: list[float], inp: StepInputs, h: float) -> list[float]:
    """Classic fourth-order Runge-Kutta over one step, the quaternion renormalised at the end."""
    f = model.derivative
    k1 = f(y, inp)
    half = 0.5 * h
    k2 = f([a + half * b for a, b in zip(y, k1, strict=True)], inp)
    k3 = f([a + half * b for a, b in zip(y, k2, strict=True)], inp)
    k4 = f([a + h * b for a, b in zip(y, k3, strict=True)], inp)
    sixth = h / 6.0
    out = [a + sixth * (b1 + 2.0 * b2 + 2.0 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4, strict=True)]
    normalise_quaternion(out)
    return out
