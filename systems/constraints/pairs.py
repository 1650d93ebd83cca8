"""Contacts between spheres: the position sweep (projection, static friction at the position
level) and the velocity pass (restitution, kinetic friction), over one group of candidates.

Candidates pa, pb int64 (2, cap): per search part t the list [group 0 | group 1 | group 2]
(both ends on side 0 | both on side 1 | crossing, see :mod:`motes.systems.constraints.grid`); a
group is solved as part 0's candidates, then part 1's. Per candidate: ``active`` (uint8: touched
or corrected in some sweep of this step) and the velocity pass's sums ``jn`` (signed normal
velocity change, m/s) and ``jt`` (friction velocity change used, m/s). Nothing here survives the
step. The normal n points from b to a, so v_n = n . (v_a - v_b) > 0 separates.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def rebound_speed(approach_int, approach_start, restitution, threshold):
    """Normal velocity (separating > 0, m/s) a contact leaves with: e times the smaller of the
    approach speeds after integration and at the start of the step, 0 at or below the
    threshold. It does not depend on what the position pass fed back, and the smaller speed
    never exceeds the impact speed of the free flight, so a rebound gains no energy whatever
    the integrator (docs/physics.md, "Why these choices")."""
    approach = min(approach_int, approach_start)
    if restitution > 0.0 and approach > threshold:
        return restitution * approach
    return 0.0


@njit(cache=True, nogil=True)
def _pair_normal(dx, dy, dz, dist, x0, a, b):
    """Unit normal from b to a: the separation's direction, or for coincident particles the
    start-of-step separation's, or +z (a above b) if that vanishes too: never NaN."""
    if dist > 0.0:
        inverse = 1.0 / dist
        return dx * inverse, dy * inverse, dz * inverse
    ex = x0[a, 0] - x0[b, 0]
    ey = x0[a, 1] - x0[b, 1]
    ez = x0[a, 2] - x0[b, 2]
    e = np.sqrt(ex * ex + ey * ey + ez * ez)
    if e > 0.0:
        return ex / e, ey / e, ez / e
    return 0.0, 0.0, 1.0


@njit(cache=True, nogil=True)
def _group_start(counts, t, group):
    """Where ``group`` begins in part t's pair list ([group 0 | group 1 | group 2])."""
    start = 0
    for g in range(group):
        start += counts[t, g]
    return start


@njit(cache=True, nogil=True)
def sweep_pairs(group, counts, pa, pb, x, x0, inverse_mass, radius, friction, active, corrected,
                first):  # fmt: skip
    """One pass over the pair candidates of ``group`` (those the search's part 0 found, then
    part 1's): project out penetration, mass-weighted along the normal, then undo the
    tangential slip since x0 up to friction times the normal correction (static friction at
    the position level)."""
    for t in range(2):
        start = _group_start(counts, t, group)
        _sweep_pairs(t, start, start + counts[t, group], pa, pb, x, x0, inverse_mass, radius,
                     friction, active, corrected, first)  # fmt: skip


@njit(cache=True, nogil=True)
def _sweep_pairs(t, start, stop, pa, pb, x, x0, inverse_mass, radius, friction, active,
                 corrected, first):  # fmt: skip
    # The body is inline: an njit call per contact with array arguments costs reference
    # counting on each array (5x slower, measured).
    for c in range(np.uint64(start), np.uint64(stop)):
        a = np.uint64(pa[t, c])
        b = np.uint64(pb[t, c])
        dx = x[a, 0] - x[b, 0]
        dy = x[a, 1] - x[b, 1]
        dz = x[a, 2] - x[b, 2]
        d2 = dx * dx + dy * dy + dz * dz
        reach = radius[a] + radius[b]
        if d2 > reach * reach:
            if first:
                active[t, c] = 0
            continue
        active[t, c] = 1  # touching (gap 0) counts: its velocity is solved too
        dist = np.sqrt(d2)
        depth = reach - dist
        if not depth > 0.0:
            continue
        if dist > 0.0:  # inline: a call with an array argument costs reference counting
            inverse = 1.0 / dist
            nx, ny, nz = dx * inverse, dy * inverse, dz * inverse
        else:
            nx, ny, nz = _pair_normal(dx, dy, dz, dist, x0, a, b)
        wa = inverse_mass[a]
        wb = inverse_mass[b]
        share = 1.0 / (wa + wb)  # two divisions a contact, not five: the sweep is latency-bound
        ka = wa * share  # w_a / (w_a + w_b): the fraction of the correction a takes
        kb = wb * share
        if wa > 0.0:
            move = ka * depth
            x[a, 0] += move * nx
            x[a, 1] += move * ny
            x[a, 2] += move * nz
            corrected[a] = 1
        if wb > 0.0:
            move = kb * depth
            x[b, 0] -= move * nx
            x[b, 1] -= move * ny
            x[b, 2] -= move * nz
            corrected[b] = 1
        if friction > 0.0:
            # Relative tangential slip since the start of the step (not either end's own).
            sx = (x[a, 0] - x0[a, 0]) - (x[b, 0] - x0[b, 0])
            sy = (x[a, 1] - x0[a, 1]) - (x[b, 1] - x0[b, 1])
            sz = (x[a, 2] - x0[a, 2]) - (x[b, 2] - x0[b, 2])
            sn = sx * nx + sy * ny + sz * nz
            tx = sx - sn * nx
            ty = sy - sn * ny
            tz = sz - sn * nz
            slip = np.sqrt(tx * tx + ty * ty + tz * tz)
            if slip > 0.0:  # zero slip: nothing to undo (and no 0/0)
                limit = friction * depth
                f = 1.0 if slip <= limit else limit / slip
                if wa > 0.0:
                    x[a, 0] -= ka * f * tx
                    x[a, 1] -= ka * f * ty
                    x[a, 2] -= ka * f * tz
                if wb > 0.0:
                    x[b, 0] += kb * f * tx
                    x[b, 1] += kb * f * ty
                    x[b, 2] += kb * f * tz


@njit(cache=True, nogil=True)
def velocity_pairs(group, counts, pa, pb, x, x0, v, v0, v_int, inverse_mass, radius,
                   restitution, friction, threshold, active, jn, jt, first):  # fmt: skip
    """Velocity pass over the pair candidates of ``group`` (part 0's, then part 1's); returns
    the deepest penetration (m) among all of them at the final positions (0 if none) and the
    number of active contacts.

    Active contacts: the relative normal velocity is set to the rebound target (which also takes
    out the pop-out velocity the feedback gave pre-existing overlap), then kinetic friction
    reduces the relative tangential velocity by at most friction times this pass's own normal
    velocity change (summed over iterations in ``jn``, its positive part: a pass that only pulls
    apart velocities together presses nothing). The friction of the position pass already
    came through the feedback, so it is not counted again.
    """
    deepest = 0.0
    touching = 0
    for t in range(2):
        start = _group_start(counts, t, group)
        d, n = _velocity_pairs(t, start, start + counts[t, group], pa, pb, x, x0, v, v0, v_int,
                               inverse_mass, radius, restitution, friction, threshold, active, jn,
                               jt, first)  # fmt: skip
        deepest = max(deepest, d)
        touching += n
    return deepest, touching


@njit(cache=True, nogil=True)
def _velocity_pairs(t, start, stop, pa, pb, x, x0, v, v0, v_int, inverse_mass, radius,
                    restitution, friction, threshold, active, jn, jt, first):  # fmt: skip
    deepest = 0.0
    touching = 0
    for c in range(np.uint64(start), np.uint64(stop)):
        a = np.uint64(pa[t, c])
        b = np.uint64(pb[t, c])
        dx = x[a, 0] - x[b, 0]
        dy = x[a, 1] - x[b, 1]
        dz = x[a, 2] - x[b, 2]
        d2 = dx * dx + dy * dy + dz * dz
        reach = radius[a] + radius[b]
        if not active[t, c]:
            # Apart (d2 >= reach^2) adds nothing to the deepest overlap, which starts at 0:
            # sqrt(fl(r * r)) == r exactly, so then reach - dist <= 0. Skips a root for the
            # candidates that never touched (NaN still takes the full path).
            if not d2 >= reach * reach:
                deepest = max(deepest, reach - np.sqrt(d2))
            continue
        dist = np.sqrt(d2)
        deepest = max(deepest, reach - dist)
        touching += 1
        if dist > 0.0:  # inline: a call with an array argument costs reference counting
            inverse = 1.0 / dist
            nx, ny, nz = dx * inverse, dy * inverse, dz * inverse
        else:
            nx, ny, nz = _pair_normal(dx, dy, dz, dist, x0, a, b)
        rx, ry, rz = v[a, 0] - v[b, 0], v[a, 1] - v[b, 1], v[a, 2] - v[b, 2]
        vn = rx * nx + ry * ny + rz * nz
        change = -vn  # e = 0 (the default): the target is 0, the approach speeds not needed
        if restitution > 0.0:
            approach_int = -(
                (v_int[a, 0] - v_int[b, 0]) * nx
                + (v_int[a, 1] - v_int[b, 1]) * ny
                + (v_int[a, 2] - v_int[b, 2]) * nz
            )  # fmt: skip
            approach_start = -(
                (v0[a, 0] - v0[b, 0]) * nx + (v0[a, 1] - v0[b, 1]) * ny
                + (v0[a, 2] - v0[b, 2]) * nz
            )  # fmt: skip
            change += rebound_speed(approach_int, approach_start, restitution, threshold)
        wa = inverse_mass[a]
        wb = inverse_mass[b]
        share = 1.0 / (wa + wb)
        ka = wa * share
        kb = wb * share
        if wa > 0.0:
            v[a, 0] += ka * change * nx
            v[a, 1] += ka * change * ny
            v[a, 2] += ka * change * nz
        if wb > 0.0:
            v[b, 0] -= kb * change * nx
            v[b, 1] -= kb * change * ny
            v[b, 2] -= kb * change * nz
        if friction > 0.0:
            pressed = change if first else jn[t, c] + change
            used = 0.0 if first else jt[t, c]
            jn[t, c] = pressed
            budget = friction * max(pressed, 0.0) - used
            tx, ty, tz = rx - vn * nx, ry - vn * ny, rz - vn * nz
            slide = np.sqrt(tx * tx + ty * ty + tz * tz)
            if budget > 0.0 and slide > 0.0:
                cut = min(slide, budget)
                jt[t, c] = used + cut
                f = cut / slide
                if wa > 0.0:
                    v[a, 0] -= ka * f * tx
                    v[a, 1] -= ka * f * ty
                    v[a, 2] -= ka * f * tz
                if wb > 0.0:
                    v[b, 0] += kb * f * tx
                    v[b, 1] += kb * f * ty
                    v[b, 2] += kb * f * tz
            else:
                jt[t, c] = used
    return deepest, touching
