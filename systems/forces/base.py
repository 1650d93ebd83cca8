"""What the per-particle models share: their component's table in the world.

A model over the particles that carry one component type (drag, anchors, buoyancy; damping
after the step) reads that component's :class:`~motes.ecs.tables.RowTable`: the rows of the
particles that have one, and one array per field. The table is the world's and changes with
it, so the model holds no copy of its own: a spawn, a despawn or a parameter edit reaches it
with nothing rebuilt. The values were checked by the component's fields when they were given.
"""

from __future__ import annotations

from typing import ClassVar

from motes.components.base import Parameters
from motes.ecs.contracts import ForceModel, WorldView
from motes.ecs.tables import RowTable


class PerParticleModel(ForceModel):
    """A force model over every particle carrying ``component`` (see the module docstring)."""

    component: ClassVar[type[Parameters]]

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return world.table(cls.component).count > 0

    def __init__(self, world: WorldView) -> None:
        self.world = world
        self.table: RowTable = world.table(self.component)

    @property
    def rows(self):
        """The rows of the particles this model acts on, int64 (K,)."""
        return self.table.rows

    @property
    def entities(self):
        """Their entity ids, int64 (K,), in table order."""
        return self.table.entities
