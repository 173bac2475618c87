"""Centre of mass and inertia of the stage as functions of its mass (thesis eq. 37-39, errata applied).

Eq. 37 has a sign typo; the errata's reading is a line through (m0, 16.62 m) and (m_dry, 14.90 m), which we
generalise to the two points in the vehicle file. Eq. 39 is implemented as the errata writes it: the solid
cylinder's moment about its geometric centre, minus m (l/2 - x_cm)^2.
"""

from __future__ import annotations

from dataclasses import dataclass

from booster.jit import kernel
from booster.mission import Vehicle

# (dry mass, x_cm empty, slope of x_cm per kg, radius^2, length, cylinder's (3 r^2 + l^2) / 12): eq. 37-39's
# constants in the kernels' order.
MassParams = tuple[float, float, float, float, float, float]


@kernel(signature="UniTuple(f8, 3)(UniTuple(f8, 6), f8)")
def mass_properties(params: MassParams, mass_kg: float) -> tuple[float, float, float]:
    """(x_cm, Ixx, Iyy = Izz) at a mass."""
    dry_mass_kg, x_cm_empty_m, slope_m_per_kg, radius_sq_m2, length_m, cylinder_per_kg = params
    x_cm = x_cm_empty_m + slope_m_per_kg * (mass_kg - dry_mass_kg)
    offset = 0.5 * length_m - x_cm
    return x_cm, 0.5 * mass_kg * radius_sq_m2, mass_kg * (cylinder_per_kg - offset * offset)


@dataclass(frozen=True, slots=True)
class MassProperties:
    x_cm_m: float  # from the base, along body x
    ixx_kg_m2: float
    iyy_kg_m2: float  # = izz by symmetry


class MassModel:
    """Precomputes the line of eq. 37 so that each evaluation is a handful of multiplications."""

    def __init__(self, vehicle: Vehicle) -> None:
        slope_m_per_kg = (vehicle.x_cm_full_m - vehicle.x_cm_empty_m) / (vehicle.mass_full_kg - vehicle.dry_mass_kg)
        radius_sq_m2 = vehicle.radius_m**2
        self.params: MassParams = (
            vehicle.dry_mass_kg,
            vehicle.x_cm_empty_m,
            slope_m_per_kg,
            radius_sq_m2,
            vehicle.length_m,
            (3.0 * radius_sq_m2 + vehicle.length_m**2) / 12.0,
        )

    def x_cm_m(self, mass_kg: float) -> float:
        x_cm: float = mass_properties(self.params, mass_kg)[0]
        return x_cm

    def at(self, mass_kg: float) -> MassProperties:
        x_cm, ixx, iyy = mass_properties(self.params, mass_kg)
        return MassProperties(x_cm_m=x_cm, ixx_kg_m2=ixx, iyy_kg_m2=iyy)
