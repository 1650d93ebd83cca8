"""What integrators and force models see of a world: its state and its columns, as views.

The arrays belong to the particle store (:mod:`motes.ecs.particle_store`); these are views of
the rows in use, holes included (a hole is inert: inverse mass 0 and zero state), so every
kernel runs over dense arrays without a mask."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class State:
    """The changing state of N rows.

    ``position``: float64, shape (N, 3), m. ``velocity``: float64, shape (N, 3), m/s.
    An integrator reads a state and writes the next one in place; force models read any state,
    so multi-stage integrators can evaluate forces at intermediate states.
    """

    position: np.ndarray
    velocity: np.ndarray

    def copy(self) -> State:
        """A deep copy (the arrays are copied)."""
        return State(self.position.copy(), self.velocity.copy())

    def assign(self, other: State) -> None:
        """Copy ``other``'s values into this state's arrays (which stay the same objects)."""
        np.copyto(self.position, other.position)
        np.copyto(self.velocity, other.velocity)

    @property
    def count(self) -> int:
        """Number of rows N."""
        return self.position.shape[0]


@dataclass
class Columns:
    """The rows in use and the parameters every integrator needs, as views of the store.

    ``entity_ids``: int64, shape (N,), the particle of each row (-1 in a hole). ``state``:
    positions and velocities. ``force``: float64, shape (N, 3), N, the accumulator. ``mass``:
    float64, shape (N,), kg (``inf`` for immovable particles and holes). ``inverse_mass``:
    float64, shape (N,), 1/kg (0 for immovable particles and holes). ``inverse_mass_xyz``:
    float64, shape (N, 3), 1/kg, the same repeated for x, y and z, so the update loops can run
    over the flat components and vectorize (a row loop with one inverse mass for three
    components does not).
    """

    entity_ids: np.ndarray
    state: State
    force: np.ndarray
    mass: np.ndarray
    inverse_mass: np.ndarray
    inverse_mass_xyz: np.ndarray

    @property
    def count(self) -> int:
        """Rows in use N (live particles and holes)."""
        return int(self.entity_ids.shape[0])
