"""The ``constrain`` stage's built-in system: contacts (spheres, planes) and rods and cables.

It gathers the solver's arrays from the world (radii, the live rows in entity-id order, and the
rows of the rods' and cables' ends) when the world's structure changes, never in the steps
between; the planes, rods and cables themselves only when one of them comes or goes
(:class:`Gathered`), so that a world of sparks born and expiring every frame does not walk its
rope bridge's rods every frame. It runs :func:`motes.systems.constraints.solver.solve` on the
state the integrate stage left. It keeps nothing between steps that the results depend on, so a
world restarted from a recorded state steps bit for bit like the unbroken run.

Threads: from ``PARALLEL_MIN_SPHERES`` spheres on, and when threads pay at all
(:func:`motes.ecs.parallel.threads_pay`), the solver's two sides run on two threads or in turn on
one, whichever its own :class:`~motes.ecs.governor.ThreadGovernor` finds faster by the clock:
the bits are the same either way.
"""

from __future__ import annotations

from time import perf_counter
from typing import Any, NamedTuple

import numpy as np

from motes.components import Cable, Plane, Radius, Rod
from motes.ecs.columns import Columns, State
from motes.ecs.contracts import Constraint, WorldView
from motes.ecs.governor import ThreadGovernor
from motes.ecs.parallel import threads_pay
from motes.ecs.registry import register_system
from motes.systems.constraints.achieved import Achieved
from motes.systems.constraints.bond_graph import PackedGraph, no_bond_graph, pack
from motes.systems.constraints.solver import (
    NOTHING,
    Bonds,
    Diagnostics,
    Planes,
    Scratch,
    bond_graph,
    no_bonds,
    no_planes,
    solve,
)

PARALLEL_MIN_SPHERES = 4096
"""From this many spheres the solver's sides may run on two threads (below, starting the threads
costs more than they save)."""


def has_constraints(world: WorldView) -> bool:
    """Whether ``world`` has spheres, planes, rods or cables."""
    return (
        world.table(Radius).count > 0
        or bool(world.query(Plane))
        or bool(world.query(Rod))
        or bool(world.query(Cable))
    )


@register_system
class Constraints(Constraint):
    """Contacts between spheres and with planes, rods and cables: docs/physics.md."""

    name = "contacts"

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return has_constraints(world)

    def __init__(self, world: WorldView) -> None:
        self.world = world
        self.settings = world.contacts
        self.gravity_norm = float(np.linalg.norm(world.gravity))
        self.radii = world.table(Radius)
        self.scratch = Scratch()
        self.gathered = Gathered()
        """The planes, rods and cables, gathered when one comes or goes (the recorder uses it)."""
        self.last: Diagnostics = NOTHING
        """What the latest step did (counts and the deepest overlap)."""
        self.achieved = Achieved()
        """The extremes of the steps solved so far (``motes run`` reports them)."""
        self.timings: dict[str, float] | None = None
        """Set to a dict to have each step's phases' seconds added to it (benchmarks)."""
        self.governor: ThreadGovernor | None = None
        """Chooses one or two threads when the sides may run on two; tests pin it."""
        self._key: tuple[int, ...] | None = None
        self.radius = np.zeros(0)
        self.id_order = np.zeros(0, dtype=np.int64)
        self.planes: Planes = no_planes()
        self.bonds: Bonds = no_bonds()
        self.bond_ids = np.zeros(0, dtype=np.int64)
        self.graph: PackedGraph = pack(no_bond_graph())
        self.contacts = False
        """Whether the world has spheres or planes (else only rods and cables are solved)."""
        self._graph_key: tuple[int, bytes] | None = None

    def sync(self, world: WorldView) -> None:
        """Rows moved or the set of systems changed: gather everything again."""
        self._key = None

    # --- the arrays, gathered when the structure changes ----------------------------------------

    def _refresh(self, columns: Columns) -> None:
        key = (
            self.world.version, self.world.mass_version, self.radii.edits, self.radii.version,
            columns.count,
        )  # fmt: skip
        if key == self._key:
            return
        self._key = key
        world, n = self.world, columns.count
        radius = np.zeros(n)
        radius[self.radii.rows] = self.radii.field("metres")
        self.radius = radius
        self.id_order = np.ascontiguousarray(world.live_rows(), dtype=np.int64)
        self.planes = self.gathered.planes(world)
        self.bonds, self.bond_ids = self.gathered.bonds(world)
        self._refresh_graph(columns.inverse_mass)
        spheres = int(np.count_nonzero(radius > 0.0))
        self.contacts = spheres > 0 or self.planes.offset.shape[0] > 0
        if spheres >= PARALLEL_MIN_SPHERES and threads_pay():
            if self.governor is None:
                self.governor = ThreadGovernor()
                self.load_kernels()
        else:
            self.governor = None

    def _refresh_graph(self, inverse_mass: np.ndarray) -> None:
        """The bonds' components and elimination programs, computed again only when the bonds or
        the movability of their ends change (rows moving changes neither)."""
        bonds = self.bonds
        movable = inverse_mass[bonds.a] > 0.0
        joined = bonds.b >= 0
        movable_b = np.zeros_like(movable)
        movable_b[joined] = inverse_mass[bonds.b[joined]] > 0.0
        ends = np.packbits(np.concatenate([movable, movable_b])).tobytes()
        key = (self.world.constraint_version, ends)
        if key != self._graph_key:
            self._graph_key = key
            self.graph = bond_graph(bonds, inverse_mass)

    # --- the stage ------------------------------------------------------------------------------

    def constrain(self, columns: Columns, start: State, dt: float) -> None:
        self._refresh(columns)
        settings = self.settings
        pairs = (
            settings.restitution,
            settings.friction,
            settings.threshold(dt, self.gravity_norm),
            settings.iterations,
        )
        governor = self.governor
        threads = governor is not None and governor.threads
        began = perf_counter()
        self.last = solve(
            start.position, start.velocity, columns.state.position, columns.state.velocity,
            columns.inverse_mass, self.radius, self.id_order, self.planes, self.bonds, pairs,
            float(dt), self.scratch, threads, self.timings, self.graph, self.contacts,
        )  # fmt: skip
        if governor is not None:
            governor.observe(perf_counter() - began)
        self.achieved.add(self.last, self.bonds.a.shape[0] > 0, self.contacts)

    def load_kernels(self) -> None:
        """Load both ways' kernels now, not inside the step where the governor first switches."""
        from motes.systems.constraints.load import load_kernels

        load_kernels()

    def describe(self) -> str:
        spheres = int(np.count_nonzero(self.radius > 0.0))
        rods = int(np.count_nonzero(~self.bonds.is_cable))
        cables = int(self.bonds.is_cable.shape[0]) - rods
        return (
            f"{spheres} spheres, {self.planes.offset.shape[0]} planes, {rods} rods, {cables} "
            f"cables; {self.settings.iterations} sweep(s); last step {self.last.contacts} contacts"
        )


def gather_planes(world: WorldView) -> Planes:
    """The world's planes as arrays, by entity id."""
    found: list[tuple[int, Any]] = world.query(Plane)
    if not found:
        return no_planes()
    planes = [plane for _, plane in found]
    return Planes(
        np.array([p.normal for p in planes], dtype=np.float64).reshape(-1, 3),
        np.array([p.offset for p in planes], dtype=np.float64),
        np.array([p.restitution for p in planes], dtype=np.float64),
        np.array([p.friction for p in planes], dtype=np.float64),
    )


class BondsById(NamedTuple):
    """The world's rods and cables: their entity ``ids`` (int64 (L,), ascending) and the solver's
    table of them with the ends as entity ids, not rows (rows move, ids stay; b = -1: to a
    point)."""

    ids: np.ndarray
    by_id: Bonds


def gather_bonds(world: WorldView) -> BondsById:
    """The world's rods and cables (a Python pass over them: see :class:`Gathered`)."""
    found = sorted([*world.query(Rod), *world.query(Cable)], key=lambda pair: pair[0])
    bonds = [bond for _, bond in found]
    return BondsById(
        np.array([entity for entity, _ in found], dtype=np.int64),
        Bonds(
            np.array([bond.a for bond in bonds], dtype=np.int64),
            np.array([-1 if bond.b is None else bond.b for bond in bonds], dtype=np.int64),
            np.array([bond.point or (0.0, 0.0, 0.0) for bond in bonds]).reshape(-1, 3),
            np.array([bond.length for bond in bonds], dtype=np.float64),
            np.array([isinstance(bond, Cable) for bond in bonds], dtype=np.bool_),
            np.array([getattr(bond, "restitution", 0.0) for bond in bonds], dtype=np.float64),
        ),
    )


def bond_rows(world: WorldView, bonds: BondsById) -> Bonds:
    """``bonds`` with their ends as the particles' rows now, in the solver's table."""
    if not bonds.ids.shape[0]:
        return no_bonds()
    by_id = bonds.by_id
    b = np.full(by_id.b.shape[0], -1, dtype=np.int64)
    joined = by_id.b >= 0
    if joined.any():
        b[joined] = world.rows(by_id.b[joined])
    return by_id._replace(a=np.ascontiguousarray(world.rows(by_id.a), dtype=np.int64), b=b)


class Gathered:
    """A world's planes and rods and cables as arrays, gathered again only when one comes or
    goes (``world.constraint_version``: they are frozen, so nothing else changes them). A
    changing world (sparks spawned and expiring every frame beside a rope bridge) then pays
    for its planes and bonds once, not on every frame; only the rows of the bonds' ends are
    looked up again (vectorised), for rows move when particles come and go."""

    def __init__(self) -> None:
        self._version = -1
        self._gathered: tuple[Planes, BondsById] | None = None

    def _of(self, world: WorldView) -> tuple[Planes, BondsById]:
        version = world.constraint_version
        if self._gathered is None or version != self._version:
            self._gathered, self._version = (gather_planes(world), gather_bonds(world)), version
        return self._gathered

    def planes(self, world: WorldView) -> Planes:
        """The world's planes as arrays, by entity id."""
        return self._of(world)[0]

    def bonds(self, world: WorldView) -> tuple[Bonds, np.ndarray]:
        """The world's rods and cables as one table by entity id, ends as rows; and their ids."""
        bonds = self._of(world)[1]
        return bond_rows(world, bonds), bonds.ids
