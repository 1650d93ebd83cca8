"""Cyclone-style damping: after each step, v *= d ** dt, d the fraction of velocity kept per second.

It runs in the integrate stage after the integrator, so multi-stage integrators see undamped
intermediate states, and it is applied the same way whichever integrator runs.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.components import Damping
from motes.ecs.columns import Columns
from motes.ecs.contracts import ForceEvaluator, PostStep, WorldView
from motes.ecs.registry import register_system


@njit(cache=True, nogil=True)
def scale_velocity_rows(velocity, rows, factor):
    """velocity[rows[i]] *= factor[i], for float64 (N, 3) ``velocity``."""
    for i in range(rows.shape[0]):
        r = np.uint64(rows[i])  # unsigned: no wraparound check (see springs.add_springs)
        for k in range(3):
            velocity[r, k] *= factor[i]


@register_system
class DampingStep(PostStep):
    """Scale the velocity of every particle with a :class:`~motes.components.Damping` by d ** dt.

    The factors d ** dt are worked out again when dt changes or the table of damped particles
    does (a spawn, a despawn, an edit): one power per entry then, none in the steps between.
    """

    name = "damping"
    keeps_finite = True  # it only scales velocities by d ** dt in (0, 1]

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        table = world.table(Damping)
        return bool(np.any(table.field("keep_per_second") != 1.0))

    def __init__(self, world: WorldView) -> None:
        self.table = world.table(Damping)
        self._seen: tuple[float, int, int] | None = None
        self._factor = np.ones(0)

    def advance(self, columns: Columns, dt: float, forces: ForceEvaluator) -> None:
        table = self.table
        seen = (dt, table.version, table.edits)
        if seen != self._seen:
            self._factor = table.field("keep_per_second") ** dt
            self._seen = seen
        scale_velocity_rows(columns.state.velocity, table.rows, self._factor)

    def describe(self) -> str:
        return f"{self.table.count} damped particles"
