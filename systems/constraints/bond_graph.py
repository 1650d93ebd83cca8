"""The structure of the exact bond solve: connected components of rods and cables, and for each
component of more than one bond an elimination program for its linearised system.

Two bonds are coupled when they share a movable particle (an immovable end, or a fixed point,
couples nothing: it does not move). A component's Newton step solves A dlambda = -C with

    A_st = sum over the particles p shared by bonds s and t of  sigma_s sigma_t w_p (u_s . n_t)

(sigma = +1 at a bond's end a, -1 at its end b; w_p the inverse mass; u_s the bond's direction
now, n_t the direction the correction moves along: docs/physics.md). Its sparsity pattern is the
bonds' line graph, fixed while the bonds and the ends' movability are. The program eliminates
the bonds from the leaves of the particle graph inwards (a chain or a tree entirely, with no
fill: linear time), then what remains, the loops (a bridge, a net), in a minimum-degree order
with the fill that makes; ties go to the lower position in the table, so to the lower id.

This module computes, once per structure, the order, the filled pattern's value slots and the
flat lists of operations that the kernels of :mod:`~motes.systems.constraints.bond_solve`
execute: an LU factorisation without pivoting on the pattern (A is close to symmetric positive
definite, and exactly so in the projection and velocity solves), the two triangular solves and
the assembly of A.

Arrays (int64 unless said): positions ``pos`` are indices in elimination order over all
components, component c holding [comp_start[c], comp_start[c + 1]).
"""

from __future__ import annotations

import heapq
from typing import NamedTuple

import numpy as np


class BondGraph(NamedTuple):
    """What :func:`build_bond_graph` computes (see the module docstring).

    singles (S,): the bonds alone in their component, in table order (solved in closed form).
    comp_start (C + 1,): positions of each multi-bond component; members (M,): the bond at each
    position; diag (M,): its diagonal slot; slot_start (C + 1,): each component's slots.
    Elimination of position k: entries [elim_start[k], elim_start[k + 1]) of elim_node (the
    later positions i it is coupled to), elim_lower (slot of L_ik), elim_upper (slot of U_ki);
    updates [update_start[k], update_start[k + 1]) of update_target -= update_lower x
    update_upper (slots).
    Assembly of component c: items [assembly_start[c], assembly_start[c + 1]) add sign
    (float64) w_p (u_s . n_t) to slot, s and t the bonds, end_s and end_t (0: a, 1: b) which of
    their ends p is. particle_start (C + 1,): each component's movable particles, given as
    (particle_bond, particle_end). slots: the values a factorisation needs.
    """

    singles: np.ndarray
    comp_start: np.ndarray
    members: np.ndarray
    diag: np.ndarray
    slot_start: np.ndarray
    elim_start: np.ndarray
    elim_node: np.ndarray
    elim_lower: np.ndarray
    elim_upper: np.ndarray
    update_start: np.ndarray
    update_target: np.ndarray
    update_lower: np.ndarray
    update_upper: np.ndarray
    assembly_start: np.ndarray
    assembly_slot: np.ndarray
    assembly_s: np.ndarray
    assembly_t: np.ndarray
    assembly_end_s: np.ndarray
    assembly_end_t: np.ndarray
    assembly_sign: np.ndarray
    particle_start: np.ndarray
    particle_bond: np.ndarray
    particle_end: np.ndarray
    slots: int

    @property
    def components(self) -> int:
        """Components of more than one bond."""
        return self.comp_start.shape[0] - 1


class PackedGraph(NamedTuple):
    """A :class:`BondGraph` as the kernels take it: its int64 arrays one after the other in
    ``ints`` (array k is ints[layout[k]:layout[k + 1]], in the order of BondGraph's fields),
    its uint8 arrays likewise in ``flags`` (assembly_end_s, assembly_end_t, particle_end, at
    flag_layout) and ``sign``. (Five arguments instead of 23: a numba call types each argument,
    about 0.2 us an array, and the solve of a small rope is a few tens of us.)"""

    ints: np.ndarray
    layout: np.ndarray
    flags: np.ndarray
    flag_layout: np.ndarray
    sign: np.ndarray


INT_FIELDS = (
    "singles", "comp_start", "members", "diag", "slot_start", "elim_start", "elim_node",
    "elim_lower", "elim_upper", "update_start", "update_target", "update_lower", "update_upper",
    "assembly_start", "assembly_slot", "assembly_s", "assembly_t", "particle_start",
    "particle_bond",
)  # fmt: skip
FLAG_FIELDS = ("assembly_end_s", "assembly_end_t", "particle_end")
(
    SINGLES, COMP_START, MEMBERS, DIAG, SLOT_START, ELIM_START, ELIM_NODE, ELIM_LOWER, ELIM_UPPER,
    UPDATE_START, UPDATE_TARGET, UPDATE_LOWER, UPDATE_UPPER, ASSEMBLY_START, ASSEMBLY_SLOT,
    ASSEMBLY_S, ASSEMBLY_T, PARTICLE_START, PARTICLE_BOND,
) = range(len(INT_FIELDS))  # fmt: skip
"""Where each int64 field is in a PackedGraph (its layout index)."""
ASSEMBLY_END_S, ASSEMBLY_END_T, PARTICLE_END = range(len(FLAG_FIELDS))


def pack(graph: BondGraph) -> PackedGraph:
    """``graph`` in the kernels' form (see :class:`PackedGraph`)."""
    ints = [getattr(graph, name) for name in INT_FIELDS]
    flags = [getattr(graph, name) for name in FLAG_FIELDS]
    layout = np.cumsum([0] + [a.shape[0] for a in ints]).astype(np.int64)
    flag_layout = np.cumsum([0] + [a.shape[0] for a in flags]).astype(np.int64)
    return PackedGraph(
        np.concatenate(ints).astype(np.int64), layout,
        np.concatenate(flags).astype(np.uint8), flag_layout, graph.assembly_sign,
    )  # fmt: skip


def field(graph: PackedGraph, name: str) -> np.ndarray:
    """One of a packed graph's arrays by its BondGraph name (a view)."""
    if name in INT_FIELDS:
        k = INT_FIELDS.index(name)
        return graph.ints[graph.layout[k] : graph.layout[k + 1]]
    k = FLAG_FIELDS.index(name)
    return graph.flags[graph.flag_layout[k] : graph.flag_layout[k + 1]]


def end_rows(graph: PackedGraph, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The rows of the components' particles (int64 (P,)) and of each assembly item's particle
    (int64 (Q,)) for bonds with ends at rows ``a``, ``b``: what the kernels index, looked up
    again whenever rows move (the graph itself does not change then)."""
    bond, end = field(graph, "particle_bond"), field(graph, "particle_end")
    particle = np.where(end == 0, a[bond], b[bond]).astype(np.int64)
    bond, end = field(graph, "assembly_s"), field(graph, "assembly_end_s")
    assembly = np.where(end == 0, a[bond], b[bond]).astype(np.int64)
    return particle, assembly


def _int(values: list[int]) -> np.ndarray:
    return np.array(values, dtype=np.int64)


def no_bond_graph() -> BondGraph:
    empty = np.zeros(0, dtype=np.int64)
    one = np.zeros(1, dtype=np.int64)
    return BondGraph(
        empty, one, empty, empty, one, one, empty, empty, empty, one, empty, empty, empty, one,
        empty, empty, empty, np.zeros(0, np.uint8), np.zeros(0, np.uint8), np.zeros(0), one,
        empty, np.zeros(0, np.uint8), 0,
    )  # fmt: skip


def _components(ends: list[list[tuple[int, int, int]]], count: int) -> list[list[int]]:
    """Bonds grouped by shared movable particles, each group in table order, groups by their
    first bond. ``ends[p]``: the (bond, end, sign) incidences of particle p."""
    parent = list(range(count))

    def root(s: int) -> int:
        while parent[s] != s:
            parent[s] = parent[parent[s]]
            s = parent[s]
        return s

    for incidences in ends:
        first = root(incidences[0][0])
        for bond, _, _ in incidences[1:]:
            other = root(bond)
            if other != first:
                parent[max(other, first)] = min(other, first)
                first = min(other, first)
    groups: dict[int, list[int]] = {}
    for s in range(count):
        groups.setdefault(root(s), []).append(s)
    return sorted(groups.values(), key=lambda group: group[0])


def _leaves_first(group: list[int], particles: list[list[tuple[int, int, int]]]) -> list[int]:
    """Local indices of the bonds that can be eliminated from the leaves of the particle graph
    inwards (a bond with an end that nothing else holds: a fixed point, an immovable particle,
    or a particle of no other remaining bond), in that order, lowest bond first among the
    ready. Eliminating such a bond adds no fill: the bonds it is coupled to all share its other
    end, so they are coupled to each other already. A chain or a tree is eliminated entirely;
    what remains has loops."""
    local = {s: i for i, s in enumerate(group)}
    holders: dict[tuple[int, int], int] = {}  # a bond end -> its particle's index
    remaining = []  # per particle: how many remaining bonds hold it
    for p, incidences in enumerate(particles):
        remaining.append(len(incidences))
        for s, end, _ in incidences:
            holders[(local[s], end)] = p

    def free_ends(i: int) -> int:
        return sum(1 for end in (0, 1) if holders.get((i, end)) is None
                   or remaining[holders[(i, end)]] == 1)  # fmt: skip

    ready = [i for i in range(len(group)) if free_ends(i) > 0]
    heapq.heapify(ready)
    done = [False] * len(group)
    order = []
    while ready:
        i = heapq.heappop(ready)
        if done[i]:
            continue
        done[i] = True
        order.append(i)
        for end in (0, 1):
            held = holders.get((i, end))
            if held is None:
                continue
            remaining[held] -= 1
            if remaining[held] == 1:
                for s, _, _ in particles[held]:
                    if not done[local[s]]:
                        heapq.heappush(ready, local[s])
    return order


def _elimination_order(
    neighbours: list[set[int]], first: list[int]
) -> tuple[list[int], list[list[int]]]:
    """An elimination order of the graph (local indices): ``first`` (eliminated with no fill),
    then minimum degree (ties by index) on what remains; and for each eliminated node, in that
    order, its neighbours not yet eliminated (which become a clique: the fill)."""
    adjacency = [set(n) for n in neighbours]
    done = [False] * len(adjacency)
    order: list[int] = []
    later: list[list[int]] = []

    def eliminate(node: int) -> set[int]:
        done[node] = True
        order.append(node)
        rest = adjacency[node]
        later.append(sorted(rest))
        for i in rest:
            adjacency[i].discard(node)
            adjacency[i] |= rest - {i}
        return rest

    for node in first:
        eliminate(node)
    heap = [(len(adjacency[i]), i) for i in range(len(adjacency)) if not done[i]]
    heapq.heapify(heap)
    while heap:
        degree, node = heapq.heappop(heap)
        if done[node] or degree != len(adjacency[node]):
            continue  # eliminated, or a stale entry
        for i in eliminate(node):
            heapq.heappush(heap, (len(adjacency[i]), i))
    return order, later


def build_bond_graph(
    a: np.ndarray, b: np.ndarray, movable_a: np.ndarray, movable_b: np.ndarray
) -> BondGraph:
    """The components and elimination programs of bonds with ends ``a``, ``b`` (int64 (L,),
    particle identities: rows or ids; b = -1 a fixed point) of which ``movable_a``,
    ``movable_b`` (bool (L,)) move. A bond with no movable end belongs to no component."""
    count = a.shape[0]
    by_particle: dict[int, list[tuple[int, int, int]]] = {}
    for s in range(count):
        if movable_a[s]:
            by_particle.setdefault(int(a[s]), []).append((s, 0, 1))
        if movable_b[s]:
            by_particle.setdefault(int(b[s]), []).append((s, 1, -1))
    ends = [by_particle[p] for p in sorted(by_particle)]
    # A bond without a movable end is a group of its own, and nothing to solve.
    groups = [g for g in _components(ends, count) if movable_a[g[0]] or movable_b[g[0]]]
    singles = [g[0] for g in groups if len(g) == 1]
    multi = [g for g in groups if len(g) > 1]
    particles_of: dict[int, list[list[tuple[int, int, int]]]] = {}
    component_of = {s: c for c, group in enumerate(multi) for s in group}
    for incidences in ends:
        c = component_of.get(incidences[0][0])
        if c is not None:
            particles_of.setdefault(c, []).append(incidences)
    program = _Program()
    for c, group in enumerate(multi):
        program.add(group, particles_of[c])
    return program.finish(_int(singles))


class _Program:
    """Accumulates the elimination programs of the components, field by field of
    :class:`BondGraph` (lists of numbers until :meth:`finish`)."""

    def __init__(self) -> None:
        self.f: dict[str, list] = {name: [] for name in (*INT_FIELDS, *FLAG_FIELDS)}
        for name in ("comp_start", "slot_start", "elim_start", "update_start",
                     "assembly_start", "particle_start"):  # fmt: skip
            self.f[name].append(0)
        self.f["assembly_sign"] = []
        self.slots = 0

    def add(self, group: list[int], particles: list[list[tuple[int, int, int]]]) -> None:
        """The program of one component: its bonds (table order) and, per movable particle,
        the (bond, end, sign) incidences."""
        f = self.f
        local = {s: i for i, s in enumerate(group)}
        neighbours: list[set[int]] = [set() for _ in group]
        for incidences in particles:
            for s, _, _ in incidences:
                for t, _, _ in incidences:
                    if s != t:
                        neighbours[local[s]].add(local[t])
        order, later = _elimination_order(neighbours, _leaves_first(group, particles))
        base = len(f["members"])
        position = {node: base + k for k, node in enumerate(order)}
        diag = {}
        pair: dict[tuple[int, int], tuple[int, int]] = {}  # (earlier, later) -> (L, U) slots
        for k in range(len(order)):
            diag[base + k] = self.slots
            self.slots += 1
            for i in later[k]:
                pair[(base + k, position[i])] = (self.slots, self.slots + 1)
                self.slots += 2

        def slot(row: int, column: int) -> int:
            if row == column:
                return diag[row]
            if row < column:
                return pair[(row, column)][1]  # U: the earlier position's row
            return pair[(column, row)][0]  # L: the later position's row

        for k, node in enumerate(order):
            pk = base + k
            f["members"].append(group[node])
            f["diag"].append(diag[pk])
            rows = sorted(position[i] for i in later[k])
            for i in rows:
                lower, upper = pair[(pk, i)]
                f["elim_node"].append(i)
                f["elim_lower"].append(lower)
                f["elim_upper"].append(upper)
                for j in rows:
                    f["update_target"].append(slot(i, j))
                    f["update_lower"].append(lower)
                    f["update_upper"].append(pair[(pk, j)][1])
            f["elim_start"].append(len(f["elim_node"]))
            f["update_start"].append(len(f["update_target"]))
        for incidences in particles:
            f["particle_bond"].append(incidences[0][0])
            f["particle_end"].append(incidences[0][1])
            for s, end_s, sign_s in incidences:
                for t, end_t, sign_t in incidences:
                    f["assembly_slot"].append(slot(position[local[s]], position[local[t]]))
                    f["assembly_s"].append(s)
                    f["assembly_t"].append(t)
                    f["assembly_end_s"].append(end_s)
                    f["assembly_end_t"].append(end_t)
                    f["assembly_sign"].append(float(sign_s * sign_t))
        f["comp_start"].append(len(f["members"]))
        f["assembly_start"].append(len(f["assembly_slot"]))
        f["particle_start"].append(len(f["particle_bond"]))
        f["slot_start"].append(self.slots)

    def finish(self, singles: np.ndarray) -> BondGraph:
        f = self.f
        arrays = {name: np.array(f[name], dtype=np.int64) for name in INT_FIELDS}
        arrays.update({name: np.array(f[name], dtype=np.uint8) for name in FLAG_FIELDS})
        arrays["singles"] = singles
        sign = np.array(f["assembly_sign"], dtype=np.float64)
        return BondGraph(**arrays, assembly_sign=sign, slots=self.slots)
