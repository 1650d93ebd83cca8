"""The exact solve of rods and taut cables, one connected component at a time
(:mod:`~motes.systems.constraints.bond_graph` gives the components and their elimination
programs; a bond alone in its component is solved in closed form by
:mod:`~motes.systems.constraints.bonds`).

Position level (SHAKE, solved exactly). The ends move along the bonds' start-of-step directions
n_s: x = x_int + W G lambda, G's column s being +n_s at end a and -n_s at end b; Newton's method
on C(x) = |x_a - x_b| - l = 0 with a direct solve of A dlambda = -C (A = J(x) W G, see the graph
module) until every |C_s| <= TOLERANCE l_s. When a step turns the bonds so far that no such
lambda exists (the iteration stops converging), the component falls back to the projection along
the current directions (Levenberg-Marquardt to the closest point in the mass metric:
A = J W J^T, always solvable; it damps a little: docs/physics.md). Cables are inequalities: a
cable is in the solve while taut; a taut cable whose multiplier would push is released and the
solve repeated, a slack one that ends stretched is added.

Velocity level (RATTLE, exact): J W J^T mu = goal - J v at the final positions sets every active
bond's relative velocity along it at once (0 for a rod, a taut cable's rebound); a cable whose
impulse would push is released.

Pre-stabilisation: a violation present at the start of the step (a scene that starts stretched,
a particle a game moved) is projected out of the start positions, and the integrated positions
moved by as much, before the step is solved: it never becomes velocity.

A ridge RIDGE (w_a + w_b) on the diagonal keeps a component whose bonds are redundant (a taut
straight chain between two fixed points, two rods over the same pair) solvable: its Newton step
is then the damped least-squares one. A component that cannot be closed (a loop of rods too
short) ends at a least-squares point of the projection (sum C^2 / (w_a + w_b) stationary: the
lengths' errors as small as they can be together), counted as capped; never a NaN.

Arrays: x, x0, v, v0, x_int, v_int float64 (N, 3) (m, m/s), rows; inverse_mass (N,) 1/kg;
corrected uint8 (N,). ``bonds``: the solver's table (rows a, b int64 (L,), b = -1 a fixed
``point`` (L, 3) m; ``length`` (L,) m; ``is_cable`` bool (L,); ``restitution`` (L,)). ``graph``:
a :class:`~motes.systems.constraints.bond_graph.PackedGraph`. ``work``: :class:`BondWork`. A
bond's direction u = (x_a - x_b) / |x_a - x_b|: u . (v_a - v_b) > 0 stretches, and lambda < 0
pulls the ends together.

A numba call with arrays (here tuples of them) as arguments costs their reference counting, more
than the work for one bond: the loops over bonds call no function with arrays (the separation
is written out in :func:`_measure`). The helpers are called once per component and iteration,
not inlined: inlining compiles a helper again at every call site. Flags and constants are passed
as typed values (np.bool_(True), not True): numba compiles a function again for each literal
argument it is called with.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from numba import njit

from motes.systems.constraints.bond_graph import (
    ASSEMBLY_S,
    ASSEMBLY_SLOT,
    ASSEMBLY_START,
    ASSEMBLY_T,
    COMP_START,
    DIAG,
    ELIM_LOWER,
    ELIM_NODE,
    ELIM_START,
    ELIM_UPPER,
    MEMBERS,
    PARTICLE_START,
    SINGLES,
    SLOT_START,
    UPDATE_LOWER,
    UPDATE_START,
    UPDATE_TARGET,
    UPDATE_UPPER,
)
from motes.systems.constraints.bonds import sweep_single_bonds, velocity_single_bonds
from motes.systems.constraints.pairs import rebound_speed

TOLERANCE = 1e-9
"""A component is solved when every active bond's |C| <= TOLERANCE x its length."""
SHAKE_CAP = 12
"""Newton iterations along the start directions before falling back to the projection."""
PROJECTION_CAP = 40
"""Gauss-Newton iterations of the projection before the solve counts as capped."""
ACTIVE_ROUNDS = 8
"""Rounds of the cables' active set (a cable released or added) a solve may take."""
RIDGE = 1e-10
"""Relative ridge on the diagonal (see the module docstring)."""

UNCHANGED, SOLVED, FELL_BACK, CAPPED = -1, 0, 1, 2
"""A component's outcome: nothing to do, converged along the start directions, converged by
the fallback projection, stopped at a cap."""


class BondWork(NamedTuple):
    """Working arrays of the bond solve (:func:`bond_work`). Per bond (L,): ``lam`` its
    multiplier, ``direction`` (L, 3) the one it corrects along, ``current`` (L, 3) its
    direction now, ``distance`` its length now (m), ``active`` uint8 (a rod always, a cable
    while taut), ``released`` uint8 (a taut cable the velocity step let go slack: its impulse
    would push; it stays taut for the count of taut bonds). Per position (M,): ``rhs``,
    ``lam_trial``, ``lam_best``. ``value`` (slots,): the factorised matrix. Per component
    particle (P, 3): ``saved`` (where its solve began), ``trial`` (where the projection's
    latest step began), ``best`` (SHAKE's best iterate), ``particle_row`` int64 (P,) its row;
    ``assembly_row`` int64 (Q,): the row of each assembly item's particle.
    ``counts`` int64 (4,): this step's components that fell back, that stopped at a cap, bonds
    or components pre-stabilised, and the position solves' iterations (factorisations)."""

    lam: np.ndarray
    direction: np.ndarray
    current: np.ndarray
    active: np.ndarray
    rhs: np.ndarray
    value: np.ndarray
    saved: np.ndarray
    counts: np.ndarray
    released: np.ndarray
    distance: np.ndarray
    trial: np.ndarray
    lam_trial: np.ndarray
    best: np.ndarray
    lam_best: np.ndarray
    particle_row: np.ndarray
    assembly_row: np.ndarray


def bond_work(
    bonds: int, positions: int, slots: int, rows: tuple[np.ndarray, np.ndarray]
) -> BondWork:
    """Zeroed working arrays; ``rows``: the particle and assembly rows of
    :func:`~motes.systems.constraints.bond_graph.end_rows`."""
    particles = rows[0].shape[0]
    return BondWork(
        np.zeros(bonds), np.zeros((bonds, 3)), np.zeros((bonds, 3)), np.zeros(bonds, np.uint8),
        np.zeros(positions), np.zeros(slots), np.zeros((particles, 3)),
        np.zeros(4, dtype=np.int64), np.zeros(bonds, np.uint8), np.zeros(bonds),
        np.zeros((particles, 3)), np.zeros(positions), np.zeros((particles, 3)),
        np.zeros(positions), *rows,
    )  # fmt: skip


@njit(cache=True, nogil=True, inline="always")
def _ints(graph, k):
    """Field k of the graph's int64 arrays (bond_graph.INT_FIELDS[k]), a view."""
    return graph.ints[graph.layout[k] : graph.layout[k + 1]]


@njit(cache=True, nogil=True)
def _measure(lo, hi, index, bonds, x, unit, distance, fallback):
    """For the bonds s = index[lo:hi]: distance[s] = |x_a - x_b| and unit[s] its direction
    (where that vanishes: fallback[s] if not zero, else +z). The separation is written out
    here, not called: a call with arrays in a per-bond loop costs their reference counting."""
    a, b, point = bonds.a, bonds.b, bonds.point
    for j in range(lo, hi):
        s = index[j]
        i, k = a[s], b[s]
        if k >= 0:
            dx, dy, dz = x[i, 0] - x[k, 0], x[i, 1] - x[k, 1], x[i, 2] - x[k, 2]
        else:
            dx, dy, dz = x[i, 0] - point[s, 0], x[i, 1] - point[s, 1], x[i, 2] - point[s, 2]
        dist = np.sqrt(dx * dx + dy * dy + dz * dz)
        distance[s] = dist
        if dist > 0.0:
            inverse = 1.0 / dist  # one division, not three: the loop is latency-bound
            unit[s, 0], unit[s, 1], unit[s, 2] = dx * inverse, dy * inverse, dz * inverse
        elif fallback[s, 0] ** 2 + fallback[s, 1] ** 2 + fallback[s, 2] ** 2 > 0.0:
            unit[s, 0], unit[s, 1], unit[s, 2] = fallback[s, 0], fallback[s, 1], fallback[s, 2]
        else:
            unit[s, 0], unit[s, 1], unit[s, 2] = 0.0, 0.0, 1.0


@njit(cache=True, nogil=True)
def _copy_particles(c, graph, row, source, target, to_saved):
    """Component c's particles (at rows ``row``, int64 (P,)): saved <- x (``to_saved``) or
    x <- saved."""
    particle_start = _ints(graph, PARTICLE_START)
    for q in range(particle_start[c], particle_start[c + 1]):
        p = row[q]
        for k in range(3):
            if to_saved:
                target[q, k] = source[p, k]
            else:
                target[p, k] = source[q, k]


@njit(cache=True, nogil=True)
def _residual(c, graph, bonds, inverse_mass, x, work):
    """The largest relative |C| of component c's active bonds at x (NaN propagates); fills rhs
    = -C (0 for an inactive bond), the bonds' current directions and distances."""
    return _residuals(c, graph, bonds, inverse_mass, x, work)[0]


@njit(cache=True, nogil=True)
def _residuals(c, graph, bonds, inverse_mass, x, work):
    """(:func:`_residual`, sum of C^2 / (w_a + w_b) over the active bonds: the merit whose
    stationary points the projection's damped steps end at)."""
    comp_start = _ints(graph, COMP_START)
    members = _ints(graph, MEMBERS)
    lo, hi = comp_start[c], comp_start[c + 1]
    active, length, rhs, distance = work.active, bonds.length, work.rhs, work.distance
    a, b = bonds.a, bonds.b
    _measure(lo, hi, members, bonds, x, work.current, distance, work.direction)
    worst = 0.0
    merit = 0.0
    for pos in range(lo, hi):
        s = members[pos]
        if not active[s]:
            rhs[pos] = 0.0
            continue
        error = distance[s] - length[s]
        rhs[pos] = -error
        relative = abs(error) / length[s]
        weight = inverse_mass[a[s]] + (inverse_mass[b[s]] if b[s] >= 0 else 0.0)
        merit += error * error / weight
        if not relative <= worst:
            worst = relative
    return worst, merit


@njit(cache=True, nogil=True)
def _assemble(c, graph, bonds, inverse_mass, left, right, work, velocity, damping):
    """work.value = component c's matrix, sum of sigma sigma w_p (left_s . right_t) over its
    active bonds (in the ``velocity`` step: not released), the ridge (and ``damping``, in the
    same relative units) on the diagonal, identity rows for the others."""
    assembly_s = _ints(graph, ASSEMBLY_S)
    assembly_slot = _ints(graph, ASSEMBLY_SLOT)
    assembly_t = _ints(graph, ASSEMBLY_T)
    assembly_row = work.assembly_row
    members = _ints(graph, MEMBERS)
    diag = _ints(graph, DIAG)
    slot_start = _ints(graph, SLOT_START)
    assembly_start = _ints(graph, ASSEMBLY_START)
    comp_start = _ints(graph, COMP_START)
    value, active, released = work.value, work.active, work.released
    a, b = bonds.a, bonds.b
    for q in range(slot_start[c], slot_start[c + 1]):
        value[q] = 0.0
    for q in range(assembly_start[c], assembly_start[c + 1]):
        s, t = assembly_s[q], assembly_t[q]
        if not (active[s] and active[t]):
            continue
        if velocity and (released[s] or released[t]):
            continue
        p = assembly_row[q]
        dot = left[s, 0] * right[t, 0] + left[s, 1] * right[t, 1] + left[s, 2] * right[t, 2]
        value[assembly_slot[q]] += graph.sign[q] * inverse_mass[p] * dot
    for pos in range(comp_start[c], comp_start[c + 1]):
        s = members[pos]
        if not active[s] or (velocity and released[s]):
            value[diag[pos]] = 1.0
            continue
        weight = inverse_mass[a[s]] + (inverse_mass[b[s]] if b[s] >= 0 else 0.0)
        value[diag[pos]] += (RIDGE + damping) * weight


@njit(cache=True, nogil=True)
def _factor(c, graph, value):
    """LU of component c's matrix in place, in elimination order; False at a pivot that is not
    positive and finite (the matrix is no longer near positive definite)."""
    diag = _ints(graph, DIAG)
    elim_start = _ints(graph, ELIM_START)
    elim_lower = _ints(graph, ELIM_LOWER)
    update_start = _ints(graph, UPDATE_START)
    update_target = _ints(graph, UPDATE_TARGET)
    update_lower = _ints(graph, UPDATE_LOWER)
    update_upper = _ints(graph, UPDATE_UPPER)
    comp_start = _ints(graph, COMP_START)
    for k in range(comp_start[c], comp_start[c + 1]):
        pivot = value[diag[k]]
        if not (pivot > 0.0 and pivot < np.inf):
            return False
        inverse = 1.0 / pivot
        for e in range(elim_start[k], elim_start[k + 1]):
            value[elim_lower[e]] *= inverse
        for q in range(update_start[k], update_start[k + 1]):
            value[update_target[q]] -= value[update_lower[q]] * value[update_upper[q]]
    return True


@njit(cache=True, nogil=True)
def _substitute(c, graph, value, rhs):
    """rhs = A^-1 rhs with the factors of :func:`_factor` (forward, then back)."""
    comp_start = _ints(graph, COMP_START)
    diag = _ints(graph, DIAG)
    elim_start = _ints(graph, ELIM_START)
    elim_node = _ints(graph, ELIM_NODE)
    elim_lower = _ints(graph, ELIM_LOWER)
    elim_upper = _ints(graph, ELIM_UPPER)
    lo, hi = comp_start[c], comp_start[c + 1]
    for k in range(lo, hi):
        y = rhs[k]
        if y != 0.0:
            for e in range(elim_start[k], elim_start[k + 1]):
                rhs[elim_node[e]] -= value[elim_lower[e]] * y
    for k in range(hi - 1, lo - 1, -1):
        total = rhs[k]
        for e in range(elim_start[k], elim_start[k + 1]):
            total -= value[elim_upper[e]] * rhs[elim_node[e]]
        rhs[k] = total / value[diag[k]]


@njit(cache=True, nogil=True)
def _move(c, graph, bonds, inverse_mass, along, work, x):
    """x_a += w_a dlambda_s along_s, x_b -= w_b dlambda_s along_s (dlambda in rhs); lam += it.
    Returns False if a coordinate became non-finite."""
    members = _ints(graph, MEMBERS)
    comp_start = _ints(graph, COMP_START)
    a, b, rhs, lam = bonds.a, bonds.b, work.rhs, work.lam
    total = 0.0
    for pos in range(comp_start[c], comp_start[c + 1]):
        s = members[pos]
        step = rhs[pos]
        if step == 0.0:
            continue
        lam[s] += step
        i, j = a[s], b[s]
        wa = inverse_mass[i] * step
        for k in range(3):
            x[i, k] += wa * along[s, k]
            total += x[i, k]
        if j >= 0:
            wb = inverse_mass[j] * step
            for k in range(3):
                x[j, k] -= wb * along[s, k]
                total += x[j, k]
    return np.isfinite(total)


@njit(cache=True, nogil=True)
def _shake(c, graph, bonds, inverse_mass, work, x):
    """Newton's method on component c along the start directions from x (lam accumulates the
    multipliers). Returns whether it converged. It gives up when an iteration does not halve
    the residual (no root exists along those directions), leaving its best iterate, and the
    multipliers there, in work.best and work.lam_best."""
    yes = np.bool_(True)
    no = np.bool_(False)
    undamped = np.float64(0.0)  # typed, not literal: one compilation
    comp_start = _ints(graph, COMP_START)
    members = _ints(graph, MEMBERS)
    lo, hi = comp_start[c], comp_start[c + 1]
    previous = np.inf
    best = np.inf
    for it in range(SHAKE_CAP + 1):
        worst = _residual(c, graph, bonds, inverse_mass, x, work)
        if worst < best:
            best = worst
            _copy_particles(c, graph, work.particle_row, x, work.best, yes)
            for pos in range(lo, hi):
                work.lam_best[pos] = work.lam[members[pos]]
        if worst <= TOLERANCE:
            return True
        if it == SHAKE_CAP or not worst < np.inf:
            return False
        if it >= 1 and not worst < 0.5 * previous:
            return False
        previous = worst
        _assemble(c, graph, bonds, inverse_mass, work.current, work.direction, work, no, undamped)
        work.counts[3] += 1
        if not _factor(c, graph, work.value):
            return False
        _substitute(c, graph, work.value, work.rhs)
        if not _move(c, graph, bonds, inverse_mass, work.direction, work, x):
            return False
    return False


@njit(cache=True, nogil=True)
def _project(c, graph, bonds, inverse_mass, work, x, careful):
    """The closest point of the bonds' constraint set to x in the mass metric, by Gauss-Newton
    steps along the current directions (quadratic near a solution). ``careful``:
    Levenberg-Marquardt, a step taken only if it lowers sum C^2 / (w_a + w_b), the damping
    raised tenfold until it does, lowered after; where no point meets every length (a loop
    that cannot close) it ends at a least-squares point (a local minimum of that sum). (Plain
    Gauss-Newton converges in fewer steps where a solution exists: a whipping chain's first
    steps may raise the sum.) Returns whether it met the tolerance."""
    yes = np.bool_(True)
    no = np.bool_(False)  # typed, not literal: one compilation
    comp_start = _ints(graph, COMP_START)
    members = _ints(graph, MEMBERS)
    lo, hi = comp_start[c], comp_start[c + 1]
    lam, lam_trial = work.lam, work.lam_trial
    damping = 0.0
    worst, merit = _residuals(c, graph, bonds, inverse_mass, x, work)
    for _ in range(PROJECTION_CAP):
        if worst <= TOLERANCE:
            return True
        if not merit < np.inf:
            return False
        _copy_particles(c, graph, work.particle_row, x, work.trial, yes)
        for pos in range(lo, hi):
            lam_trial[pos] = lam[members[pos]]
        _assemble(c, graph, bonds, inverse_mass, work.current, work.current, work, no, damping)
        work.counts[3] += 1
        taken = _factor(c, graph, work.value)
        if taken:
            _substitute(c, graph, work.value, work.rhs)
            taken = _move(c, graph, bonds, inverse_mass, work.current, work, x)
        new_worst, new_merit = _residuals(c, graph, bonds, inverse_mass, x, work)
        if taken and (new_merit < merit or not careful):
            worst, merit = new_worst, new_merit
            damping = damping * 0.1 if damping > 1e-9 else 0.0
            continue
        _copy_particles(c, graph, work.particle_row, work.trial, x, no)
        for pos in range(lo, hi):
            lam[members[pos]] = lam_trial[pos]
        damping = max(10.0 * damping, 1e-6)
        if damping > 1e6:
            break  # a least-squares point: no step lowers the residuals
        worst, merit = _residuals(c, graph, bonds, inverse_mass, x, work)
    return worst <= TOLERANCE


@njit(cache=True, nogil=True)
def _update_cables(c, graph, bonds, work):
    """The cables' active set after a solve (work.distance at its end): release a taut cable
    that pushes (lam > 0), add a slack one that ends stretched. Returns whether it changed."""
    members = _ints(graph, MEMBERS)
    comp_start = _ints(graph, COMP_START)
    changed = False
    active, lam, distance = work.active, work.lam, work.distance
    is_cable, length = bonds.is_cable, bonds.length
    for pos in range(comp_start[c], comp_start[c + 1]):
        s = members[pos]
        if not is_cable[s]:
            continue
        if active[s]:
            if lam[s] > 0.0:
                active[s] = 0
                changed = True
        elif distance[s] - length[s] > TOLERANCE * length[s]:
            active[s] = 1
            changed = True
    return changed


@njit(cache=True, nogil=True)
def _solve_component(c, graph, bonds, inverse_mass, work, x, project_only):
    """Component c's positions exact (with the cables' active set), from x as it is (saved in
    work.saved). Returns the outcome (UNCHANGED: x met the tolerance, nothing written)."""
    yes = np.bool_(True)
    no = np.bool_(False)  # typed, not literal: one compilation
    comp_start = _ints(graph, COMP_START)
    members = _ints(graph, MEMBERS)
    if _residual(c, graph, bonds, inverse_mass, x, work) <= TOLERANCE:
        return UNCHANGED
    lo, hi = comp_start[c], comp_start[c + 1]
    lam = work.lam
    _copy_particles(c, graph, work.particle_row, x, work.saved, yes)
    outcome = SOLVED
    for _ in range(ACTIVE_ROUNDS):
        for pos in range(lo, hi):
            lam[members[pos]] = 0.0
        converged = False
        if not project_only:
            converged = _shake(c, graph, bonds, inverse_mass, work, x)
        if not converged:
            # On from SHAKE's best iterate (x_int itself for a pre-stabilisation): fewer
            # iterations, and it keeps more of the step's energy than the closest point to x_int
            # (the 50-rod rope at 60 Hz loses 10 J of the 125 it releases in 2 s, not 16).
            source = work.saved if project_only else work.best
            _copy_particles(c, graph, work.particle_row, source, x, no)
            for pos in range(lo, hi):
                lam[members[pos]] = 0.0 if project_only else work.lam_best[pos]
            converged = _project(c, graph, bonds, inverse_mass, work, x, no)
            if not converged:
                _copy_particles(c, graph, work.particle_row, work.saved, x, no)
                for pos in range(lo, hi):
                    lam[members[pos]] = 0.0
                converged = _project(c, graph, bonds, inverse_mass, work, x, yes)
            outcome = FELL_BACK if converged else CAPPED
            if not converged and not _residual(c, graph, bonds, inverse_mass, x, work) < np.inf:
                _copy_particles(c, graph, work.particle_row, work.saved, x, no)  # never a NaN: undo
                return CAPPED
        if not _update_cables(c, graph, bonds, work):
            return outcome
        _copy_particles(c, graph, work.particle_row, work.saved, x, no)
    return CAPPED


@njit(cache=True, nogil=True)
def _start_directions(c, graph, bonds, x, x0, work, first, from_x):
    """Each bond's direction at x0 (at x where that vanishes; +z if both do); in the ``first``
    sweep a rod is active, a cable while |d| >= l at x (``from_x``) or at x0."""
    comp_start = _ints(graph, COMP_START)
    members = _ints(graph, MEMBERS)
    lo, hi = comp_start[c], comp_start[c + 1]
    distance, active = work.distance, work.active
    _measure(lo, hi, members, bonds, x, work.current, distance, work.direction)
    if first:
        for pos in range(lo, hi):
            s = members[pos]
            active[s] = 1 if (not bonds.is_cable[s] or distance[s] >= bonds.length[s]) else 0
    _measure(lo, hi, members, bonds, x0, work.direction, distance, work.current)
    if first and not from_x:
        for pos in range(lo, hi):
            s = members[pos]
            active[s] = 1 if (not bonds.is_cable[s] or distance[s] >= bonds.length[s]) else 0


@njit(cache=True, nogil=True)
def _mark(c, graph, work, corrected):
    particle_start = _ints(graph, PARTICLE_START)
    row = work.particle_row
    for q in range(particle_start[c], particle_start[c + 1]):
        corrected[row[q]] = 1


@njit(cache=True, nogil=True)
def _positions(graph, bonds, inverse_mass, work, x, x0, corrected, first):
    yes = np.bool_(True)
    no = np.bool_(False)  # typed, not literal: one compilation
    singles = _ints(graph, SINGLES)
    comp_start = _ints(graph, COMP_START)
    sweep_single_bonds(x, x0, inverse_mass, bonds.a, bonds.b, bonds.point, bonds.length,
                       bonds.is_cable, work.active, corrected, first, singles)  # fmt: skip
    for c in range(comp_start.shape[0] - 1):
        _start_directions(c, graph, bonds, x, x0, work, first, yes)
        outcome = _solve_component(c, graph, bonds, inverse_mass, work, x, no)
        if outcome == UNCHANGED:
            continue
        _mark(c, graph, work, corrected)
        if outcome == FELL_BACK:
            work.counts[0] += 1
        elif outcome == CAPPED:
            work.counts[1] += 1


@njit(cache=True, nogil=True)
def solve_positions(graph, bonds, inverse_mass, work, x, x0, corrected, first):
    """One position solve of every bond: the singles in closed form, then each component (by
    its first bond's id) exactly. The start directions come from x0; in the ``first`` sweep a
    cable starts active while |d| >= l (later sweeps keep the set the previous one ended with).
    Moves x and marks the particles it moves ``corrected``; work.counts gets the components
    that fell back or stopped at a cap."""
    _positions(graph, bonds, inverse_mass, work, x, x0, corrected, first)


@njit(cache=True, nogil=True)
def _distances(bonds, x, distance):
    """distance[s] = |x_a - x_b| for every bond (written out: see :func:`_measure`)."""
    a, b, point = bonds.a, bonds.b, bonds.point
    for s in range(a.shape[0]):
        i, k = a[s], b[s]
        if k >= 0:
            dx, dy, dz = x[i, 0] - x[k, 0], x[i, 1] - x[k, 1], x[i, 2] - x[k, 2]
        else:
            dx, dy, dz = x[i, 0] - point[s, 0], x[i, 1] - point[s, 1], x[i, 2] - point[s, 2]
        distance[s] = np.sqrt(dx * dx + dy * dy + dz * dz)


@njit(cache=True, nogil=True)
def _violated(bonds, inverse_mass, x0, distance):
    a, b, length, is_cable = bonds.a, bonds.b, bonds.length, bonds.is_cable
    _distances(bonds, x0, distance)
    for s in range(a.shape[0]):
        if inverse_mass[a[s]] == 0.0 and (b[s] < 0 or inverse_mass[b[s]] == 0.0):
            continue
        error = distance[s] - length[s]
        if is_cable[s] and error < 0.0:
            continue
        if not abs(error) <= TOLERANCE * length[s]:
            return True
    return False


@njit(cache=True, nogil=True)
def _prestabilise(graph, bonds, inverse_mass, work, x0, x):
    """Project x0 (in place) onto the rods and the cables stretched at x0, and move x by the
    same displacement; returns the bonds and components moved."""
    yes = np.bool_(True)
    no = np.bool_(False)
    zero = np.int64(0)  # typed, not literal: one compilation
    singles = _ints(graph, SINGLES)
    comp_start = _ints(graph, COMP_START)
    particle_start = _ints(graph, PARTICLE_START)
    moved = 0
    a, b, length, is_cable, singles = bonds.a, bonds.b, bonds.length, bonds.is_cable, singles
    count = singles.shape[0]
    _measure(zero, count, singles, bonds, x0, work.current, work.distance, work.direction)
    for j in range(singles.shape[0]):
        s = singles[j]
        dist = work.distance[s]
        error = dist - length[s]
        if (is_cable[s] and error < 0.0) or abs(error) <= TOLERANCE * length[s]:
            continue
        i, k = a[s], b[s]
        wa = inverse_mass[i]
        wb = inverse_mass[k] if k >= 0 else 0.0
        share = error / (wa + wb)  # the closest point: along the bond, by mass
        for e in range(3):
            move = share * work.current[s, e]
            x0[i, e] -= wa * move
            x[i, e] -= wa * move
            if k >= 0:
                x0[k, e] += wb * move
                x[k, e] += wb * move
        moved += 1
    for c in range(comp_start.shape[0] - 1):
        _start_directions(c, graph, bonds, x0, x0, work, yes, no)
        outcome = _solve_component(c, graph, bonds, inverse_mass, work, x0, yes)
        if outcome == UNCHANGED:
            continue
        moved += 1
        if outcome == CAPPED:
            work.counts[1] += 1
        for q in range(particle_start[c], particle_start[c + 1]):
            p = work.particle_row[q]
            for e in range(3):
                x[p, e] += x0[p, e] - work.saved[q, e]
    work.counts[2] += moved
    return moved


@njit(cache=True, nogil=True)
def prestabilise(graph, bonds, inverse_mass, work, x0, x0_copy, x):
    """If some rod, or some cable stretched at x0, with a movable end misses its length by more
    than the tolerance at the start of the step: copy x0 into x0_copy,
    project the copy onto the bonds (each component to its closest point, a bond alone along
    its direction) and move x by the same displacement, so that the violation is corrected
    without becoming velocity. x0_copy: float64 (N, 3), as x0. Returns the bonds and
    components moved (0: x0_copy untouched, use x0)."""
    if not _violated(bonds, inverse_mass, x0, work.distance):
        return 0
    x0_copy[:] = x0
    return _prestabilise(graph, bonds, inverse_mass, work, x0_copy, x)


@njit(cache=True, nogil=True)
def _velocity_rhs(c, graph, bonds, x, v, v0, v_int, threshold, work):
    """rhs = goal - u . (v_a - v_b) for the active bonds (u at x, into work.current); 0 else."""
    comp_start = _ints(graph, COMP_START)
    members = _ints(graph, MEMBERS)
    lo, hi = comp_start[c], comp_start[c + 1]
    active, released, rhs, u = work.active, work.released, work.rhs, work.current
    a, b, is_cable, restitution = bonds.a, bonds.b, bonds.is_cable, bonds.restitution
    _measure(lo, hi, members, bonds, x, u, work.distance, work.direction)
    for pos in range(lo, hi):
        s = members[pos]
        if not active[s] or released[s]:
            rhs[pos] = 0.0
            continue
        i, j = a[s], b[s]
        u0, u1, u2 = u[s, 0], u[s, 1], u[s, 2]
        along = u0 * v[i, 0] + u1 * v[i, 1] + u2 * v[i, 2]
        if j >= 0:
            along -= u0 * v[j, 0] + u1 * v[j, 1] + u2 * v[j, 2]
        goal = 0.0
        if is_cable[s] and restitution[s] > 0.0:
            stretch_int = u0 * v_int[i, 0] + u1 * v_int[i, 1] + u2 * v_int[i, 2]
            stretch_start = u0 * v0[i, 0] + u1 * v0[i, 1] + u2 * v0[i, 2]
            if j >= 0:
                stretch_int -= u0 * v_int[j, 0] + u1 * v_int[j, 1] + u2 * v_int[j, 2]
                stretch_start -= u0 * v0[j, 0] + u1 * v0[j, 1] + u2 * v0[j, 2]
            goal = -rebound_speed(stretch_int, stretch_start, restitution[s], threshold)
        rhs[pos] = goal - along


@njit(cache=True, nogil=True)
def _velocities(graph, bonds, inverse_mass, work, x, v, v0, v_int, threshold):
    yes = np.bool_(True)
    undamped = np.float64(0.0)  # typed, not literal: one compilation
    singles = _ints(graph, SINGLES)
    members = _ints(graph, MEMBERS)
    comp_start = _ints(graph, COMP_START)
    velocity_single_bonds(x, v, v0, v_int, inverse_mass, bonds.a, bonds.b, bonds.point,
                          bonds.length, bonds.is_cable, bonds.restitution, threshold,
                          work.active, singles)  # fmt: skip
    active, released, rhs = work.active, work.released, work.rhs
    is_cable = bonds.is_cable
    for c in range(comp_start.shape[0] - 1):
        lo, hi = comp_start[c], comp_start[c + 1]
        for pos in range(lo, hi):
            released[members[pos]] = 0
        for _ in range(ACTIVE_ROUNDS):
            _velocity_rhs(c, graph, bonds, x, v, v0, v_int, threshold, work)
            _assemble(
                c, graph, bonds, inverse_mass, work.current, work.current, work, yes, undamped
            )
            if not _factor(c, graph, work.value):
                work.counts[1] += 1
                break
            _substitute(c, graph, work.value, rhs)
            let_go = False
            for pos in range(lo, hi):
                s = members[pos]
                if is_cable[s] and active[s] and not released[s] and rhs[pos] > 0.0:
                    released[s] = 1  # its impulse would push: the cable goes slack
                    let_go = True
            if not let_go:
                _move(c, graph, bonds, inverse_mass, work.current, work, v)
                break
    distance, length = work.distance, bonds.length
    _distances(bonds, x, distance)
    worst = 0.0
    for s in range(length.shape[0]):
        if active[s]:
            error = abs(distance[s] - length[s]) / length[s]
            if not error <= worst:
                worst = error
    return worst


@njit(cache=True, nogil=True)
def solve_velocities(graph, bonds, inverse_mass, work, x, v, v0, v_int, threshold):
    """The velocity step (RATTLE) of every bond, exact: the singles in closed form, then each
    component's active bonds' relative velocities set to their goals at once. Returns the
    largest relative |C| over the active bonds at x (their residual at the end of the
    step)."""
    return _velocities(graph, bonds, inverse_mass, work, x, v, v0, v_int, threshold)


@njit(cache=True, nogil=True)
def step_bonds(graph, bonds, inverse_mass, work, x0, v0, x, v, x0_copy, x_int, v_int, corrected,
               dt, threshold, iterations):  # fmt: skip
    """A whole constrain step of a world of rods and cables only (no spheres, no planes):
    pre-stabilisation, copies of the integrated state, ``iterations`` position solves, the
    velocity feedback v += (x - x_int) / dt, ``iterations`` velocity solves; every array pass
    over the bonded particles only. Returns the residual as :func:`solve_velocities`."""
    start = x0
    if _violated(bonds, inverse_mass, x0, work.distance):
        x0_copy[:] = x0
        _prestabilise(graph, bonds, inverse_mass, work, x0_copy, x)
        start = x0_copy
    a, b = bonds.a, bonds.b
    for s in range(a.shape[0]):
        for end in range(2):
            p = a[s] if end == 0 else b[s]
            if p >= 0:
                corrected[p] = 0
                for k in range(3):
                    x_int[p, k] = x[p, k]
                    v_int[p, k] = v[p, k]
    for it in range(iterations):
        _positions(graph, bonds, inverse_mass, work, x, start, corrected, it == 0)
    for s in range(a.shape[0]):
        for end in range(2):
            p = a[s] if end == 0 else b[s]
            if p >= 0 and corrected[p] == 1:
                corrected[p] = 2  # fed back once (a particle of several bonds)
                for k in range(3):
                    v[p, k] += (x[p, k] - x_int[p, k]) / dt
    worst = 0.0
    for _ in range(iterations):
        worst = _velocities(graph, bonds, inverse_mass, work, x, v, v0, v_int, threshold)
    return worst
