"""Uniform gravity: f = m g on every movable particle (g is the world's, m/s^2)."""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.ecs.contracts import ForceModel, WorldView
from motes.ecs.registry import register_system


@njit(cache=True, nogil=True)
def weights(rows, mass, inverse_mass, gravity):
    """m g (N, float64 (K, 3)) of ``rows`` (int64 (K,)); 0 for immovable ones (inverse mass 0).
    The same products as ``np.where(w > 0, m, 0)[:, None] * g``, so the same bits."""
    out = np.empty((rows.shape[0], 3))
    for i in range(rows.shape[0]):
        r = rows[i]
        m = mass[r] if inverse_mass[r] > 0 else 0.0
        for c in range(3):
            out[i, c] = m * gravity[c]
    return out


@register_system
class UniformGravity(ForceModel):
    """f = m g. Immovable particles (infinite mass) get no force rather than ``inf * g``.

    The force depends on no state, so it is ``constant``: the world adds each row's weight into
    the force evaluator's starting forces when the row is made or its mass changes (see
    :mod:`motes.ecs.evaluator`), and the force stage never runs this model.
    """

    name = "uniform-gravity"
    constant = True

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return bool(np.any(world.gravity != 0.0))

    def __init__(self, world: WorldView) -> None:
        self.gravity = world.gravity.copy()
        self.world = world

    def constant_force(self, rows: np.ndarray | slice) -> np.ndarray:
        columns = self.world.columns
        if isinstance(rows, np.ndarray):  # a batch's rows: one call, not five numpy ones
            out: np.ndarray = weights(rows, columns.mass, columns.inverse_mass, self.gravity)
            return out
        mass = np.where(columns.inverse_mass[rows] > 0, columns.mass[rows], 0.0)
        return mass[:, None] * self.gravity[None, :]

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        columns = self.world.columns
        force += self._movable_mass(columns)[:, None] * self.gravity[None, :]

    def potential_energy(self, position: np.ndarray) -> float:
        return float(-np.dot(self._movable_mass(self.world.columns), position @ self.gravity))

    @staticmethod
    def _movable_mass(columns) -> np.ndarray:
        return np.where(columns.inverse_mass > 0, columns.mass, 0.0)

    def describe(self) -> str:
        movable = int(np.count_nonzero(self.world.columns.inverse_mass > 0))
        return f"g = {self.gravity.tolist()} m/s^2 on {movable} particles"
