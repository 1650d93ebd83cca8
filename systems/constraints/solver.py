"""One step of contacts, rods and cables on plain arrays: :func:`solve` corrects the state in
place.

The kernels are in :mod:`~motes.systems.constraints.grid` (broadphase),
:mod:`~motes.systems.constraints.bond_solve` and :mod:`~motes.systems.constraints.bonds` (rods
and cables, exact) and :mod:`~motes.systems.constraints.passes` (the contacts' sweeps); this
module sizes the scratch, calls them in order and reads their counters. The method and its
derivations are in docs/physics.md.
"""

from __future__ import annotations

import time
from typing import NamedTuple

import numpy as np

from motes.systems.constraints import bond_solve, grid, passes
from motes.systems.constraints.bond_graph import (
    MEMBERS,
    SLOT_START,
    BondGraph,
    PackedGraph,
    build_bond_graph,
    end_rows,
    field,
    no_bond_graph,
    pack,
)

MARGIN = 1.1
"""A pair is a candidate while |x_a - x_b| < MARGIN (r_a + r_b), a plane candidate while its gap
is below (MARGIN - 1) 2 r; the grid's cell is MARGIN 2 r_max. It must exceed 1 so that the
corrections of a sweep reach pairs that were apart at the integrated positions; 1.1 settles a
pile fastest for its cost (docs/physics.md)."""


class Planes(NamedTuple):
    """normal float64 (P, 3), unit; offset (P,) m; restitution (P,); friction (P,): in the
    solve order (entity id)."""

    normal: np.ndarray
    offset: np.ndarray
    restitution: np.ndarray
    friction: np.ndarray


class Bonds(NamedTuple):
    """Rods and cables in the solve order (entity id): rows ``a``, ``b`` int64 (L,) (b = -1: to
    ``point`` (L, 3), m), ``length`` (L,) m, ``is_cable`` bool (L,), ``restitution`` (L,)."""

    a: np.ndarray
    b: np.ndarray
    point: np.ndarray
    length: np.ndarray
    is_cable: np.ndarray
    restitution: np.ndarray


def no_planes() -> Planes:
    return Planes(np.zeros((0, 3)), np.zeros(0), np.zeros(0), np.zeros(0))


def no_bonds() -> Bonds:
    none = np.zeros(0, dtype=np.int64)
    return Bonds(none, none.copy(), np.zeros((0, 3)), np.zeros(0), np.zeros(0, bool), np.zeros(0))


def bond_graph(bonds: Bonds, inverse_mass: np.ndarray) -> PackedGraph:
    """The components and elimination programs of ``bonds`` (rows) with these inverse masses
    (float64 (N,), 1/kg), packed for the kernels
    (:func:`~motes.systems.constraints.bond_graph.build_bond_graph`)."""
    return pack(unpacked_bond_graph(bonds, inverse_mass))


def unpacked_bond_graph(bonds: Bonds, inverse_mass: np.ndarray) -> BondGraph:
    """:func:`bond_graph` before packing (readable fields, for tests and tools)."""
    if not bonds.a.shape[0]:
        return no_bond_graph()
    joined = bonds.b >= 0
    movable_b = np.zeros(bonds.b.shape[0], dtype=np.bool_)
    movable_b[joined] = inverse_mass[bonds.b[joined]] > 0.0
    return build_bond_graph(bonds.a, bonds.b, inverse_mass[bonds.a] > 0.0, movable_b)


class Diagnostics(NamedTuple):
    """What one :func:`solve` did. Contacts count the candidates that touched or were corrected
    in some sweep (the ones the velocity pass solved); taut links count rods and taut cables."""

    pair_candidates: int
    plane_candidates: int
    pair_contacts: int
    plane_contacts: int
    taut_links: int
    max_penetration: float
    """Deepest remaining overlap (m) over all candidates at the end of the step, 0 if none."""
    link_residual: float = 0.0
    """Largest |length - l| / l over the rods and taut cables at the end of the step."""
    capped_components: int = 0
    """Components of bonds whose solve stopped at a cap this step (above the tolerance)."""
    fallbacks: int = 0
    """Components solved by the fallback projection this step (no root along the start
    directions)."""
    prestabilised: int = 0
    """Bonds or components whose start-of-step violation was projected out this step."""
    bond_iterations: int = 0
    """Newton (and fallback) iterations of the components' position solves this step."""

    @property
    def contacts(self) -> int:
        return self.pair_contacts + self.plane_contacts


NOTHING = Diagnostics(0, 0, 0, 0, 0, 0.0)


class Scratch:
    """Working arrays of the solver; they grow when a step needs more and never shrink, so a
    steady state allocates nothing. They carry nothing from one step to the next that the
    results depend on (no cached impulses, no warm start): any Scratch gives the same bits."""

    GROWTH = 2
    """Buffers that overflow are regrown to this many times what was needed."""

    def __init__(self) -> None:
        self.particles = -1
        self.cells = -1
        self.pair_cap = 0
        self.plane_cap = 0
        self.graph: PackedGraph | None = None
        self.bonds: Bonds | None = None
        self.bounds = np.zeros(7)
        self.counts = np.zeros((2, 5), dtype=np.int64)
        self.stats = np.zeros((3, 4))
        self.sides = np.zeros(4, dtype=np.int64)
        self.k_lo = np.zeros(3, dtype=np.int64)
        self.dims = np.ones(3, dtype=np.int64)
        self.wrap = np.zeros(3, dtype=np.bool_)
        self.ensure_particles(0)
        self.ensure_cells(1)
        self.ensure_pairs(64)
        self.ensure_planes(64)
        self.ensure_bonds(pack(no_bond_graph()), no_bonds())
        self.grow_events = 0
        """How many times a buffer had to grow (memory is flat once this stops rising)."""

    def ensure_particles(self, n: int) -> None:
        if n <= self.particles:
            return
        self.particles = n
        self.x_int = np.zeros((n, 3))
        self.v_int = np.zeros((n, 3))
        self.corrected = np.zeros(n, dtype=np.uint8)
        self.x0_copy = np.zeros((n, 3))
        self.side = np.zeros(n, dtype=np.uint8)
        self.rows = np.zeros(n, dtype=np.int64)
        self.points = np.zeros(n, dtype=np.int64)
        self.cell_of = np.zeros(n, dtype=np.int64)
        self.sorted_x = np.zeros((n, 3))
        self.sorted_row = np.zeros(n, dtype=np.int64)
        self.sorted_r = np.zeros(n)

    def ensure_cells(self, cells: int) -> None:
        if cells <= self.cells:
            return
        self.cells = cells
        self.cell_start = np.zeros(cells + 1, dtype=np.int64)
        self.cursor = np.zeros(cells, dtype=np.int64)

    def ensure_pairs(self, cap: int) -> None:
        if cap <= self.pair_cap:
            return
        self.pair_cap = cap
        self.raw_a = np.zeros((2, cap), dtype=np.int64)
        self.raw_b = np.zeros((2, cap), dtype=np.int64)
        self.pa = np.zeros((2, cap), dtype=np.int64)
        self.pb = np.zeros((2, cap), dtype=np.int64)
        self.pair_active = np.zeros((2, cap), dtype=np.uint8)
        self.pair_jn = np.zeros((2, cap))
        self.pair_jt = np.zeros((2, cap))

    def ensure_planes(self, cap: int) -> None:
        if cap <= self.plane_cap:
            return
        self.plane_cap = cap
        self.cp = np.zeros((2, cap), dtype=np.int64)
        self.ci = np.zeros((2, cap), dtype=np.int64)
        self.plane_active = np.zeros((2, cap), dtype=np.uint8)
        self.plane_jn = np.zeros((2, cap))
        self.plane_jt = np.zeros((2, cap))

    def ensure_bonds(self, graph: PackedGraph, bonds: Bonds) -> None:
        """Working arrays for ``bonds`` (rows) of ``graph``, made again when either changes."""
        if graph is self.graph and bonds is self.bonds:
            return
        self.graph, self.bonds = graph, bonds
        sizes = np.diff(graph.layout)
        positions = int(sizes[MEMBERS])
        slots = int(field(graph, "slot_start")[-1]) if sizes[SLOT_START] else 0
        rows = end_rows(graph, bonds.a, bonds.b)
        self.bond = bond_solve.bond_work(bonds.a.shape[0], positions, slots, rows)

    def nbytes(self) -> int:
        """Bytes held in the scratch arrays."""
        return sum(a.nbytes for a in vars(self).values() if isinstance(a, np.ndarray))


def _bin(x, radius, inverse_mass, order, s: Scratch) -> tuple[int, int, int] | None:
    """Split the rows into spheres and points, lay the grid and counting-sort the spheres;
    returns (spheres M, points P, first cell of side 1), or None if a sphere's position is not
    finite (the state has blown up: the contacts are left alone, and the blow-up guard stops the
    run after the step with its message)."""
    s.ensure_particles(x.shape[0])
    count, point_count, finite = grid.grid_bounds(
        x, radius, inverse_mass, order, s.rows, s.points, s.side, s.bounds
    )
    if not finite:
        return None
    c_half = 0
    if count > 0:
        cell = grid.grid_layout(s.bounds, MARGIN, count, s.k_lo, s.dims, s.wrap)
        cells = int(s.dims[0] * s.dims[1] * s.dims[2])
        if cells > s.cells:
            s.grow_events += 1
            s.ensure_cells(cells)
        sorted_ = (s.sorted_x, s.sorted_row, s.sorted_r, s.side)
        cells_ = (s.cell_of, s.cell_start, s.cursor)
        layout = (s.k_lo, s.dims, s.wrap)
        c_half = grid.bin_particles(x, radius, s.rows, count, cell, *layout, *cells_, *sorted_)
    split = int(s.cell_start[c_half]) if count > 0 else 0
    s.sides[:] = (count, split, point_count, point_count // 2)
    return count, point_count, c_half


def _search(x, v, radius, inverse_mass, planes, count, points, c_half, s, threads) -> None:
    """The candidate search (and start-of-solve copies), regrowing the buffers on overflow:
    first the copies and the plane candidates, then the pair search, in two parts each."""
    prepare = grid.prepare_parallel if threads else grid.prepare_serial
    search = grid.candidates_parallel if threads else grid.candidates_serial
    while True:
        prepare(
            x, v, radius, inverse_mass, count, c_half, s.cell_start, s.sorted_x, s.sorted_row,
            s.sorted_r, points, s.points, MARGIN, planes.normal, planes.offset, s.x_int, s.v_int,
            s.corrected, s.cp, s.ci, s.counts,
        )  # fmt: skip
        most_planes = max(int(s.counts[0, 3]), int(s.counts[1, 3]))
        if most_planes <= s.plane_cap:
            break
        s.grow_events += 1  # nothing was written to x or v: simply prepare again
        s.ensure_planes(Scratch.GROWTH * most_planes)
    while True:
        search(
            inverse_mass, count, c_half, s.dims, s.wrap, s.cell_start, s.sorted_x, s.sorted_row,
            s.sorted_r, s.side, MARGIN, s.raw_a, s.raw_b, s.pa, s.pb, s.counts,
        )  # fmt: skip
        most_pairs = max(int(s.counts[0, 4]), int(s.counts[1, 4]))
        if most_pairs <= s.pair_cap:
            break
        s.grow_events += 1
        s.ensure_pairs(Scratch.GROWTH * most_pairs)


PHASES = ("grid", "pairs", "bonds", "sweep", "velocity")
"""Keys of the ``timings`` dict :func:`solve` adds seconds to (``bonds``: the rods' and cables'
position solves, pre-stabilisation included; their velocity solves count under ``velocity``)."""


def _prestabilise(x0, x, inverse_mass, bonds: Bonds, graph: PackedGraph, s: Scratch):
    """x0, or the scratch's copy of it projected onto the bonds (x moved by as much) when some
    bond is violated at the start of the step (bond_solve.prestabilise)."""
    if not bonds.a.shape[0]:
        return x0
    copy = s.x0_copy[: x0.shape[0]]
    if bond_solve.prestabilise(graph, bonds, inverse_mass, s.bond, x0, copy, x):
        return copy
    return x0


def _bond_positions(x, x0, inverse_mass, bonds: Bonds, graph: PackedGraph, s: Scratch, first):
    if bonds.a.shape[0]:
        bond_solve.solve_positions(graph, bonds, inverse_mass, s.bond, x, x0, s.corrected, first)


def _bond_velocities(x, v, v0, inverse_mass, bonds: Bonds, graph: PackedGraph, s: Scratch,
                     threshold) -> float:  # fmt: skip
    if not bonds.a.shape[0]:
        return 0.0
    residual = bond_solve.solve_velocities(graph, bonds, inverse_mass, s.bond, x, v, v0, s.v_int,
                                           threshold)  # fmt: skip
    return float(residual)


def solve(
    x0: np.ndarray,
    v0: np.ndarray,
    x: np.ndarray,
    v: np.ndarray,
    inverse_mass: np.ndarray,
    radius: np.ndarray,
    order: np.ndarray,
    planes: Planes,
    bonds: Bonds,
    settings: tuple[float, float, float, int],
    dt: float,
    scratch: Scratch,
    threads: bool = False,
    timings: dict[str, float] | None = None,
    graph: PackedGraph | None = None,
    contacts: bool | None = None,
) -> Diagnostics:
    """Solve one step's contacts, rods and cables, in place on ``x`` and ``v``.

    x0, v0: float64 (N, 3), positions (m) and velocities (m/s) at the start of the step; x, v:
    the same after the integrate stage, changed in place. inverse_mass: float64 (N,), 1/kg (0:
    immovable); radius: float64 (N,), m (0: a point); order: int64 (L,), the live rows in
    entity-id order (the canonical order the grid is filled in). settings: the pairs'
    (restitution, friction, restitution threshold m/s, iterations). dt in s.
    ``threads``: run the sides on two threads (else in turn on one): the same bits either way.
    ``timings``: if given, seconds per phase (:data:`PHASES`) are added to it. ``graph``: the
    bonds' :func:`bond_graph` for these inverse masses, ``contacts``: whether any particle has a
    radius or any plane exists (each computed here if not given).
    Rows no constraint corrected keep the bits of x and v.
    """
    restitution, friction, threshold, iterations = settings
    clock = time.perf_counter if timings is not None else None
    t0 = clock() if clock else 0.0
    s = scratch
    graph = bond_graph(bonds, inverse_mass) if graph is None else graph
    s.ensure_bonds(graph, bonds)
    s.ensure_particles(x.shape[0])
    s.bond.counts[:] = 0
    if contacts is None:
        contacts = bool(planes.offset.shape[0]) or bool(np.any(radius > 0.0))
    if not contacts:
        copy = s.x0_copy[: x0.shape[0]]
        residual = bond_solve.step_bonds(
            graph, bonds, inverse_mass, s.bond, x0, v0, x, v, copy, s.x_int, s.v_int, s.corrected,
            float(dt), threshold, iterations,
        )  # fmt: skip
        s.counts[:] = 0
        s.stats[:] = 0.0
        if clock is not None and timings is not None:
            timings["bonds"] = timings.get("bonds", 0.0) + clock() - t0
        return _diagnostics(s, bonds.a.shape[0], float(residual))
    x0 = _prestabilise(x0, x, inverse_mass, bonds, graph, s)
    t1 = clock() if clock else 0.0
    binned = _bin(x, radius, inverse_mass, order, s)
    if binned is None:
        return NOTHING
    count, points, c_half = binned
    t2 = clock() if clock else 0.0
    _search(x, v, radius, inverse_mass, planes, count, points, c_half, s, threads)
    t3 = clock() if clock else 0.0
    sweep = passes.sweep_parallel if threads else passes.sweep_serial
    in_bonds = t1 - t0
    for it in range(iterations):
        began = clock() if clock else 0.0
        _bond_positions(x, x0, inverse_mass, bonds, graph, s, it == 0)
        in_bonds += (clock() - began) if clock else 0.0
        sweep(
            s.counts, s.pa, s.pb, s.cp, s.ci, s.sides, s.sorted_row, s.points, x, x0, v, s.x_int,
            inverse_mass, radius, friction, planes.normal, planes.offset, planes.friction,
            s.pair_active, s.plane_active, s.corrected, it == 0, it == iterations - 1, dt,
        )  # fmt: skip
    t4 = clock() if clock else 0.0
    velocity = passes.velocity_parallel if threads else passes.velocity_serial
    residual = 0.0
    for it in range(iterations):
        residual = _bond_velocities(x, v, v0, inverse_mass, bonds, graph, s, threshold)
        velocity(
            s.counts, s.pa, s.pb, s.cp, s.ci, x, x0, v, v0, s.v_int, inverse_mass, radius,
            restitution, friction, threshold, planes.normal, planes.offset, planes.restitution,
            planes.friction, s.pair_active, s.plane_active, s.pair_jn, s.pair_jt, s.plane_jn,
            s.plane_jt, it == 0, s.stats,
        )  # fmt: skip
    if clock is not None and timings is not None:
        sweeps = t4 - t3 - (in_bonds - (t1 - t0))
        spans = (t2 - t1, t3 - t2, in_bonds, sweeps, clock() - t4)
        for key, seconds in zip(PHASES, spans, strict=True):
            timings[key] = timings.get(key, 0.0) + seconds
    return _diagnostics(s, bonds.a.shape[0], residual)


def _diagnostics(s: Scratch, bond_count: int, residual: float) -> Diagnostics:
    # As Python numbers: numpy calls on these small arrays cost more than the sums.
    counts, st = s.counts.tolist(), s.stats.tolist()
    taut = int(np.count_nonzero(s.bond.active[:bond_count])) if bond_count > 0 else 0
    fell_back, capped, prestabilised, iterations = s.bond.counts.tolist()
    return Diagnostics(
        pair_candidates=sum(counts[0][:3]) + sum(counts[1][:3]),
        plane_candidates=counts[0][3] + counts[1][3],
        pair_contacts=int(st[0][2] + st[1][2] + st[2][2]),
        plane_contacts=int(st[0][3] + st[1][3]),
        taut_links=taut,
        max_penetration=float(max(st[0][0], st[1][0], st[2][0], st[0][1], st[1][1], 0.0)),
        link_residual=residual,
        capped_components=capped,
        fallbacks=fell_back,
        prestabilised=prestabilised,
        bond_iterations=iterations,
    )


def pair_candidates(
    x: np.ndarray,
    radius: np.ndarray,
    inverse_mass: np.ndarray,
    order: np.ndarray | None = None,
    threads: bool = False,
) -> np.ndarray:
    """The pair candidates of positions ``x`` (float64 (N, 3), m) as :func:`solve` would find
    them, int64 (K, 2) rows (a, b) in the order one thread solves them: the crossing group,
    then side 0's, then side 1's, each part 0's pairs before part 1's. For tests and tools."""
    s = Scratch()
    rows = np.arange(x.shape[0]) if order is None else order
    binned = _bin(x, radius, inverse_mass, rows, s)
    if binned is None:
        raise FloatingPointError("a particle with a radius has a non-finite position")
    count, points, c_half = binned
    _search(x, np.zeros_like(x), radius, inverse_mass, no_planes(), count, points, c_half, s,
            threads)  # fmt: skip
    out = []
    for group in (2, 0, 1):
        for t in range(2):
            start = int(s.counts[t, :group].sum())
            stop = start + int(s.counts[t, group])
            out.append(np.column_stack([s.pa[t, start:stop], s.pb[t, start:stop]]))
    return np.concatenate(out).astype(np.int64)
