"""The clear stage: zero the force accumulator before the force models add to it."""

from __future__ import annotations

import numpy as np

from motes.ecs.contracts import WorldView
from motes.ecs.registry import register_system
from motes.ecs.schedule import Stage


@register_system
class ClearForces:
    """Zero the force accumulator, float64 (N, 3), N; always scheduled."""

    name = "clear-forces"
    stage = Stage.CLEAR
    order = 0
    zeroes_forces = True  # so the force evaluator may start from the constant forces instead

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return True

    def __init__(self, world: WorldView) -> None:
        pass

    def clear(self, force: np.ndarray) -> None:
        force.fill(0.0)

    def describe(self) -> str:
        return "zero the force accumulators"
