"""Uniform gravity: f = m g on every movable particle (g is the world's, m/s^2)."""

from __future__ import annotations

import numpy as np

from motes.ecs.contracts import ForceModel, WorldView
from motes.ecs.registry import register_system


@register_system
class UniformGravity(ForceModel):
    """f = m g. Immovable particles (infinite mass) get no force rather than ``inf * g``."""

    name = "uniform-gravity"

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return bool(np.any(world.gravity != 0.0)) and world.columns.count > 0

    def __init__(self, world: WorldView) -> None:
        columns = world.columns
        self.gravity = world.gravity.copy()
        movable = columns.inverse_mass > 0
        self.movable_mass = np.where(movable, columns.mass, 0.0)
        # The weight of each particle, float64 (N, 3), N: constant until the model is rebuilt, so
        # the force evaluator folds it into the clear stage (see motes.ecs.evaluator).
        self.weight = self.movable_mass[:, None] * self.gravity[None, :]
        self.constant_force = self.weight

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        force += self.weight

    def potential_energy(self, position: np.ndarray) -> float:
        return float(-np.dot(self.movable_mass, position @ self.gravity))

    def describe(self) -> str:
        movable = int(np.count_nonzero(self.movable_mass))
        return f"g = {self.gravity.tolist()} m/s^2 on {movable} particles"
