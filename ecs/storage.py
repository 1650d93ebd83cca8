"""Columnar storage: one float64 array per quantity, one row per particle, rows in entity-id order.

The columns are rebuilt only when the world's structure changes (an entity or component is added
or removed). A rebuild copies every particle's current values into fresh columns and re-points its
``Position``, ``Velocity`` and ``Force`` components at their rows, so after it a component's
``value`` is a view: writing ``position.value[2] = 1.0`` writes the column.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from motes.components import Force, Mass, Position, Velocity


@dataclass
class State:
    """The changing state of N particles.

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
        """Number of particles N."""
        return self.position.shape[0]


@dataclass
class Columns:
    """The particle columns and the parameters every integrator needs.

    ``entity_ids``: int64, shape (N,), ascending. ``state``: positions and velocities.
    ``force``: float64, shape (N, 3), N, the accumulator. ``mass``: float64, shape (N,), kg
    (``inf`` for immovable). ``inverse_mass``: float64, shape (N,), 1/kg (0 for immovable).
    ``inverse_mass_xyz``: float64, shape (N, 3), 1/kg, the same repeated for x, y and z, so the
    update loops can run over the flat components and vectorize (a row loop with one inverse
    mass for three components does not). Change masses with :meth:`set_masses` only.
    """

    entity_ids: np.ndarray
    state: State
    force: np.ndarray
    mass: np.ndarray
    inverse_mass: np.ndarray
    inverse_mass_xyz: np.ndarray

    @property
    def count(self) -> int:
        return int(self.entity_ids.shape[0])

    def set_masses(self, masses: np.ndarray | list[float]) -> None:
        """Write ``masses`` (N,), kg (``inf``: immovable), and the inverse masses from them."""
        self.mass[:] = masses
        finite = ~np.isinf(self.mass)
        self.inverse_mass[:] = 0.0
        np.divide(1.0, self.mass, out=self.inverse_mass, where=finite)
        self.inverse_mass_xyz[:] = self.inverse_mass[:, None]

    def rows(self, entities: np.ndarray | list[int]) -> np.ndarray:
        """Row indices (int64) of ``entities``; ``ValueError`` names one that is no particle."""
        entities = np.asarray(entities, dtype=np.int64)
        rows = np.searchsorted(self.entity_ids, entities)
        rows = np.minimum(rows, max(self.count - 1, 0))
        if self.count == 0 or not np.array_equal(self.entity_ids[rows], entities):
            missing = entities[(self.count == 0) | (self.entity_ids[rows] != entities)]
            raise ValueError(f"entity {int(missing[0])} is not a particle of this world")
        return rows


Particle = tuple[int, Position, Velocity, Force, Mass]


def build_columns(particles: list[Particle]) -> Columns:
    """Fresh columns for ``particles`` (sorted by entity id), re-pointing their state components.

    It loops over the particles in Python, so it costs O(N) per call; the world calls it only
    after a structural change (an entity or component added or removed), never in a step that
    follows no change.
    """
    particles = sorted(particles, key=lambda p: p[0])
    n = len(particles)
    position = np.zeros((n, 3))
    velocity = np.zeros((n, 3))
    force = np.zeros((n, 3))
    for row, (_, pos, vel, frc, _) in enumerate(particles):
        position[row] = pos.value
        velocity[row] = vel.value
        force[row] = frc.value
        pos.value = position[row]
        vel.value = velocity[row]
        frc.value = force[row]
    entity_ids = np.array([p[0] for p in particles], dtype=np.int64)
    state = State(position, velocity)
    columns = Columns(entity_ids, state, force, np.empty(n), np.empty(n), np.empty((n, 3)))
    columns.set_masses([p[4].kg for p in particles])
    return columns
