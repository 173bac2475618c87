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

import numpy as np

from booster.jit import JIT_ENABLED, kernel
from booster.mission import Mission
from plant.atmosphere import ATMOSPHERE_CODES, AirState, air_by_code, atmosphere_model
from plant.body_aero import BodyAeroModel, BodyAeroParams, body_aero_wrench
from plant.cold_gas import ColdGasModel, ColdGasParams, cold_gas_wrench
from plant.gravity import gravity_m_s2
from plant.grid_fins import GridFinModel, GridFinParams, grid_fin_wrench
from plant.mass_properties import MassModel, MassParams, mass_properties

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


# The model's constants as the kernels take them: (aerodynamics on, atmosphere code, surface gravity, Earth
# radius, dry mass, engine x, mass flow per newton, mass, body-aero, grid-fin and cold-gas parameters).
ModelParams = tuple[
    bool, int, float, float, float, float, float, MassParams, BodyAeroParams, GridFinParams, ColdGasParams
]
# StepInputs as the kernels take them, field by field.
InputsTuple = tuple[
    float,
    float,
    float,
    tuple[float, float, float, float],
    float,
    tuple[float, float, float, float],
    tuple[float, float, float, float, float, float],
    tuple[float, float, float],
    tuple[float, float, float],
]
# The two as numba types, for the kernels exported ahead of time (booster.aot): the sizes are those of the
# parameter tuples the models build (MassParams 6, BodyAeroParams 7, GridFinParams 11, ColdGasParams 3).
INPUTS_TYPE = (
    "Tuple((f8, f8, f8, UniTuple(f8, 4), f8, UniTuple(f8, 4), UniTuple(f8, 6), UniTuple(f8, 3), UniTuple(f8, 3)))"
)
MODEL_TYPE = "Tuple((b1, i8, f8, f8, f8, f8, f8, UniTuple(f8, 6), UniTuple(f8, 7), UniTuple(f8, 11), UniTuple(f8, 3)))"
# What the loads need besides the derivative: the non-gravitational force and moment (body), the body's
# air-relative velocity, x_cm, gravity, and the air (valid when `with_air` was asked for or aerodynamics on).
TermsTuple = tuple[
    float, float, float, float, float, float, float, float, float, float, float, float, float, float, float, float
]


def _packed(inp: StepInputs) -> InputsTuple:
    return (
        inp.thrust_n,
        inp.gimbal_pitch_rad,
        inp.gimbal_yaw_rad,
        inp.fins_rad,
        inp.fins_deployed,
        inp.cold_gas,
        inp.wrench_b,
        inp.wind_ned_m_s,
        inp.disturbance_b_n_m,
    )


# The kernels' state vectors: arrays when compiled; lists of floats as plain Python (BOOSTER_JIT=0), where an
# array's elements would be numpy scalars, each operation on them several times slower than on a float.
if JIT_ENABLED:

    @kernel
    def _new_state() -> np.ndarray:
        return np.empty(STATE_SIZE)

    def _as_state(y: list[float]) -> np.ndarray:
        return np.array(y, dtype=float)

    def _as_list(y: np.ndarray) -> list[float]:
        values: list[float] = y.tolist()
        return values

else:

    def _new_state() -> np.ndarray:
        return [0.0] * STATE_SIZE  # type: ignore[return-value]  # a list stands in for the array

    def _as_state(y: list[float]) -> np.ndarray:
        return list(y)  # type: ignore[return-value]

    def _as_list(y: np.ndarray) -> list[float]:
        return list(y)


@kernel(signature=f"Tuple((f8[::1], UniTuple(f8, 16)))(f8[::1], {INPUTS_TYPE}, {MODEL_TYPE}, b1)")
def terms(y: np.ndarray, inp: InputsTuple, model: ModelParams, with_air: bool) -> tuple[np.ndarray, TermsTuple]:
    """The state derivative and the terms behind it, pure in (state, inputs, model)."""
    aero_on, atmosphere_code, g_surface, earth_radius = model[0], model[1], model[2], model[3]
    dry_mass_kg, x_engine_m, mdot_per_n = model[4], model[5], model[6]
    pd, vn, ve, vd = y[POS_D], y[VEL_N], y[VEL_E], y[VEL_D]
    qw, qx, qy, qz = y[Q_W], y[Q_X], y[Q_Y], y[Q_Z]
    p, q, r, m = y[RATE_P], y[RATE_Q], y[RATE_R], y[MASS]
    thrust_in, gimbal_pitch, gimbal_yaw, fins_rad, fins_deployed, cold_gas, wrench_b, wind, disturbance = inp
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
    g = gravity_m_s2(alt, g_surface, earth_radius)
    mass = m if m > dry_mass_kg else dry_mass_kg
    x_cm, ixx, iyy = mass_properties(model[7], mass)

    mx, my, mz = disturbance
    wfx, wfy, wfz, wmx, wmy, wmz = wrench_b
    fx = 0.0 + wfx
    fy = 0.0 + wfy
    fz = 0.0 + wfz
    mx += wmx
    my += wmy
    mz += wmz

    # Thrust, eq. 19, with the gimbal signed so that positive pitch/yaw angles give positive moments.
    thrust = thrust_in if m > dry_mass_kg else 0.0
    if thrust > 0.0:
        cp, sp = math.cos(gimbal_pitch), math.sin(gimbal_pitch)
        cy, sy = math.cos(gimbal_yaw), math.sin(gimbal_yaw)
        tx, ty, tz = thrust * cp * cy, -thrust * cp * sy, thrust * sp
        arm = x_engine_m - x_cm
        fx += tx
        fy += ty
        fz += tz
        my += -arm * tz
        mz += arm * ty

    # Cold gas, eq. 24.
    g1z, g1y, g2z, g2y = cold_gas
    if g1z != 0.0 or g1y != 0.0 or g2z != 0.0 or g2y != 0.0:
        cfx, cfy, cfz, cmx, cmy, cmz = cold_gas_wrench(model[10], g1z, g1y, g2z, g2y, x_cm)
        fx += cfx
        fy += cfy
        fz += cfz
        mx += cmx
        my += cmy
        mz += cmz

    # Air-relative velocity in body axes: v_b = R^T (v - wind).
    wn, we, wd = wind
    an, ae, ad = vn - wn, ve - we, vd - wd
    u = r00 * an + r10 * ae + r20 * ad
    v = r01 * an + r11 * ae + r21 * ad
    w = r02 * an + r12 * ae + r22 * ad
    t_k = p_pa = rho = a_m_s = mu = math.nan
    if aero_on or with_air:
        t_k, p_pa, rho, a_m_s, mu = air_by_code(atmosphere_code, alt)
    if aero_on:
        afx, afy, afz, amx, amy, amz = body_aero_wrench(model[8], u, v, w, rho, x_cm)
        fx += afx
        fy += afy
        fz += afz
        mx += amx
        my += amy
        mz += amz
        if fins_deployed > 0.0:
            gfx, gfy, gfz, gmx, gmy, gmz = grid_fin_wrench(
                model[9], u, v, w, fins_rad, fins_deployed, rho, mu, a_m_s, x_cm
            )
            fx += gfx
            fy += gfy
            fz += gfz
            mx += gmx
            my += gmy
            mz += gmz

    inv_m = 1.0 / mass
    dy = _new_state()
    dy[POS_N] = vn
    dy[POS_E] = ve
    dy[POS_D] = vd
    # Translational: NED acceleration = R F_b / m + gravity (down).
    dy[VEL_N] = (r00 * fx + r01 * fy + r02 * fz) * inv_m
    dy[VEL_E] = (r10 * fx + r11 * fy + r12 * fz) * inv_m
    dy[VEL_D] = (r20 * fx + r21 * fy + r22 * fz) * inv_m + g
    # Rotational: I w_dot = M - w x (I w), diagonal inertia with Iyy = Izz.
    izz = iyy
    dy[RATE_P] = (mx - (izz - iyy) * q * r) / ixx
    dy[RATE_Q] = (my - (ixx - izz) * p * r) / iyy
    dy[RATE_R] = (mz - (iyy - ixx) * p * q) / izz
    # Quaternion kinematics: q_dot = 0.5 q (x) (0, omega).
    dy[Q_W] = 0.5 * (-qx * p - qy * q - qz * r)
    dy[Q_X] = 0.5 * (qw * p + qy * r - qz * q)
    dy[Q_Y] = 0.5 * (qw * q - qx * r + qz * p)
    dy[Q_Z] = 0.5 * (qw * r + qx * q - qy * p)
    dy[MASS] = -thrust * mdot_per_n
    return dy, (fx, fy, fz, mx, my, mz, u, v, w, x_cm, g, t_k, p_pa, rho, a_m_s, mu)


@kernel
def _normalise_quaternion(y: np.ndarray) -> None:
    n = math.sqrt(y[Q_W] ** 2 + y[Q_X] ** 2 + y[Q_Y] ** 2 + y[Q_Z] ** 2)
    y[Q_W] /= n
    y[Q_X] /= n
    y[Q_Y] /= n
    y[Q_Z] /= n


@kernel(signature=f"f8[::1](f8[::1], {INPUTS_TYPE}, {MODEL_TYPE}, f8)")
def rk4(y: np.ndarray, inp: InputsTuple, model: ModelParams, h: float) -> np.ndarray:
    """Classic fourth-order Runge-Kutta over one step, the quaternion renormalised at the end."""
    k1 = terms(y, inp, model, False)[0]
    half = 0.5 * h
    stage = _new_state()
    for i in range(STATE_SIZE):
        stage[i] = y[i] + half * k1[i]
    k2 = terms(stage, inp, model, False)[0]
    for i in range(STATE_SIZE):
        stage[i] = y[i] + half * k2[i]
    k3 = terms(stage, inp, model, False)[0]
    for i in range(STATE_SIZE):
        stage[i] = y[i] + h * k3[i]
    k4 = terms(stage, inp, model, False)[0]
    sixth = h / 6.0
    out = _new_state()
    for i in range(STATE_SIZE):
        out[i] = y[i] + sixth * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    _normalise_quaternion(out)
    return out


class RigidBodyModel:
    """Forces, moments and the state derivative; pure functions of (state, inputs)."""

    def __init__(self, mission: Mission) -> None:
        vehicle, env = mission.vehicle, mission.environment
        self._atmosphere = atmosphere_model(env.atmosphere)
        self.mass_model = MassModel(vehicle)
        self.params: ModelParams = (
            env.aerodynamics,
            ATMOSPHERE_CODES[env.atmosphere],
            env.gravity_surface_m_s2,
            env.earth_radius_m,
            vehicle.dry_mass_kg,
            vehicle.engines.x_m,
            1.0 / (G0_M_S2 * vehicle.engines.isp_s),
            self.mass_model.params,
            BodyAeroModel(vehicle.aero).params,
            GridFinModel(vehicle.grid_fins).params,
            ColdGasModel(vehicle.cold_gas).params,
        )

    def air(self, alt_m: float) -> AirState:
        return self._atmosphere(alt_m)

    def warm_up(self) -> None:
        """Compile the kernels (or load them from the cache) now: a cold compile takes seconds, which inside the
        lockstep would look like a silent peer."""
        y = np.zeros(STATE_SIZE)
        y[Q_W], y[MASS] = 1.0, 1.0
        idle = StepInputs(0.0, 0.0, 0.0, (0.0,) * 4, 0.0, (0.0,) * 4, (0.0,) * 6, (0.0,) * 3, (0.0,) * 3)
        terms(y, _packed(idle), self.params, True)
        rk4(y, _packed(idle), self.params, 1e-3)

    def derivative(self, y: list[float], inp: StepInputs) -> list[float]:
        return _as_list(terms(_as_state(y), _packed(inp), self.params, False)[0])

    def loads(self, y: list[float], inp: StepInputs) -> Loads:
        _, (fx, fy, fz, mx, my, mz, u, v, w, x_cm, g, *air) = terms(_as_state(y), _packed(inp), self.params, True)
        state = AirState(*air)
        inv_m = 1.0 / max(y[MASS], self.params[4])
        airspeed = math.sqrt(u * u + v * v + w * w)
        return Loads(
            air=state,
            gravity_m_s2=g,
            alpha_rad=math.atan2(w, u),
            beta_rad=math.asin(max(-1.0, min(1.0, v / airspeed))) if airspeed > 0.0 else 0.0,
            airspeed_m_s=airspeed,
            mach=airspeed / state.speed_of_sound_m_s,
            dynamic_pressure_pa=0.5 * state.density_kg_m3 * airspeed * airspeed,
            specific_force_b_m_s2=(fx * inv_m, fy * inv_m, fz * inv_m),
            force_b_n=(fx, fy, fz),
            moment_b_n_m=(mx, my, mz),
            x_cm_m=x_cm,
        )


def rk4_step(model: RigidBodyModel, y: list[float], inp: StepInputs, h: float) -> list[float]:
    """Classic fourth-order Runge-Kutta over one step, the quaternion renormalised at the end."""
    return _as_list(rk4(_as_state(y), _packed(inp), model.params, h))
