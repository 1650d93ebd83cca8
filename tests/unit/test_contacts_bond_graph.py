"""The bonds' components and elimination programs (systems/constraints/bond_graph.py), checked
against dense linear algebra: the program's assembly is the matrix of its definition, its
factorisation and substitutions solve it, chains and trees eliminate without fill."""

from __future__ import annotations

import numpy as np
import pytest

from motes.systems.constraints.bond_graph import BondGraph, build_bond_graph


def graph_of(a, b, fixed=()) -> BondGraph:
    """Bonds between particles a[s], b[s] (b = -1: a fixed point); ``fixed`` particles are
    immovable."""
    a, b = np.array(a, dtype=np.int64), np.array(b, dtype=np.int64)
    movable_a = ~np.isin(a, fixed)
    movable_b = (b >= 0) & ~np.isin(b, fixed)
    return build_bond_graph(a, b, movable_a, movable_b)


def chain(n: int):
    return list(range(n)), [-1, *range(n - 1)]


def tree(depth: int):
    """A binary tree of particles 1.. hung from particle 0 by bonds child -> parent."""
    count = 2 ** (depth + 1) - 1
    return list(range(1, count)), [(k - 1) // 2 for k in range(1, count)]


def net(side: int):
    """A side x side grid of particles, bonds along both axes (loops everywhere)."""
    a, b = [], []
    for i in range(side):
        for j in range(side):
            p = i * side + j
            if j + 1 < side:
                a.append(p), b.append(p + 1)
            if i + 1 < side:
                a.append(p), b.append(p + side)
    return a, b


def dense(graph: BondGraph, c: int, a, b, w, left, right) -> np.ndarray:
    """Component c's matrix from its definition: sum over shared movable particles p of
    sigma_s sigma_t w_p (left_s . right_t), in the component's elimination order."""
    members = graph.members[graph.comp_start[c] : graph.comp_start[c + 1]]
    out = np.zeros((members.shape[0], members.shape[0]))
    for i, s in enumerate(members):
        for j, t in enumerate(members):
            for end_s, p in enumerate((a[s], b[s])):
                for end_t, q in enumerate((a[t], b[t])):
                    if p == q and p >= 0:
                        sign = (1 if end_s == 0 else -1) * (1 if end_t == 0 else -1)
                        out[i, j] += sign * w[p] * (left[s] @ right[t])
    return out


def assembled(graph: BondGraph, c: int, a, b, w, left, right) -> np.ndarray:
    """The value slots the program's assembly fills (as the kernel does, all bonds active)."""
    value = np.zeros(graph.slots)
    for q in range(graph.assembly_start[c], graph.assembly_start[c + 1]):
        s, t = graph.assembly_s[q], graph.assembly_t[q]
        p = a[s] if graph.assembly_end_s[q] == 0 else b[s]
        assert p == (a[t] if graph.assembly_end_t[q] == 0 else b[t])
        value[graph.assembly_slot[q]] += graph.assembly_sign[q] * w[p] * (left[s] @ right[t])
    return value


def as_matrix(graph: BondGraph, c: int, value: np.ndarray) -> np.ndarray:
    """The slots read back as a dense matrix (positions relative to the component)."""
    lo, hi = graph.comp_start[c], graph.comp_start[c + 1]
    out = np.zeros((hi - lo, hi - lo))
    for k in range(lo, hi):
        out[k - lo, k - lo] = value[graph.diag[k]]
        for e in range(graph.elim_start[k], graph.elim_start[k + 1]):
            i = graph.elim_node[e]
            out[i - lo, k - lo] = value[graph.elim_lower[e]]
            out[k - lo, i - lo] = value[graph.elim_upper[e]]
    return out


def solve_with_program(graph: BondGraph, c: int, value: np.ndarray, rhs: np.ndarray):
    """The kernels' factorisation and substitutions, step for step in Python."""
    value, x = value.copy(), rhs.copy()
    lo, hi = graph.comp_start[c], graph.comp_start[c + 1]
    for k in range(lo, hi):
        pivot = value[graph.diag[k]]
        for e in range(graph.elim_start[k], graph.elim_start[k + 1]):
            value[graph.elim_lower[e]] /= pivot
        for q in range(graph.update_start[k], graph.update_start[k + 1]):
            value[graph.update_target[q]] -= (
                value[graph.update_lower[q]] * value[graph.update_upper[q]]
            )
    for k in range(lo, hi):
        for e in range(graph.elim_start[k], graph.elim_start[k + 1]):
            x[graph.elim_node[e] - lo] -= value[graph.elim_lower[e]] * x[k - lo]
    for k in range(hi - 1, lo - 1, -1):
        total = x[k - lo]
        for e in range(graph.elim_start[k], graph.elim_start[k + 1]):
            total -= value[graph.elim_upper[e]] * x[graph.elim_node[e] - lo]
        x[k - lo] = total / value[graph.diag[k]]
    return x


@pytest.mark.parametrize(
    "shape",
    [chain(12), tree(4), net(5), ([0, 0, 1, 2], [1, 1, 2, 0])],
    ids=["chain", "tree", "net", "loop+double"],
)
def test_the_program_assembles_and_solves_the_linearised_system(shape):
    a, b = (np.array(v) for v in shape)
    graph = graph_of(a, b)
    assert graph.components == 1 and graph.singles.shape[0] == 0
    rng = np.random.default_rng(4)
    particles = max(a.max(), b.max()) + 1
    w = rng.uniform(0.5, 2.0, particles)
    left = rng.normal(size=(a.shape[0], 3))
    right = left + 0.1 * rng.normal(size=left.shape)  # near, not equal: SHAKE's u and n
    expected = dense(graph, 0, a, b, w, left, right)
    value = assembled(graph, 0, a, b, w, left, right)
    assert np.allclose(as_matrix(graph, 0, value), expected, rtol=0, atol=1e-14)
    rhs = rng.normal(size=expected.shape[0])
    assert np.allclose(
        solve_with_program(graph, 0, value, rhs), np.linalg.solve(expected, rhs), rtol=1e-10
    )


@pytest.mark.parametrize("shape", [chain(50), tree(5)], ids=["chain", "tree"])
def test_chains_and_trees_eliminate_without_fill(shape):
    # Each coupling of two bonds (a shared particle of degree d couples d (d - 1) / 2 pairs)
    # appears once in the program; no elimination adds one: linear time.
    a, b = shape
    graph = graph_of(a, b)
    ends = np.concatenate([a, np.array(b)[np.array(b) >= 0]])
    degree = np.bincount(ends)
    couplings = int(np.sum(degree * (degree - 1) // 2))
    assert graph.elim_node.shape[0] == couplings
    assert graph.slots == len(a) + 2 * couplings


def test_components_split_at_immovable_particles_and_fixed_points():
    # Two chains hung from the same fixed point, a third joined to the second only through an
    # immovable particle 9, and a bond alone.
    a = [0, 1, 2, 3, 4, 5, 9, 7]
    b = [-1, 0, -1, 2, 9, 9, 6, -1]
    graph = graph_of(a, b, fixed=[9])
    members = [sorted(graph.members[graph.comp_start[c] : graph.comp_start[c + 1]].tolist())
               for c in range(graph.components)]  # fmt: skip
    assert members == [[0, 1], [2, 3]]
    # Bonds 4 and 5 end at the immovable particle only (each alone); bond 6 joins particle 6 to
    # it, bond 7 is particle 7's alone.
    assert graph.singles.tolist() == [4, 5, 6, 7]


def test_a_bond_with_no_movable_end_is_in_no_component():
    graph = graph_of([0, 1], [1, -1], fixed=[0, 1])
    assert graph.components == 0 and graph.singles.shape[0] == 0
