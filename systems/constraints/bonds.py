"""A rod or cable alone in its component (no other bond shares a movable end with it), solved in
closed form: the position step (SHAKE along the start-of-step direction, its root exact) and the
velocity step (RATTLE; a taut cable's rebound), over the ``singles`` in entity-id order. Bonds
that share particles are solved together by :mod:`~motes.systems.constraints.bond_solve`.

Arrays: x, x0, v, v0, v_int float64 (N, 3) (m, m/s); inverse_mass (N,) 1/kg. Bonds: la, lb int64
(L,) rows (lb = -1: to the fixed ``point`` (L, 3), m), ``length`` (L,) m, ``is_cable`` bool
(L,), ``restitution`` (L,); ``active`` uint8 (L,): a rod always, a cable while taut; singles
int64 (S,): the bonds solved here. A bond's direction u = (x_a - x_b) / |x_a - x_b|, so
u . (v_a - v_b) > 0 stretches.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.systems.constraints.pairs import rebound_speed


@njit(cache=True, nogil=True)
def _far_end(x, a, b, point, s):
    """Position of a bond's end b: particle row b, or the fixed point of bond s."""
    if b >= 0:
        return x[b, 0], x[b, 1], x[b, 2]
    return point[s, 0], point[s, 1], point[s, 2]


@njit(cache=True, nogil=True)
def sweep_single_bonds(x, x0, inverse_mass, la, lb, point, length, is_cable, active, corrected,
                       first, singles):  # fmt: skip
    """One pass over the single bonds, in table order (SHAKE along the x0 direction).

    A rod always, a cable while |d| >= l: solve |d - mu n0| = l for the root nearest 0, with n0
    the direction at the start of the step (x0) and d = x_a - x_b now, and move the ends by
    -w_a/W mu n0 and +w_b/W mu n0 (W = w_a + w_b). That is SHAKE's iteration converged for one
    constraint: the length is exact to rounding after the correction, where the linearised
    update (mu = C) leaves C alpha^2 / 2 for an angle alpha between n0 and d. If n0 is so far
    from d that no root exists (the rod turned by more than 90 degrees in a step), the ends are
    projected along d instead.
    """
    for j in range(singles.shape[0]):
        s = singles[j]
        a = la[s]
        b = lb[s]
        wa = inverse_mass[a]
        wb = inverse_mass[b] if b >= 0 else 0.0
        bx, by, bz = _far_end(x, a, b, point, s)
        dx = x[a, 0] - bx
        dy = x[a, 1] - by
        dz = x[a, 2] - bz
        dist = np.sqrt(dx * dx + dy * dy + dz * dz)
        c = dist - length[s]
        if is_cable[s] and c < 0.0:
            if first:
                active[s] = 0
            continue  # slack: nothing, not even a write to x
        active[s] = 1
        total = wa + wb
        if c == 0.0 or total == 0.0:
            continue
        b0x, b0y, b0z = _far_end(x0, a, b, point, s)
        ex = x0[a, 0] - b0x
        ey = x0[a, 1] - b0y
        ez = x0[a, 2] - b0z
        e = np.sqrt(ex * ex + ey * ey + ez * ez)
        if e > 0.0:
            nx, ny, nz = ex / e, ey / e, ez / e
        elif dist > 0.0:
            nx, ny, nz = dx / dist, dy / dist, dz / dist
        else:
            nx, ny, nz = 0.0, 0.0, 1.0
        # |d - mu n|^2 = l^2: mu^2 - 2 p mu + (|d|^2 - l^2) = 0 with p = d . n. The root nearest
        # 0, in the form free of cancellation: mu = (|d|^2 - l^2) / (p + sign(p) sqrt(disc)),
        # disc = p^2 - |d|^2 + l^2, and |d|^2 - l^2 = c (|d| + l) from c itself.
        p = dx * nx + dy * ny + dz * nz
        disc = p * p - c * (dist + length[s])
        mu = 0.0
        if disc >= 0.0:
            root = np.sqrt(disc)
            denominator = p + root if p >= 0.0 else p - root
            if denominator != 0.0:
                mu = c * (dist + length[s]) / denominator
        if mu == 0.0:
            if dist == 0.0:
                continue
            nx, ny, nz = dx / dist, dy / dist, dz / dist  # no root along n0: along d, exact
            mu = c
        if wa > 0.0:
            ka = wa / total * mu
            x[a, 0] -= ka * nx
            x[a, 1] -= ka * ny
            x[a, 2] -= ka * nz
            corrected[a] = 1
        if wb > 0.0:
            kb = wb / total * mu
            x[b, 0] += kb * nx
            x[b, 1] += kb * ny
            x[b, 2] += kb * nz
            corrected[b] = 1


@njit(cache=True, nogil=True)
def velocity_single_bonds(x, v, v0, v_int, inverse_mass, la, lb, point, length, is_cable,
                          restitution, threshold, active, singles):  # fmt: skip
    """Velocity step of the single bonds (RATTLE): a rod's relative velocity along it is
    removed; a taut cable's stretching speed is set to -e times itself (the smaller of after
    integration and start of step; 0 at or below the threshold), and a cable whose ends
    approach faster than that is left alone (a cable cannot push)."""
    for j in range(singles.shape[0]):
        s = singles[j]
        if not active[s]:
            continue
        a = la[s]
        b = lb[s]
        wa = inverse_mass[a]
        wb = inverse_mass[b] if b >= 0 else 0.0
        total = wa + wb
        if total == 0.0:
            continue
        bx, by, bz = _far_end(x, a, b, point, s)
        dx = x[a, 0] - bx
        dy = x[a, 1] - by
        dz = x[a, 2] - bz
        dist = np.sqrt(dx * dx + dy * dy + dz * dz)
        if dist == 0.0:
            continue  # no direction to constrain along (a rod of length 0 at rest)
        ux, uy, uz = dx / dist, dy / dist, dz / dist
        if b >= 0:
            rx, ry, rz = v[a, 0] - v[b, 0], v[a, 1] - v[b, 1], v[a, 2] - v[b, 2]
        else:
            rx, ry, rz = v[a, 0], v[a, 1], v[a, 2]
        along = rx * ux + ry * uy + rz * uz
        goal = 0.0
        if is_cable[s] and restitution[s] > 0.0:
            if b >= 0:
                stretch_int = (
                    (v_int[a, 0] - v_int[b, 0]) * ux
                    + (v_int[a, 1] - v_int[b, 1]) * uy
                    + (v_int[a, 2] - v_int[b, 2]) * uz
                )
                stretch_start = (
                    (v0[a, 0] - v0[b, 0]) * ux + (v0[a, 1] - v0[b, 1]) * uy
                    + (v0[a, 2] - v0[b, 2]) * uz
                )  # fmt: skip
            else:
                stretch_int = v_int[a, 0] * ux + v_int[a, 1] * uy + v_int[a, 2] * uz
                stretch_start = v0[a, 0] * ux + v0[a, 1] * uy + v0[a, 2] * uz
            goal = -rebound_speed(stretch_int, stretch_start, restitution[s], threshold)
        change = goal - along
        if is_cable[s] and change > 0.0:
            continue  # the impulse would push: the cable goes slack
        if wa > 0.0:
            ka = wa / total * change
            v[a, 0] += ka * ux
            v[a, 1] += ka * uy
            v[a, 2] += ka * uz
        if wb > 0.0:
            kb = wb / total * change
            v[b, 0] -= kb * ux
            v[b, 1] -= kb * uy
            v[b, 2] -= kb * uz
