"""Springs between two particles: the model over every :class:`~motes.components.Spring`.

The law, its differential and the kernels are in :mod:`motes.systems.forces.links`.

Order and threads: small networks are summed serially in entity-id order. From
``PARALLEL_MIN_SPRINGS`` springs on, the particles are cut into two halves by row (the halves of
:mod:`motes.ecs.halves`, which the clear stage and the update then use too); the springs
that cross the cut are summed first, serially, then each half's own springs on a thread of its
own (the halves write disjoint rows). Every particle then sees the same sequence of additions
whatever the number of threads, so results are bit-identical run after run, and the scene
(not the machine) decides which order applies.
"""

from __future__ import annotations

import numpy as np

from motes.components import Spring
from motes.ecs.contracts import ForceModel, Links, WorldView
from motes.ecs.governor import ThreadGovernor
from motes.ecs.registry import register_system
from motes.systems.forces.base import require_non_negative
from motes.systems.forces.links import (
    accumulate_springs,
    accumulate_springs_halves,
    accumulate_springs_in_turn,
    differential_springs,
    link_arrays,
    link_energy,
)

PARALLEL_MIN_SPRINGS = 8192
"""From here the two-halves parallel sum pays for its threads (measured: docs/speed.md)."""


def two_halves(end_a: np.ndarray, end_b: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The spring order [both ends in rows < N/2 | both >= N/2 | crossing] (each in id order),
    and the cuts between the groups (int64 (4,))."""
    half = count // 2
    upper_a, upper_b = end_a >= half, end_b >= half
    group = np.where(upper_a == upper_b, upper_a.astype(np.int64), 2)
    order = np.argsort(group, kind="stable")
    return order, np.searchsorted(group[order], np.arange(4)).astype(np.int64)


@register_system
class Springs(ForceModel):
    """All :class:`~motes.components.Spring` entities of a world."""

    name = "springs"
    has_differential = True

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return bool(world.query(Spring))

    def __init__(self, world: WorldView) -> None:
        springs = world.query(Spring)
        for entity, spring in springs:
            _check_spring(entity, spring)
        columns = world.columns
        end_a = columns.rows([s.a for _, s in springs])
        end_b = columns.rows([s.b for _, s in springs])
        order, self.cuts = np.arange(len(springs)), None
        if len(springs) >= PARALLEL_MIN_SPRINGS:
            order, self.cuts = two_halves(end_a, end_b, columns.count)
        self.end_a, self.end_b = end_a[order], end_b[order]
        self.entities = np.array([e for e, _ in springs], dtype=np.int64)[order]
        self.labels = [
            f"spring {world.label(springs[i][1].a)}-{world.label(springs[i][1].b)}" for i in order
        ]
        stiffness, rest_length, bungee = link_arrays([s for _, s in springs])
        self.stiffness, self.rest_length, self.bungee = (
            stiffness[order],
            rest_length[order],
            bungee[order],
        )
        self.inverse_mass_sum = columns.inverse_mass[self.end_a] + columns.inverse_mass[self.end_b]
        self.governor: ThreadGovernor | None = None
        """Set by the force evaluator when the halves may run on two threads (motes.ecs.halves)."""

    def prime(self) -> None:
        """Load both ways' kernels now, not in the step where the governor first switches."""
        if self.cuts is None:
            return
        arrays = (self.end_a[:0], self.end_b[:0], self.stiffness[:0], self.rest_length[:0])
        empty, no_cuts = np.zeros((0, 3)), np.zeros(4, dtype=np.int64)
        for kernel in (accumulate_springs_halves, accumulate_springs_in_turn):
            kernel(empty, *arrays, self.bungee[:0], no_cuts, empty)

    @property
    def row_halves(self) -> bool:
        """Whether the sum goes by row halves (see :mod:`motes.ecs.halves`)."""
        return self.cuts is not None

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        arrays = (self.end_a, self.end_b, self.stiffness, self.rest_length, self.bungee)
        if self.cuts is None:
            accumulate_springs(position, *arrays, force)
        elif self.governor is not None and self.governor.threads:
            accumulate_springs_halves(position, *arrays, self.cuts, force)
        else:
            accumulate_springs_in_turn(position, *arrays, self.cuts, force)

    def in_entity_order(self) -> np.ndarray:
        """Indices that put this model's per-spring arrays in entity-id order."""
        return np.argsort(self.entities, kind="stable")

    def links(self) -> Links:
        by_id = self.in_entity_order()  # drawn in entity order, whatever the summation order
        return Links(self.end_a[by_id], self.end_b[by_id], None, self.rest_length[by_id])

    def add_differential(self, position: np.ndarray, dx: np.ndarray, out: np.ndarray) -> None:
        differential_springs(
            position,
            self.end_a,
            self.end_b,
            self.stiffness,
            self.rest_length,
            self.bungee,
            dx,
            out,
        )

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        # A spring's 3x3 blocks have norm k near its rest length (k u u^T, plus k c (I - u u^T)
        # with c = 1 - l/L in [0, 1) when stretched): diagonal k w_i, off-diagonal k sqrt(w_i w_j).
        w_a, w_b = inverse_mass[self.end_a], inverse_mass[self.end_b]
        coupling = self.stiffness * np.sqrt(w_a * w_b)
        n = inverse_mass.shape[0]
        rows = np.bincount(self.end_a, self.stiffness * w_a + coupling, minlength=n)
        return rows + np.bincount(self.end_b, self.stiffness * w_b + coupling, minlength=n)

    def potential_energy(self, position: np.ndarray) -> float:
        no_points = np.zeros((0, 3))
        return float(
            link_energy(
                position, self.end_a, self.end_b, no_points, self.stiffness, self.rest_length,
                self.bungee,
            )
        )  # fmt: skip

    def stiffest(self) -> tuple[float, str] | None:
        # Two free masses on a spring oscillate at omega^2 = k / mu = k (1/m_a + 1/m_b).
        omega = np.sqrt(self.stiffness * self.inverse_mass_sum)
        s = int(np.argmax(omega))
        return float(omega[s]), f"{self.labels[s]} (k = {self.stiffness[s]:g} N/m)"

    def describe(self) -> str:
        bungees = int(np.count_nonzero(self.bungee))
        return f"{len(self.entities)} springs ({bungees} bungee)"


def _check_spring(entity: int, spring: Spring) -> None:
    if spring.a == spring.b:
        raise ValueError(f"spring entity {entity}: joins particle {spring.a} to itself")
    require_non_negative(entity, "spring", spring, ("stiffness", "rest_length"))
