"""Newtonian gravity among particles marked ``Gravitating``, with Plummer softening.

f_a = -G m_a m_b d / (L^2 + eps^2)^(3/2), d = p_a - p_b, f_b = -f_a. Each pair is visited once, in
a fixed order, with O(1) memory: thousands of bodies need no N x N matrix. Coincident bodies
without softening (L = 0, eps = 0) exert nothing on each other rather than NaN.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.components import Gravitating
from motes.ecs.contracts import ForceModel, WorldView
from motes.ecs.registry import register_system


@njit(cache=True, nogil=True, error_model="numpy")
def accumulate_pairs(position, rows, mass, G, softening2, force, scratch):  # noqa: N803
    """Add pairwise gravity among ``rows`` (int64 (K,)) into ``force``; ``mass`` is (K,), kg.

    ``scratch`` (9, K) float64 holds the bodies' coordinates, their forces and one body's pair
    terms contiguously, so the inner loop streams through memory. Each pair is visited once, in a
    fixed order. The pair term is computed without a branch and zeroed for r2 = 0 (IEEE
    arithmetic: the numpy error model). Body a's own sum is a sequential reduction, which would
    keep the loop scalar; its pair terms are therefore stored in one vectorized loop and summed in
    a second, in the same order (bit-identical, and faster: docs/speed.md).
    """
    n = rows.shape[0]
    x, y, z, fx, fy, fz = scratch[0], scratch[1], scratch[2], scratch[3], scratch[4], scratch[5]
    tx, ty, tz = scratch[6], scratch[7], scratch[8]
    for a in range(n):
        r = np.uint64(rows[a])
        x[a] = position[r, 0]
        y[a] = position[r, 1]
        z[a] = position[r, 2]
        fx[a] = 0.0
        fy[a] = 0.0
        fz[a] = 0.0
    for a in range(n):
        xi, yi, zi = x[a], y[a], z[a]
        gm = G * mass[a]
        others = range(np.uint64(a + 1), np.uint64(n))  # unsigned: no wraparound, so it vectorizes
        for b in others:
            dx = xi - x[b]
            dy = yi - y[b]
            dz = zi - z[b]
            r2 = dx * dx + dy * dy + dz * dz + softening2
            scale = gm * mass[b] / (r2 * np.sqrt(r2))
            scale = scale if r2 > 0.0 else 0.0  # coincident bodies without softening: no force
            px, py, pz = scale * dx, scale * dy, scale * dz
            tx[b], ty[b], tz[b] = px, py, pz
            fx[b] += px
            fy[b] += py
            fz[b] += pz
        sx = 0.0
        sy = 0.0
        sz = 0.0
        for b in others:
            sx -= tx[b]
            sy -= ty[b]
            sz -= tz[b]
        fx[a] += sx
        fy[a] += sy
        fz[a] += sz
    for a in range(n):
        r = np.uint64(rows[a])
        force[r, 0] += fx[a]
        force[r, 1] += fy[a]
        force[r, 2] += fz[a]


@njit(cache=True, nogil=True)
def pair_energy(position, rows, mass, G, softening2):  # noqa: N803
    """Potential energy -sum G m_a m_b / sqrt(L^2 + eps^2) over pairs, J."""
    energy = 0.0
    n = rows.shape[0]
    for a in range(n):
        i = rows[a]
        for b in range(a + 1, n):
            j = rows[b]
            dx = position[i, 0] - position[j, 0]
            dy = position[i, 1] - position[j, 1]
            dz = position[i, 2] - position[j, 2]
            r2 = dx * dx + dy * dy + dz * dz + softening2
            if r2 > 0.0:
                energy -= G * mass[a] * mass[b] / np.sqrt(r2)
    return energy


@register_system
class PairwiseGravity(ForceModel):
    """Gravity among the world's :class:`~motes.components.Gravitating` particles only.

    The pairs are visited in the bodies' entity-id order, so the sum does not depend on where
    their rows lie; the order (and the masses) are gathered again whenever the table of
    gravitating particles or any mass changed.
    """

    name = "pairwise-gravity"

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return world.table(Gravitating).count > 0

    def __init__(self, world: WorldView) -> None:
        self.world = world
        self.table = world.table(Gravitating)
        self.G = float(world.gravitational_constant)
        self.softening = float(world.softening)  # (both checked by the world's settings)
        # eps^2 and eps^3 overflow to inf for a huge softening (1e155, 1e103): the pull and the
        # stiffness then vanish, as they should, rather than a Python float raising.
        self.softening2 = _power(self.softening, 2)
        self.softening3 = _power(self.softening, 3)
        self._seen: tuple[int, int, int] | None = None
        self.sync(world)

    def sync(self, world: WorldView) -> None:
        """Gather the bodies' rows in entity-id order and their masses, if anything changed."""
        columns = world.built_columns
        seen = (self.table.version, world.mass_version, columns.count)
        if seen == self._seen:
            return
        order = np.argsort(self.table.entities, kind="stable")
        self.entities = self.table.entities[order]
        self.rows = self.table.rows[order]
        self.mass = columns.mass[self.rows].copy()
        immovable = self.entities[np.isinf(self.mass)]
        if immovable.size:
            raise ValueError(
                f"entity {int(immovable[0])}: an immovable (infinite-mass) particle cannot be "
                "gravitating: its pull would be infinite"
            )
        if self.scratch_size() != self.rows.size:
            self.scratch = np.zeros((9, self.rows.size))
        self._seen = seen

    def scratch_size(self) -> int:
        scratch = getattr(self, "scratch", None)
        return -1 if scratch is None else scratch.shape[1]

    def accumulate(self, position: np.ndarray, velocity: np.ndarray, force: np.ndarray) -> None:
        self.sync(self.world)
        accumulate_pairs(
            position, self.rows, self.mass, self.G, self.softening2, force, self.scratch
        )

    def potential_energy(self, position: np.ndarray) -> float:
        self.sync(self.world)
        return float(pair_energy(position, self.rows, self.mass, self.G, self.softening2))

    def gershgorin_rows(self, inverse_mass: np.ndarray) -> np.ndarray | None:
        # A pair's force Jacobian has norm <= 2 G m_i m_j / eps^3 (the tidal tensor's norm is at
        # most 2 and (r^2 + eps^2)^(3/2) >= eps^3). Mass-scaled, the diagonal gives
        # 2 G (M - m_i) / eps^3 and the off-diagonal 2 G sqrt(m_i) (sum_j sqrt(m_j)) / eps^3.
        # Without softening close encounters have no bound, so this model gives none.
        self.sync(self.world)
        if self.softening == 0.0 or self.rows.size < 2:
            return None
        root = np.sqrt(self.mass)
        diagonal = self.mass.sum() - self.mass
        off_diagonal = root * (root.sum() - root)
        rows = np.zeros(inverse_mass.shape[0])
        rows[self.rows] = 2.0 * self.G * (diagonal + off_diagonal) / self.softening3
        return rows

    def stiffest(self) -> tuple[float, str] | None:
        # Inside a softened core the pull is harmonic, omega^2 = G M / eps^3; without softening
        # close encounters have no bound, so no finite frequency describes them.
        self.sync(self.world)
        if self.softening == 0.0 or self.rows.size < 2:
            return None
        omega = float(np.sqrt(self.G * self.mass.sum() / self.softening3))
        return omega, f"softened gravity core (eps = {self.softening:g} m)"

    def describe(self) -> str:
        n = self.rows.size
        pairs = n * (n - 1) // 2
        return f"{n} gravitating bodies, {pairs} pairs, G = {self.G:g}, eps = {self.softening:g} m"


def _power(base: float, exponent: int) -> float:
    """``base ** exponent`` for a finite base >= 0, inf where float64 overflows."""
    try:
        return float(base**exponent)
    except OverflowError:
        return float("inf")
