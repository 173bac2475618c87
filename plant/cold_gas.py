"""Cold-gas pods, thesis section 4.2.4 / eq. 24 with the errata's layout.

Pod 1 sits at +R along body y, pod 2 at -R, both x_m from the base (d_TN2 = x_m - x_cm above the centre of
mass). Each pod pushes in the body y-z plane (nu_x = 90 deg in eq. 24: no axial component) with a force
vector (F_y, F_z) whose magnitude is at most the pod's thrust: the two angles of eq. 24 become the direction
of that vector. Nitrogen mass is not tracked (a few hundred kilograms against tens of tonnes).
"""

from __future__ import annotations

import math

from booster.jit import kernel
from booster.mission import ColdGas

Wrench = tuple[float, float, float, float, float, float]


@kernel
def pod_force_n(cmd_y: float, cmd_z: float, thrust_max_n: float) -> tuple[float, float]:
    """Normalised (y, z) command of one pod to its force, the magnitude capped at the pod's thrust."""
    fy, fz = cmd_y * thrust_max_n, cmd_z * thrust_max_n
    # Not math.hypot: CPython's and the compiled one round differently in the last bit.
    magnitude = math.sqrt(fy * fy + fz * fz)
    if magnitude > thrust_max_n:
        scale = thrust_max_n / magnitude
        fy, fz = fy * scale, fz * scale
    return fy, fz


# (thrust per pod, x from the base, radius): the pods' constants in the kernels' order.
ColdGasParams = tuple[float, float, float]


@kernel
def cold_gas_wrench(
    params: ColdGasParams, pod1_z: float, pod1_y: float, pod2_z: float, pod2_y: float, x_cm_m: float
) -> Wrench:
    """Pod commands are the actuator states, normalised -1..1."""
    thrust_max_n, x_m, r = params
    f1y, f1z = pod_force_n(pod1_y, pod1_z, thrust_max_n)
    f2y, f2z = pod_force_n(pod2_y, pod2_z, thrust_max_n)
    d = x_m - x_cm_m
    # r x F for r1 = (d, r, 0), F1 = (0, f1y, f1z) and r2 = (d, -r, 0), F2 = (0, f2y, f2z)
    mx = r * f1z - r * f2z
    my = -d * (f1z + f2z)
    mz = d * (f1y + f2y)
    return 0.0, f1y + f2y, f1z + f2z, mx, my, mz


class ColdGasModel:
    def __init__(self, config: ColdGas) -> None:
        self.params: ColdGasParams = (config.thrust_max_n, config.x_m, config.radius_m)

    def wrench(self, pod1_z: float, pod1_y: float, pod2_z: float, pod2_y: float, x_cm_m: float) -> Wrench:
        return cold_gas_wrench(self.params, pod1_z, pod1_y, pod2_z, pod2_y, x_cm_m)
