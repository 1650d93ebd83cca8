"""Hooke springs between two particles: f_a = -k (L - l) u, f_b = -f_a.

d = p_a - p_b, L = |d|, u = d / L. A stretched spring (L > l) pulls its ends together, a compressed
one (L < l) pushes them apart: the magnitude keeps its sign (Cyclone's ``ParticleSpring``, whose
``abs(L - l)`` the lecture repeats, makes a compressed spring pull). A bungee only pulls. At L = 0
the direction is undefined; the force is taken as zero there rather than NaN.

The differential (for implicit integrators) is df_a/dp_a = -k [u u^T + c (I - u u^T)] with
c = max(0, 1 - l / L), df_a/dp_b = -df_a/dp_a, and f_b mirrors f_a. The exact c = 1 - l / L is
negative for a compressed spring, which makes the stiffness matrix indefinite; clamping it at 0
(Baraff and Witkin's definiteness fix) keeps M - h^2 df/dx positive definite, at the price of
ignoring the transverse (buckling) stiffness of compressed springs. Slack bungees contribute
nothing. At L = 0 a spring of rest length 0 contributes -k I (its force -k d is smooth there);
one of rest length l > 0 contributes nothing (its direction, like its force, is undefined).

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
from numba import njit, prange

from motes.components import Spring
from motes.ecs.contracts import ForceModel, Links, WorldView
from motes.ecs.governor import ThreadGovernor
from motes.ecs.registry import register_system
from motes.systems.forces.base import require_non_negative

PARALLEL_MIN_SPRINGS = 8192
"""From here the two-halves parallel sum pays for its threads (measured: docs/speed.md)."""


@njit(cache=True, nogil=True)
def add_springs(position, end_a, end_b, stiffness, rest_length, bungee, start, stop, force):
    """Add the force of springs [start, stop) into ``force`` (float64 (N, 3), N), in order."""
    # Unsigned indices spare numba's negative-index wraparound on every access; with it, the
    # loop spilled registers to the stack and ran markedly slower (docs/speed.md).
    for s in range(np.uint64(start), np.uint64(stop)):
        i = np.uint64(end_a[s])
        j = np.uint64(end_b[s])
        dx = position[i, 0] - position[j, 0]
        dy = position[i, 1] - position[j, 1]
        dz = position[i, 2] - position[j, 2]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        stretch = length - rest_length[s]
        if length == 0.0 or (bungee[s] and stretch <= 0.0):
            continue
        scale = -stiffness[s] * stretch / length
        force[i, 0] += scale * dx
        force[i, 1] += scale * dy
        force[i, 2] += scale * dz
        force[j, 0] -= scale * dx
        force[j, 1] -= scale * dy
        force[j, 2] -= scale * dz


@njit(cache=True, nogil=True)
def accumulate_springs(position, end_a, end_b, stiffness, rest_length, bungee, force):
    """Add every spring's force into ``force`` (float64 (N, 3)), serially, in array order."""
    add_springs(position, end_a, end_b, stiffness, rest_length, bungee, 0, end_a.shape[0], force)


@njit(cache=True, nogil=True, parallel=True)
def accumulate_springs_halves(position, end_a, end_b, stiffness, rest_length, bungee, cuts, force):
    """As :func:`accumulate_springs` for springs ordered [half 0 | half 1 | crossing].

    ``cuts`` = (0, end of half 0, end of half 1, end of crossing). The crossing springs go
    first, serially; then the two halves, which touch disjoint particles, in parallel.
    """
    add_springs(position, end_a, end_b, stiffness, rest_length, bungee, cuts[2], cuts[3], force)
    for half in prange(2):
        add_springs(
            position,
            end_a,
            end_b,
            stiffness,
            rest_length,
            bungee,
            cuts[half],
            cuts[half + 1],
            force,
        )


@njit(cache=True, nogil=True)
def accumulate_springs_in_turn(position, end_a, end_b, stiffness, rest_length, bungee, cuts, force):
    """:func:`accumulate_springs_halves` on one thread: the crossing springs, then each half.

    Every particle sees the same additions in the same order, so the bits are the same; for
    steps and machines where threads do not pay (see :mod:`motes.ecs.halves`).
    """
    add_springs(position, end_a, end_b, stiffness, rest_length, bungee, cuts[2], cuts[3], force)
    add_springs(position, end_a, end_b, stiffness, rest_length, bungee, cuts[0], cuts[2], force)


def two_halves(end_a: np.ndarray, end_b: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray]:
    """The spring order [both ends in rows < N/2 | both >= N/2 | crossing] (each in id order),
    and the cuts between the groups (int64 (4,))."""
    half = count // 2
    upper_a, upper_b = end_a >= half, end_b >= half
    group = np.where(upper_a == upper_b, upper_a.astype(np.int64), 2)
    order = np.argsort(group, kind="stable")
    return order, np.searchsorted(group[order], np.arange(4)).astype(np.int64)


@njit(cache=True, nogil=True)
def spring_jacobian_apply(dx, dy, dz, stiffness, rest_length, bungee, ex, ey, ez):
    """(df/dd) e for a spring of separation d = (dx, dy, dz) m and separation change e, N.

    Returns a 3-tuple; zero for a slack bungee. The transverse factor c = 1 - l / L is clamped
    at 0 (see the module docstring) so the result is negative semi-definite in e.
    """
    length = np.sqrt(dx * dx + dy * dy + dz * dz)
    if length == 0.0:
        # With l = 0 the force -k d is smooth through d = 0 and its derivative is -k I (an
        # oscillator can land exactly on its anchor); with l > 0 the direction is undefined.
        if rest_length == 0.0:
            return -stiffness * ex, -stiffness * ey, -stiffness * ez
        return 0.0, 0.0, 0.0
    stretch = length - rest_length
    if bungee and stretch <= 0.0:
        return 0.0, 0.0, 0.0
    inverse = 1.0 / length  # one division, not four
    ux = dx * inverse
    uy = dy * inverse
    uz = dz * inverse
    along = ux * ex + uy * ey + uz * ez
    c = max(0.0, stretch * inverse)
    # -k [c e + (1 - c)(u . e) u]: the axial part k (u . e) u plus the clamped transverse part.
    axial = (1.0 - c) * along
    return (
        -stiffness * (c * ex + axial * ux),
        -stiffness * (c * ey + axial * uy),
        -stiffness * (c * ez + axial * uz),
    )


@njit(cache=True, nogil=True)
def differential_springs(position, end_a, end_b, stiffness, rest_length, bungee, dx, out):
    """Add (df/dx) dx of every spring into ``out`` (float64 (N, 3), N); ``dx`` is (N, 3), m.

    Serial, springs in entity-id order, for a reproducible sum.
    """
    for s in range(end_a.shape[0]):
        i = np.uint64(end_a[s])  # unsigned: no wraparound check (see add_springs)
        j = np.uint64(end_b[s])
        fx, fy, fz = spring_jacobian_apply(
            position[i, 0] - position[j, 0],
            position[i, 1] - position[j, 1],
            position[i, 2] - position[j, 2],
            stiffness[s],
            rest_length[s],
            bungee[s],
            dx[i, 0] - dx[j, 0],
            dx[i, 1] - dx[j, 1],
            dx[i, 2] - dx[j, 2],
        )
        out[i, 0] += fx
        out[i, 1] += fy
        out[i, 2] += fz
        out[j, 0] -= fx
        out[j, 1] -= fy
        out[j, 2] -= fz


@njit(cache=True, nogil=True)
def differential_anchors(position, rows, point, stiffness, rest_length, bungee, dx, out):
    """Add (df/dx) dx of every anchor into ``out`` (float64 (N, 3), N); ``dx`` is (N, 3), m.

    ``rows`` (A,) and ``point`` (A, 3) m as in :mod:`motes.systems.forces.anchors`. It lives here,
    not there, because numba's disk cache does not notice a change to a jitted callee in another
    module: beside :func:`spring_jacobian_apply`, editing this file recompiles both.
    """
    for s in range(rows.shape[0]):
        i = np.uint64(rows[s])
        fx, fy, fz = spring_jacobian_apply(
            position[i, 0] - point[s, 0],
            position[i, 1] - point[s, 1],
            position[i, 2] - point[s, 2],
            stiffness[s],
            rest_length[s],
            bungee[s],
            dx[i, 0],
            dx[i, 1],
            dx[i, 2],
        )
        out[i, 0] += fx
        out[i, 1] += fy
        out[i, 2] += fz


@njit(cache=True, nogil=True)
def link_energy(position, end_a, end_b, point, stiffness, rest_length, bungee):
    """Elastic energy sum k (L - l)^2 / 2, J, of links from ``end_a`` rows to ``end_b`` rows,
    or to the fixed ``point`` rows (A, 3) where ``end_b`` is negative (anchors)."""
    energy = 0.0
    for s in range(end_a.shape[0]):
        i = end_a[s]
        j = end_b[s]
        dx = position[i, 0] - (position[j, 0] if j >= 0 else point[s, 0])
        dy = position[i, 1] - (position[j, 1] if j >= 0 else point[s, 1])
        dz = position[i, 2] - (position[j, 2] if j >= 0 else point[s, 2])
        stretch = np.sqrt(dx * dx + dy * dy + dz * dz) - rest_length[s]
        if bungee[s] and stretch < 0.0:
            continue
        energy += 0.5 * stiffness[s] * stretch * stretch
    return energy


def link_arrays(links: list) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Stiffness (N/m, float64), rest length (m, float64) and bungee flags (bool), each (S,), of
    a list of :class:`~motes.components.Spring` or :class:`~motes.components.Anchor` components."""
    stiffness = np.array([link.stiffness for link in links], dtype=np.float64)
    rest_length = np.array([link.rest_length for link in links], dtype=np.float64)
    return stiffness, rest_length, np.array([link.bungee for link in links], dtype=np.bool_)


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
