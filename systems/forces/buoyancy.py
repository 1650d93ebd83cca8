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
from motes.systems.forces.base import PerParticleModel, require_non_negative


@njit(cache=True, nogil=True)
def accumulate_buoyancy(position, rows, surface, half_height, full_force, force):
    """force[row, 2] += rho V g q for each buoyant row, q = clip((h + s - z) / (2 s), 0, 1)."""
    for b in range(rows.shape[0]):
        i = np.uint64(rows[b])
        q = (surface[b] + half_height[b] - position[i, 2]) / (2.0 * half_height[b])
        force[i, 2] += full_force[b] * min(max(q, 0.0), 1.0)


@njit(cache=True, nogil=True)
def differential_buoyancy(position, rows, surface, half_height, full_force, dx, out):
    """Add (df/dx) dx into ``out`` (float64 (N, 3), N): only z depends on z, only while partial."""
    for b in range(rows.shape[0]):
        i = np.uint64(rows[b])
        s = half_height[b]
        depth = surface[b] + s - position[i, 2]  # 0 at the dry edge, 2 s at the wet one
        if 0.0 < depth < 2.0 * s:
            out[i, 2] -= full_force[b] / (2.0 * s) * dx[i, 2]


@register_system
class BuoyancyForce(PerParticleModel):
    """All :class:`~motes.components.Buoyancy` components of a world."""

    name = "buoyancy"
    component = Buoyancy
    has_differential = True

    def check(self, entity: int, item: Buoyancy) -> None:
        if not (np.isfinite(item.max_depth) and item.max_depth > 0.0):
            raise ValueError(
                f"entity {entity}: buoyancy max_depth must be > 0, got {item.max_depth}"
            )
        require_non_negative(entity, "buoyancy", item, ("volume", "liquid_density"))
        if not np.isfinite(item.liquid_height):
            raise ValueError(f"entity {entity}: buoyancy liquid_height must be finite")

    def build(self, world: WorldView, items: list[Buoyancy]) -> None:
        self.surface = np.array([b.liquid_height for b in items], dtype=np.float64)
        self.half_height = np.array([b.max_depth for b in items], dtype=np.float64)
        self.g = float(np.linalg.norm(world.gravity))
        # Force when fully submerged, N: the weight of the displaced liquid, rho V g.
        self.full_force = np.array(
            [b.liquid_density * b.volume * self.g for b in items], dtype=np.float64
        )
        inverse_mass = world.columns.inverse_mass[self.rows]
        self.heave_omega2 = self.full_force * inverse_mass / (2.0 * self.half_height)

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        accumulate_buoyancy(
            position, self.rows, self.surface, self.half_height, self.full_force, force
        )

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        differential_buoyancy(
            position, self.rows, self.surface, self.half_height, self.full_force, dx, out
        )

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        # In the partial zone df_z/dz = -rho V g / (2 s): the heave omega^2 of each buoy.
        n = inverse_mass.shape[0]
        return np.bincount(self.rows, self.heave_omega2, minlength=n)

    def potential_energy(self, position: np.ndarray) -> float:
        # U(z) = integral from z to h + s of F dz': B (h + s - z)^2 / (4 s) while partly submerged,
        # B s + B (h - s - z) below; zero out of the liquid. So F = -dU/dz.
        z = position[self.rows, 2]
        s = self.half_height
        depth = np.clip(self.surface + s - z, 0.0, None)
        partial = np.minimum(depth, 2.0 * s)
        energy = self.full_force * (partial * partial / (4.0 * s) + (depth - partial))
        return float(energy.sum())

    def stiffest(self) -> tuple[float, str] | None:
        if not self.heave_omega2.size:
            return None
        b = int(np.argmax(self.heave_omega2))
        return float(
            np.sqrt(self.heave_omega2[b])
        ), f"buoyancy heave of entity {int(self.entities[b])}"

    def describe(self) -> str:
        return f"{len(self.entities)} buoyant particles (g = {self.g:g} m/s^2)"
