"""What the per-particle models share: gathering one component type from a world into arrays.

A model over the particles that carry a component (drag, anchors, buoyancy; damping after the
step) queries the world for it, checks every entry, and keeps the entities and their rows in
entity-id order; :class:`PerParticleModel` does that once for all of them.
"""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np

from motes.ecs.contracts import ForceModel, WorldView


def gather(world: WorldView, component: type) -> tuple[np.ndarray, np.ndarray, list[Any]]:
    """The entities (int64 (K,)) carrying ``component``, their rows (int64 (K,)) and the
    components themselves, in entity-id order."""
    items: list[tuple[int, Any]] = world.query(component)
    entities = np.array([e for e, _ in items], dtype=np.int64)
    return entities, world.columns.rows(entities), [item for _, item in items]


def require_non_negative(entity: int, what: str, item: Any, fields: tuple[str, ...]) -> None:
    """``ValueError`` naming ``entity`` unless every field of ``item`` is finite and >= 0."""
    for field in fields:
        value = getattr(item, field)
        if not (np.isfinite(value) and value >= 0.0):
            raise ValueError(
                f"entity {entity}: {what} {field} must be finite and >= 0, got {value}"
            )


class PerParticleModel(ForceModel):
    """A force model over every particle carrying ``component``.

    Subclasses set ``component``, check one entry in :meth:`check` (raise ``ValueError`` naming
    the entity) and build their arrays from the checked entries in :meth:`build`. After
    ``__init__``, ``entities`` and ``rows`` (int64 (K,)) list the particles in entity-id order.
    """

    component: ClassVar[type]

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return bool(world.query(cls.component))

    def __init__(self, world: WorldView) -> None:
        self.entities, self.rows, items = gather(world, self.component)
        for entity, item in zip(self.entities.tolist(), items, strict=True):
            self.check(entity, item)
        self.build(world, items)

    def check(self, entity: int, item: Any) -> None:
        """Raise ``ValueError`` naming ``entity`` if ``item`` is not a valid entry."""

    def build(self, world: WorldView, items: list[Any]) -> None:
        """Make the model's parameter arrays from ``items`` (in the order of :attr:`rows`)."""
        raise NotImplementedError
