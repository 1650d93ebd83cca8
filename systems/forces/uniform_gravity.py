"""Uniform gravity: f = m g on every movable particle (g is the world's, m/s^2)."""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.ecs.contracts import ForceModel, WorldView
from motes.ecs.registry import register_system


@njit(cache=True, nogil=True)
def write_weights(rows, mass, inverse_mass, gravity, out):
    """out[rows] = m g (N; ``out`` float64 (capacity, 3), ``rows`` int64 (K,)), 0 for immovable
    rows (inverse mass 0): the products of ``np.where(w > 0, m, 0)[:, None] * g``, so the same
    bits; a row named twice (freed, then filled) ends with its last mass."""
    for i in range(rows.shape[0]):
        r = rows[i]
        m = mass[r] if inverse_mass[r] > 0 else 0.0
        for c in range(3):
            out[r, c] = m * gravity[c]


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
        mass = np.where(columns.inverse_mass[rows] > 0, columns.mass[rows], 0.0)
        return mass[:, None] * self.gravity[None, :]

    def write_constant_force(self, rows: np.ndarray, out: np.ndarray) -> None:
        """:meth:`constant_force` of ``rows`` written into ``out[rows]``, in one kernel call
        (the world calls it as it applies a batch: the columns are those it just wrote)."""
        columns = self.world.built_columns
        write_weights(rows, columns.mass, columns.inverse_mass, self.gravity, out)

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
