"""Contacts with planes: the position sweep (push out along the normal, static friction) and the
velocity pass (restitution, kinetic friction), as for pairs with a partner that does not move.

Plane candidates cp (plane), ci (row) int64 (2, cap) by side, by plane then particle. Planes:
``normal`` float64 (P, 3), unit, pointing into the free half-space; ``offset`` (P,) m.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from motes.systems.constraints.pairs import rebound_speed


@njit(cache=True, nogil=True)
def sweep_planes(h, count, cp, ci, x, x0, radius, normal, offset, friction, active, corrected,
                 first):  # fmt: skip
    """One pass over the plane candidates [0, count) of half ``h`` (plane, then row): push out
    along the normal, then static friction as for pairs (the plane does not move)."""
    for c in range(np.uint64(count)):
        p = np.uint64(cp[h, c])
        i = np.uint64(ci[h, c])
        nx, ny, nz = normal[p, 0], normal[p, 1], normal[p, 2]
        gap = ((nx * x[i, 0] + ny * x[i, 1]) + nz * x[i, 2]) - offset[p] - radius[i]
        if gap > 0.0:
            if first:
                active[h, c] = 0
            continue
        active[h, c] = 1
        if not gap < 0.0:
            continue
        x[i, 0] -= gap * nx
        x[i, 1] -= gap * ny
        x[i, 2] -= gap * nz
        corrected[i] = 1
        mu = friction[p]
        if mu > 0.0:
            sx = x[i, 0] - x0[i, 0]
            sy = x[i, 1] - x0[i, 1]
            sz = x[i, 2] - x0[i, 2]
            sn = sx * nx + sy * ny + sz * nz
            tx = sx - sn * nx
            ty = sy - sn * ny
            tz = sz - sn * nz
            slip = np.sqrt(tx * tx + ty * ty + tz * tz)
            if slip > 0.0:
                limit = -mu * gap
                f = 1.0 if slip <= limit else limit / slip
                x[i, 0] -= f * tx
                x[i, 1] -= f * ty
                x[i, 2] -= f * tz


@njit(cache=True, nogil=True)
def velocity_planes(h, count, cp, ci, x, v, v0, v_int, radius, normal, offset, restitution,
                    friction, threshold, active, jn, jt, first):  # fmt: skip
    """Velocity pass over the plane candidates [0, count) of half ``h``, as for pairs with a
    plane that does not move; returns the deepest penetration (m) among them and the number of
    active contacts."""
    deepest = 0.0
    touching = 0
    for c in range(np.uint64(count)):
        p = np.uint64(cp[h, c])
        i = np.uint64(ci[h, c])
        nx, ny, nz = normal[p, 0], normal[p, 1], normal[p, 2]
        gap = ((nx * x[i, 0] + ny * x[i, 1]) + nz * x[i, 2]) - offset[p] - radius[i]
        deepest = max(deepest, -gap)
        if not active[h, c]:
            continue
        touching += 1
        vx, vy, vz = v[i, 0], v[i, 1], v[i, 2]
        vn = vx * nx + vy * ny + vz * nz
        change = -vn
        if restitution[p] > 0.0:
            approach_int = -(v_int[i, 0] * nx + v_int[i, 1] * ny + v_int[i, 2] * nz)
            approach_start = -(v0[i, 0] * nx + v0[i, 1] * ny + v0[i, 2] * nz)
            change += rebound_speed(approach_int, approach_start, restitution[p], threshold)
        v[i, 0] += change * nx
        v[i, 1] += change * ny
        v[i, 2] += change * nz
        mu = friction[p]
        if mu > 0.0:
            pressed = change if first else jn[h, c] + change
            used = 0.0 if first else jt[h, c]
            jn[h, c] = pressed
            budget = mu * max(pressed, 0.0) - used
            tx, ty, tz = vx - vn * nx, vy - vn * ny, vz - vn * nz
            slide = np.sqrt(tx * tx + ty * ty + tz * tz)
            if budget > 0.0 and slide > 0.0:
                cut = min(slide, budget)
                jt[h, c] = used + cut
                f = cut / slide
                v[i, 0] -= f * tx
                v[i, 1] -= f * ty
                v[i, 2] -= f * tz
            else:
                jt[h, c] = used
    return deepest, touching
