"""Drag: f = -(k1 |v| + k2 |v|^2) v / |v| = -(k1 + k2 |v|) v, which is zero (not NaN) at rest."""

from __future__ import annotations

import numpy as np

from components import Drag
from ecs.registry import ForceModel, register_system
from ecs.world import World


@register_system
class DragForce(ForceModel):
    """All :class:`~components.Drag` components of a world; depends on velocity."""

    name = "drag"
    velocity_dependent = True

    @classmethod
    def wanted(cls, world: World) -> bool:
        return bool(world.query(Drag))

    def __init__(self, world: World) -> None:
        items = world.query(Drag)
        for entity, item in items:
            for field in ("k1", "k2"):
                value = getattr(item, field)
                if not (np.isfinite(value) and value >= 0.0):
                    raise ValueError(
                        f"entity {entity}: drag {field} must be finite and >= 0, got {value}"
                    )
        self.entities = np.array([e for e, _ in items], dtype=np.int64)
        self.rows = world.columns.rows(self.entities)
        self.k1 = np.array([d.k1 for _, d in items], dtype=np.float64)
        self.k2 = np.array([d.k2 for _, d in items], dtype=np.float64)

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        v = velocity[self.rows]
        speed = np.sqrt(np.einsum("ij,ij->i", v, v))
        force[self.rows] -= (self.k1 + self.k2 * speed)[:, None] * v

    def describe(self) -> str:
        return f"{len(self.entities)} particles with drag"
