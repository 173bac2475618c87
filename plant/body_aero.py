"""Body aerodynamics, thesis eq. 20-23 over the full range of flow angles (errata).

The airflow is taken in body axes from the velocity relative to the air, wind included. The polynomials of
eq. 20 hold near axial flow, so they are evaluated at the angle between the airflow and the body axis folded
into [0, 90] deg: tail-first flight (the engines leading, the normal descent) is treated like nose-first.
Drag opposes the airflow; lift lies in the plane of the body axis and the airflow, perpendicular to the
airflow, on the side that makes eq. 23 hold for nose-first flight.

Eq. 20 has CL(0) = -0.207, which an axisymmetric body cannot have (the lift direction is undefined in axial
flow). Below LIFT_JOIN_DEG the lift coefficient rises linearly from zero to the fit's value there, so lift is
continuous, zero in axial flow, and exact eq. 20 from LIFT_JOIN_DEG on. (Clipping at the fit's zero crossing,
7.08 deg, would leave no lift at all below it and a cliff above.) The force acts at the centre of pressure.

The fold has the same problem at broadside flow. Nose-first and tail-first readings of a flow at 90 deg give
opposite lifts, both along the body axis (eq. 23: F_x = L sin(alpha) - D cos(alpha) = L there), so eq. 20's
CL(90 deg) = 2.43 would make the axial force jump by 2 CL q S as the flow passes broadside. A cylinder in pure
crossflow has no axial force. The jump is not academic: a stage leaning into a 12 m/s deck wind while it
slows to 2-4 m/s meets it, 74 kN or 2.3 m/s^2 upwards on an empty stage, enough to stop a landing burn in the
air. So from 90 - LIFT_JOIN_DEG up the lift falls linearly to zero at 90 deg, the mirror of the ramp at axial
flow; eq. 20 is exact between the two.
"""

from __future__ import annotations

import math

from booster.jit import kernel
from booster.mission import BodyAero

Wrench = tuple[float, float, float, float, float, float]
ZERO_WRENCH: Wrench = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
_MIN_SPEED_M_S = 1e-6
LIFT_JOIN_DEG = 15.0


# (area, CL0, CL_alpha, CD0, CD_alpha, CD_alpha2, x_cp): the vehicle file's eq. 20 in the kernels' order.
BodyAeroParams = tuple[float, float, float, float, float, float, float]
_LIFT_JOIN_RAD = math.radians(LIFT_JOIN_DEG)
_LIFT_TOP_RAD = 0.5 * math.pi - _LIFT_JOIN_RAD  # where the lift starts falling to zero at broadside


@kernel
def lift_coefficient(cl0: float, cl_alpha_per_rad: float, alpha_folded_rad: float) -> float:
    """Eq. 20 between LIFT_JOIN_DEG and 90 - LIFT_JOIN_DEG; outside, straight lines to zero in axial and in
    broadside flow (see module docstring)."""
    join = _LIFT_JOIN_RAD
    top = _LIFT_TOP_RAD
    if alpha_folded_rad > top:
        return (cl0 + cl_alpha_per_rad * top) * (0.5 * math.pi - alpha_folded_rad) / join
    if alpha_folded_rad >= join:
        return cl0 + cl_alpha_per_rad * alpha_folded_rad
    return (cl0 + cl_alpha_per_rad * join) * alpha_folded_rad / join


@kernel
def coefficients(params: BodyAeroParams, alpha_folded_rad: float) -> tuple[float, float]:
    """(CL, CD) of eq. 20 at the folded flow angle, lift ramped to zero at 0 and 90 deg (module docstring)."""
    _, cl0, cla, cd0, cda, cda2, _ = params
    a = alpha_folded_rad
    cl = lift_coefficient(cl0, cla, a)
    cd = cd0 + cda * a + cda2 * a * a
    return cl, cd


@kernel
def body_aero_wrench(
    params: BodyAeroParams, u: float, v: float, w: float, density_kg_m3: float, x_cm_m: float
) -> Wrench:
    """Body force and moment about the centre of mass for the body's air-relative velocity (u, v, w)."""
    speed_sq = u * u + v * v + w * w
    speed = math.sqrt(speed_sq)
    if speed < _MIN_SPEED_M_S:
        return 0.0, 0.0, 0.0, 0.0, 0.0, 0.0
    cross = math.sqrt(v * v + w * w)
    alpha_folded = math.atan2(cross, abs(u))
    cl, cd = coefficients(params, alpha_folded)
    q_s = 0.5 * density_kg_m3 * speed_sq * params[0]
    drag, lift = q_s * cd, q_s * cl
    inv_v = 1.0 / speed
    vx, vy, vz = u * inv_v, v * inv_v, w * inv_v
    fx, fy, fz = -drag * vx, -drag * vy, -drag * vz
    if lift != 0.0 and cross > 0.0:
        # Lift direction: the (signed) body axis' component perpendicular to the flow, normalised.
        sx = 1.0 if u >= 0.0 else -1.0
        dot = sx * vx
        lx, ly, lz = sx - dot * vx, -dot * vy, -dot * vz
        inv_l = 1.0 / math.sqrt(lx * lx + ly * ly + lz * lz)
        fx += lift * lx * inv_l
        fy += lift * ly * inv_l
        fz += lift * lz * inv_l
    arm = params[6] - x_cm_m  # along body x; r x F with r = (arm, 0, 0)
    return fx, fy, fz, 0.0, -arm * fz, arm * fy


class BodyAeroModel:
    def __init__(self, aero: BodyAero) -> None:
        self.params: BodyAeroParams = (
            aero.reference_area_m2,
            aero.cl0,
            aero.cl_alpha_per_rad,
            aero.cd0,
            aero.cd_alpha_per_rad,
            aero.cd_alpha2_per_rad2,
            aero.x_cp_m,
        )

    def coefficients(self, alpha_folded_rad: float) -> tuple[float, float]:
        return coefficients(self.params, alpha_folded_rad)

    def wrench(self, u: float, v: float, w: float, density_kg_m3: float, x_cm_m: float) -> Wrench:
        return body_aero_wrench(self.params, u, v, w, density_kg_m3, x_cm_m)
