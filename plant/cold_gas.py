"""Cold-gas pods, thesis section 4.2.4 / eq. 24 with the errata's layout.

Pod 1 sits at +R along body y, pod 2 at -R, both x_m from the base (d_TN2 = x_m - x_cm above the centre of
mass). Each pod pushes in the body y-z plane (nu_x = 90 deg in eq. 24: no axial component) with a force
vector (F_y, F_z) whose magnitude is at most the pod's thrust: the two angles of eq. 24 become the direction
of that vector. Nitrogen mass is not tracked (a few hundred kilograms against tens of tonnes).
"""

from __future__ import annotations

import math

from booster.mission import ColdGas

Wrench = tuple[float, float, float, float, float, float]


def pod_force_n(cmd_y: float, cmd_z: float, thrust_max_n: float) -> tuple[float, float]:
    """Normalised (y, z) command of one pod to its force, the magnitude capped at the pod's thrust."""
    fy, fz = cmd_y * thrust_max_n, cmd_z * thrust_max_n
    magnitude = math.hypot(fy, fz)
    if magnitude > thrust_max_n:
        scale = thrust_max_n / magnitude
        fy, fz = fy * scale, fz * scale
    return fy, fz


class ColdGasModel:
    def __init__(self, config: ColdGas) -> None:
        self._thrust_max_n = config.thrust_max_n
        self._x_m = config.x_m
        self._radius_m = config.radius_m

    def wrench(self, pod1_z: float, pod1_y: float, pod2_z: float, pod2_y: float, x_cm_m: float) -> Wrench:
        """Pod commands are the actuator states, normalised -1..1."""
        f1y, f1z = pod_force_n(pod1_y, pod1_z, self._thrust_max_n)
        f2y, f2z = pod_force_n(pod2_y, pod2_z, self._thrust_max_n)
        d = self._x_m - x_cm_m
        r = self._radius_m
        # r x F for r1 = (d, r, 0), F1 = (0, f1y, f1z) and r2 = (d, -r, 0), F2 = (0, f2y, f2z)
        mx = r * f1z - r * f2z
        my = -d * (f1z + f2z)
        mz = d * (f1y + f2y)
        return 0.0, f1y + f2y, f1z + f2z, mx, my, mz
