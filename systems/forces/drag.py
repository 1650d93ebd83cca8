"""Drag: f = -(k1 |v| + k2 |v|^2) v / |v| = -(k1 + k2 |v|) v, which is zero (not NaN) at rest."""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.components import Drag
from motes.ecs.registry import register_system
from motes.systems.forces.base import PerParticleModel


@njit(cache=True, nogil=True)
def accumulate_drag(velocity, rows, k1, k2, force):
    """force[rows[i]] -= (k1[i] + k2[i] |v|) v for each drag entry; ``velocity`` and ``force``
    float64 (N, 3), ``rows`` int64 (K,), ``k1`` N s/m and ``k2`` N s^2/m^2 (K,)."""
    for i in range(rows.shape[0]):
        r = np.uint64(rows[i])  # unsigned: no wraparound check (see hooke.accumulate_springs)
        vx, vy, vz = velocity[r, 0], velocity[r, 1], velocity[r, 2]
        scale = k1[i] + k2[i] * np.sqrt(vx * vx + vy * vy + vz * vz)
        force[r, 0] -= scale * vx
        force[r, 1] -= scale * vy
        force[r, 2] -= scale * vz


@register_system
class DragForce(PerParticleModel):
    """All :class:`~motes.components.Drag` components of a world; depends on velocity."""

    name = "drag"
    component = Drag
    velocity_dependent = True

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        table = self.table
        accumulate_drag(velocity, table.rows, table.field("k1"), table.field("k2"), force)

    def decay_rates(self, velocity: np.ndarray, inverse_mass: np.ndarray) -> np.ndarray | None:
        # df/dv = -(k1 + k2 |v|) I - k2 |v| u u^T (u = v / |v|): its largest eigenvalue in size is
        # k1 + 2 k2 |v|, along v. The quadratic part grows with the speed: this is at ``velocity``.
        rows = self.table.rows
        v = velocity[rows]
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        k1, k2 = self.table.field("k1"), self.table.field("k2")
        rates = np.zeros(inverse_mass.shape[0])
        rates[rows] = inverse_mass[rows] * (k1 + 2.0 * k2 * speed)
        return rates

    def stable_speed(self, inverse_mass: np.ndarray, dt: float, limit: float) -> float:
        """The speed (m/s) below which the quadratic term keeps every particle's decay rate
        times dt under ``limit``: (limit / (w dt) - k1) / (2 k2) at the least favourable
        particle; inf if no particle has a quadratic term."""
        rows = self.table.rows
        k1, k2, w = self.table.field("k1"), self.table.field("k2"), inverse_mass[rows]
        quadratic = (k2 > 0.0) & (w > 0.0)
        if not quadratic.any():
            return float("inf")
        k1, k2, w = k1[quadratic], k2[quadratic], w[quadratic]
        return max(0.0, float(np.min((limit / (w * dt) - k1) / (2.0 * k2))))

    def describe(self) -> str:
        return f"{self.table.count} particles with drag"
