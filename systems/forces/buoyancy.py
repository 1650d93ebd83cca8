"""Buoyancy (Archimedes, linear submersion): f = (0, 0, rho V g q) with g = |gravity|.

For a particle of half-height s whose centre is at height z below a surface at h, the submerged
fraction is q = 1 for z <= h - s, 0 for z >= h + s, and (h + s - z) / (2 s) between: continuous at
both boundaries. The force points up (+z) and includes g, unlike Cyclone's ``ParticleBuoyancy``
(whose partial branch has the wrong sign and leaves g out; the lecture repeats it).

The differential is df_z/dz = -rho V g / (2 s) strictly inside the partial zone and 0 outside
(at the two kinks the one-sided derivatives differ; the outside value, 0, is taken there).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.components import Buoyancy
from motes.ecs.contracts import WorldView
from motes.ecs.registry import register_system
from motes.systems.forces.base import PerParticleModel


@njit(cache=True, nogil=True)
def accumulate_buoyancy(position, buoys, g, force):
    """force[row, 2] += rho V g q for each buoyant row, q = clip((h + s - z) / (2 s), 0, 1).

    ``buoys``: (rows int64, surface h m, half_height s m, volume V m^3, density rho kg/m^3),
    each (B,); ``g`` = |gravity| (m/s^2).
    """
    rows, surface, half_height, volume, density = buoys
    for b in range(rows.shape[0]):
        i = np.uint64(rows[b])
        q = (surface[b] + half_height[b] - position[i, 2]) / (2.0 * half_height[b])
        force[i, 2] += density[b] * volume[b] * g * min(max(q, 0.0), 1.0)


@njit(cache=True, nogil=True)
def differential_buoyancy(position, buoys, g, dx, out):
    """Add (df/dx) dx into ``out`` (float64 (N, 3), N): only z depends on z, only while partial."""
    rows, surface, half_height, volume, density = buoys
    for b in range(rows.shape[0]):
        i = np.uint64(rows[b])
        s = half_height[b]
        depth = surface[b] + s - position[i, 2]  # 0 at the dry edge, 2 s at the wet one
        if 0.0 < depth < 2.0 * s:
            out[i, 2] -= density[b] * volume[b] * g / (2.0 * s) * dx[i, 2]


@register_system
class BuoyancyForce(PerParticleModel):
    """All :class:`~motes.components.Buoyancy` components of a world."""

    name = "buoyancy"
    component = Buoyancy
    has_differential = True

    def __init__(self, world: WorldView) -> None:
        super().__init__(world)
        self.g = float(np.linalg.norm(world.gravity))

    def _arrays(self) -> tuple[np.ndarray, ...]:
        """The table's views as the kernels take them (``buoys``)."""
        t = self.table
        fields = ("liquid_height", "max_depth", "volume", "liquid_density")
        return (t.rows, *map(t.field, fields))

    def full_force(self) -> np.ndarray:
        """Force when fully submerged, N, (B,): the weight of the displaced liquid, rho V g."""
        t = self.table
        return t.field("liquid_density") * t.field("volume") * self.g

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        accumulate_buoyancy(position, self._arrays(), self.g, force)

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        differential_buoyancy(position, self._arrays(), self.g, dx, out)

    def heave_omega2(self) -> np.ndarray:
        """In the partial zone df_z/dz = -rho V g / (2 s): each buoy's heave omega^2, (B,)."""
        rows = self.table.rows
        inverse_mass = self.world.built_columns.inverse_mass[rows]
        return self.full_force() * inverse_mass / (2.0 * self.table.field("max_depth"))

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        n = inverse_mass.shape[0]
        return np.bincount(self.table.rows, self.heave_omega2(), minlength=n)

    def potential_energy(self, position: np.ndarray) -> float:
        # U(z) = integral from z to h + s of F dz': B (h + s - z)^2 / (4 s) while partly submerged,
        # B s + B (h - s - z) below; zero out of the liquid. So F = -dU/dz.
        z = position[self.table.rows, 2]
        s = self.table.field("max_depth")
        depth = np.clip(self.table.field("liquid_height") + s - z, 0.0, None)
        partial = np.minimum(depth, 2.0 * s)
        energy = self.full_force() * (partial * partial / (4.0 * s) + (depth - partial))
        return float(energy.sum())

    def stiffest(self) -> tuple[float, str] | None:
        omega2 = self.heave_omega2()
        if not omega2.size:
            return None
        b = int(np.argmax(omega2))
        return float(np.sqrt(omega2[b])), f"buoyancy heave of entity {int(self.entities[b])}"

    def describe(self) -> str:
        return f"{self.table.count} buoyant particles (g = {self.g:g} m/s^2)"
