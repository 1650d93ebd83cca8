"""Springs between two particles: the model over the world's spring table.

The law, its differential and the kernels are in :mod:`motes.systems.forces.hooke`; the table
(:class:`motes.ecs.tables.SpringTable`) keeps the springs in entity-id order, so each particle sums
its springs in that order whatever changed before.

Threads: from ``PARALLEL_MIN_SPRINGS`` live springs on, the sum goes in two passes when the
thread governor (:mod:`motes.ecs.governor`) says two threads pay: every spring's term in
parallel, then every row gathers its own springs' terms in id order, each half of the rows on a
thread of its own. A row then gets the same additions in the same order as from the serial loop,
so the bits never depend on the threads, nor on where the rows lie in the store.
"""

from __future__ import annotations

import numpy as np

from motes.ecs.contracts import ForceModel, Segments, WorldView
from motes.ecs.governor import ThreadGovernor
from motes.ecs.registry import register_system
from motes.systems.forces.hooke import (
    accumulate_springs,
    differential_springs,
    gather_spring_terms,
    spring_energy,
    spring_terms,
)

PARALLEL_MIN_SPRINGS = 8192
"""From here the two-pass parallel sum pays for its threads (measured: docs/speed.md)."""


@register_system
class Springs(ForceModel):
    """Every spring of the world's :class:`~motes.ecs.tables.SpringTable`."""

    name = "springs"
    has_differential = True

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return world.springs.live > 0

    def __init__(self, world: WorldView) -> None:
        self.world = world
        self.table = world.springs
        self.terms = np.zeros((0, 3))  # N, each spring's force on its end a (parallel sum)
        self.pulls = np.zeros(0, dtype=np.bool_)
        self.governor: ThreadGovernor | None = None
        """Set by the force evaluator when halves may run on two threads (motes.ecs.parallel)."""

    def _arrays(self) -> tuple[np.ndarray, ...]:
        """The table's views as the kernels take them (``springs``: :mod:`~.hooke`)."""
        t = self.table
        return t.a, t.b, t.field("stiffness"), t.field("rest_length"), t.field("bungee"), t.alive

    @property
    def splits_rows(self) -> bool:
        """Whether the sum may go in two parallel passes (see the module docstring)."""
        return self.table.live >= PARALLEL_MIN_SPRINGS

    def load_kernels(self) -> None:
        """Load both ways' kernels now, not in the step where the governor first switches."""
        empty, none = np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
        flags = np.zeros(0, dtype=np.bool_)
        springs = (none, none, np.zeros(0), np.zeros(0), flags, flags)
        accumulate_springs(empty, springs, empty)
        spring_terms(empty, springs, empty, flags)
        gather_spring_terms(none, none, empty, flags, empty)

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        springs = self._arrays()
        if self.governor is None or not self.governor.threads or not self.splits_rows:
            accumulate_springs(position, springs, force)
            return
        count = self.table.count
        if self.terms.shape[0] < count:
            self.terms = np.zeros((2 * count, 3))
            self.pulls = np.zeros(2 * count, dtype=np.bool_)
        terms, pulls = self.terms[:count], self.pulls[:count]
        spring_terms(position, springs, terms, pulls)
        rows = force.shape[0]
        gather_spring_terms(self.table.head[:rows], self.table.next, terms, pulls, force)

    def segments(self) -> Segments:
        t = self.table
        alive = t.alive
        return Segments(t.a[alive], t.b[alive], None, t.field("rest_length")[alive])

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        differential_springs(position, self._arrays(), dx, out)

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        # A spring's 3x3 blocks have norm k near its rest length (k u u^T, plus k c (I - u u^T)
        # with c = 1 - l/L in [0, 1) when stretched): diagonal k w_i, off-diagonal k sqrt(w_i w_j).
        a, b, stiffness, _, _, alive = self._arrays()
        a, b, stiffness = a[alive], b[alive], stiffness[alive]
        w_a, w_b = inverse_mass[a], inverse_mass[b]
        coupling = stiffness * np.sqrt(w_a * w_b)
        n = inverse_mass.shape[0]
        rows = np.bincount(a, stiffness * w_a + coupling, minlength=n)
        return rows + np.bincount(b, stiffness * w_b + coupling, minlength=n)

    def potential_energy(self, position: np.ndarray) -> float:
        return float(spring_energy(position, self._arrays()))

    def stiffest(self) -> tuple[float, str] | None:
        # Two free masses on a spring oscillate at omega^2 = k / mu = k (1/m_a + 1/m_b).
        a, b, stiffness, _, _, alive = self._arrays()
        inverse_mass = self.world.built_columns.inverse_mass
        omega = np.where(alive, np.sqrt(stiffness * (inverse_mass[a] + inverse_mass[b])), -1.0)
        s = int(np.argmax(omega))
        entity = self.world.built_columns.entity_ids
        ends = f"{self.world.label(int(entity[a[s]]))}-{self.world.label(int(entity[b[s]]))}"
        return float(omega[s]), f"spring {ends} (k = {stiffness[s]:g} N/m)"

    def describe(self) -> str:
        alive = self.table.alive
        bungees = int(np.count_nonzero(self.table.field("bungee")[alive]))
        return f"{self.table.live} springs ({bungees} bungee)"
