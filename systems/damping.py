"""Cyclone-style damping: after each step, v *= d ** dt, d the fraction of velocity kept per second.

It runs in the integrate stage after the integrator, so multi-stage integrators see undamped
intermediate states, and it is applied the same way whichever integrator runs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.components import Damping
from motes.ecs.contracts import ForceEvaluator, PostStep, WorldView
from motes.ecs.registry import register_system
from motes.ecs.storage import Columns
from motes.systems.forces.base import gather


@njit(cache=True, nogil=True)
def scale_velocity_rows(velocity, rows, factor):
    """velocity[rows[i]] *= factor[i], for float64 (N, 3) ``velocity``."""
    for i in range(rows.shape[0]):
        r = np.uint64(rows[i])  # unsigned: no wraparound check (see springs.add_springs)
        for k in range(3):
            velocity[r, k] *= factor[i]


@register_system
class DampingStep(PostStep):
    """Scale the velocity of every particle with a :class:`~motes.components.Damping` by d ** dt."""

    name = "damping"
    keeps_finite = True  # it only scales velocities by d ** dt in (0, 1]

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return any(d.keep_per_second != 1.0 for _, d in world.query(Damping))

    def __init__(self, world: WorldView) -> None:
        self.entities, self.rows, items = gather(world, Damping)
        for entity, item in zip(self.entities.tolist(), items, strict=True):
            if not (0.0 < item.keep_per_second <= 1.0):
                raise ValueError(
                    f"entity {entity}: damping must be in (0, 1], got {item.keep_per_second}"
                )
        self.keep_per_second = np.array([d.keep_per_second for d in items], dtype=np.float64)
        self._dt = np.nan
        self._factor = np.ones_like(self.keep_per_second)

    def advance(self, columns: Columns, dt: float, forces: ForceEvaluator) -> None:
        if dt != self._dt:
            self._factor = self.keep_per_second**dt
            self._dt = dt
        scale_velocity_rows(columns.state.velocity, self.rows, self._factor)

    def describe(self) -> str:
        return f"{len(self.entities)} damped particles"
