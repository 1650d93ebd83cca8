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
        # A trial state may be non-finite (an adaptive stage that will be rejected, a step the
        # guard will stop): its force is then non-finite too, expected and handled, not a warning.
        with np.errstate(over="ignore", invalid="ignore"):
            v = velocity[self.rows]
            speed = np.sqrt(np.einsum("ij,ij->i", v, v))
            force[self.rows] -= (self.k1 + self.k2 * speed)[:, None] * v

    def decay_rows(self, inverse_mass: np.ndarray, velocity: np.ndarray) -> np.ndarray:
        # d|f|/d|v| = k1 + 2 k2 |v|: the linear term is exact, the quadratic one holds at the
        # speed given (the initial one in motes check); faster particles decay faster.
        v = velocity[self.rows]
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        rate = (self.k1 + 2.0 * self.k2 * speed) * inverse_mass[self.rows]
        return np.bincount(self.rows, rate, minlength=inverse_mass.shape[0])

    def stable_speed(self, inverse_mass: np.ndarray, dt: float, limit: float) -> float:
        """The speed (m/s) below which the quadratic term keeps every particle's lambda dt under
        ``limit``: (limit / (w dt) - k1) / (2 k2) at the least favourable particle; inf if no
        particle has a quadratic term."""
        w = inverse_mass[self.rows]
        quadratic = (self.k2 > 0.0) & (w > 0.0)
        if not quadratic.any():
            return float("inf")
        k1, k2, w = self.k1[quadratic], self.k2[quadratic], w[quadratic]
        return max(0.0, float(np.min((limit / (w * dt) - k1) / (2.0 * k2))))

    def describe(self) -> str:
        return f"{len(self.entities)} particles with drag"
