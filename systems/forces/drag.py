"""Drag: f = -(k1 |v| + k2 |v|^2) v / |v| = -(k1 + k2 |v|) v, which is zero (not NaN) at rest."""

from __future__ import annotations

import numpy as np

from motes.components import Drag
from motes.ecs.contracts import WorldView
from motes.ecs.registry import register_system
from motes.systems.forces.base import PerParticleModel, require_non_negative


@register_system
class DragForce(PerParticleModel):
    """All :class:`~motes.components.Drag` components of a world; depends on velocity."""

    name = "drag"
    component = Drag
    velocity_dependent = True

    def check(self, entity: int, item: Drag) -> None:
        require_non_negative(entity, "drag", item, ("k1", "k2"))

    def build(self, world: WorldView, items: list[Drag]) -> None:
        self.k1 = np.array([d.k1 for d in items], dtype=np.float64)
        self.k2 = np.array([d.k2 for d in items], dtype=np.float64)

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        v = velocity[self.rows]
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        force[self.rows] -= (self.k1 + self.k2 * speed)[:, None] * v

    def decay_rates(self, velocity: np.ndarray, inverse_mass: np.ndarray) -> np.ndarray | None:
        # df/dv = -(k1 + k2 |v|) I - k2 |v| u u^T (u = v / |v|): its largest eigenvalue in size is
        # k1 + 2 k2 |v|, along v. The quadratic part grows with the speed: this is at ``velocity``.
        v = velocity[self.rows]
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        rates = np.zeros(inverse_mass.shape[0])
        rates[self.rows] = inverse_mass[self.rows] * (self.k1 + 2.0 * self.k2 * speed)
        return rates

    def describe(self) -> str:
        return f"{len(self.entities)} particles with drag"
