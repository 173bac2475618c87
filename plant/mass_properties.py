"""Centre of mass and inertia of the stage as functions of its mass (thesis eq. 37-39, errata applied).

Eq. 37 has a sign typo; the errata's reading is a line through (m0, 16.62 m) and (m_dry, 14.90 m), which we
generalise to the two points in the vehicle file. Eq. 39 is implemented as the errata writes it: the solid
cylinder's moment about its geometric centre, minus m (l/2 - x_cm)^2.
"""

from __future__ import annotations

from dataclasses import dataclass

from booster.mission import Vehicle


@dataclass(frozen=True, slots=True)
class MassProperties:
    x_cm_m: float  # from the base, along body x
    ixx_kg_m2: float
    iyy_kg_m2: float  # = izz by symmetry


class MassModel:
    """Precomputes the line of eq. 37 so that each evaluation is a handful of multiplications."""

    def __init__(self, vehicle: Vehicle) -> None:
        self._slope_m_per_kg = (vehicle.x_cm_full_m - vehicle.x_cm_empty_m) / (
            vehicle.mass_full_kg - vehicle.dry_mass_kg
        )
        self._x_cm_empty_m = vehicle.x_cm_empty_m
        self._dry_mass_kg = vehicle.dry_mass_kg
        self._radius_sq_m2 = vehicle.radius_m**2
        self._length_m = vehicle.length_m
        self._cylinder_per_kg = (3.0 * self._radius_sq_m2 + vehicle.length_m**2) / 12.0

    def x_cm_m(self, mass_kg: float) -> float:
        return self._x_cm_empty_m + self._slope_m_per_kg * (mass_kg - self._dry_mass_kg)

    def at(self, mass_kg: float) -> MassProperties:
        x_cm = self.x_cm_m(mass_kg)
        offset = 0.5 * self._length_m - x_cm
        return MassProperties(
            x_cm_m=x_cm,
            ixx_kg_m2=0.5 * mass_kg * self._radius_sq_m2,
            iyy_kg_m2=mass_kg * (self._cylinder_per_kg - offset * offset),
        )
