"""The kernels of Hooke springs: springs between two particles, anchored springs to a point.

Springs: f_a = -k (L - l) u, f_b = -f_a; anchors: the same law with d = p - point.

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

Springs are summed in the order of their arrays; :mod:`motes.systems.forces.springs` chooses it
(entity-id order, or the row halves that two threads can share without changing a bit).

The kernels take a table's arrays as one tuple: ``springs`` is (a, b, stiffness, rest_length,
bungee, alive), each (S,): the ends' particle rows (int64), N/m, m, and two bools;
``anchors`` is (rows, point, stiffness, rest_length, bungee): the particle rows (int64 (A,)),
the fixed points (float64 (A, 3), m), then as for springs. (Plain tuples, not named ones:
numba types a plain tuple at a call as fast as loose arrays, a named tuple slower;
benchmarks/kernel_calls.py.)

All the Hooke kernels live in this one module because numba's disk cache does not notice a change
to a jitted callee in another module: kept together, editing this file recompiles every kernel
that calls :func:`hooke_scale` or :func:`spring_jacobian_apply`.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange


@njit(cache=True, nogil=True, inline="always")
def hooke_scale(dx, dy, dz, stiffness, rest_length, bungee):
    """(-k (L - l) / L, True) for a spring of separation d = (dx, dy, dz) m: the force on its first
    end is that scale times d (N). (0, False) when it exerts nothing: L = 0 (the direction is
    undefined) or a slack bungee."""
    length = np.sqrt(dx * dx + dy * dy + dz * dz)
    stretch = length - rest_length
    if length == 0.0 or (bungee and stretch <= 0.0):
        return 0.0, False
    return -stiffness * stretch / length, True


@njit(cache=True, nogil=True)
def accumulate_springs(position, springs, force):
    """Add every live spring's force into ``force`` (float64 (N, 3), N), in slot order: each
    particle gets its springs' terms in slot (= id) order."""
    end_a, end_b, stiffness, rest_length, bungee, alive = springs
    # Unsigned indices spare numba's negative-index wraparound on every access; with it, the
    # loop spilled registers to the stack and ran markedly slower (docs/speed.md).
    for s in range(np.uint64(0), np.uint64(end_a.shape[0])):
        if not alive[s]:
            continue
        i = np.uint64(end_a[s])
        j = np.uint64(end_b[s])
        dx = position[i, 0] - position[j, 0]
        dy = position[i, 1] - position[j, 1]
        dz = position[i, 2] - position[j, 2]
        scale, pulls = hooke_scale(dx, dy, dz, stiffness[s], rest_length[s], bungee[s])
        if not pulls:
            continue
        force[i, 0] += scale * dx
        force[i, 1] += scale * dy
        force[i, 2] += scale * dz
        force[j, 0] -= scale * dx
        force[j, 1] -= scale * dy
        force[j, 2] -= scale * dz


@njit(cache=True, nogil=True, inline="always")
def spring_term(position, springs, s, terms, pulls):
    """Spring ``s``'s force on its end a, N, into ``terms[s]``; ``pulls[s]``: whether it acts."""
    end_a, end_b, stiffness, rest_length, bungee, alive = springs
    pulls[s] = False
    if not alive[s]:
        return
    i = np.uint64(end_a[s])
    j = np.uint64(end_b[s])
    dx = position[i, 0] - position[j, 0]
    dy = position[i, 1] - position[j, 1]
    dz = position[i, 2] - position[j, 2]
    scale, acts = hooke_scale(dx, dy, dz, stiffness[s], rest_length[s], bungee[s])
    if acts:
        terms[s, 0] = scale * dx
        terms[s, 1] = scale * dy
        terms[s, 2] = scale * dz
        pulls[s] = True


@njit(cache=True, nogil=True, parallel=True)
def spring_terms(position, springs, terms, pulls):
    """Every spring's term (see :func:`spring_term`), the springs shared among the threads."""
    for s in prange(springs[0].shape[0]):
        spring_term(position, springs, s, terms, pulls)


@njit(cache=True, nogil=True, parallel=True)
def gather_spring_terms(head, nxt, terms, pulls, force):
    """Each row's springs' terms added into ``force`` (float64 (N, 3)) in list (= id) order: + on
    end a, - on end b; each half of the rows on a thread of its own.

    ``head`` (N,) and ``nxt`` (2 S,) are the table's per-row lists (node 2 s: end a of spring s,
    2 s + 1: end b). A row gets the same terms in the same order as from
    :func:`accumulate_springs`, so the bits are the same, whatever the threads.
    """
    n = force.shape[0]
    for half in prange(2):
        for r in range(half * n // 2, (half + 1) * n // 2):
            node = head[r]
            if node < 0:
                continue
            fx, fy, fz = force[r, 0], force[r, 1], force[r, 2]
            while node >= 0:
                s = node >> 1
                if pulls[s]:
                    if node & 1:
                        fx -= terms[s, 0]
                        fy -= terms[s, 1]
                        fz -= terms[s, 2]
                    else:
                        fx += terms[s, 0]
                        fy += terms[s, 1]
                        fz += terms[s, 2]
                node = nxt[node]
            force[r, 0], force[r, 1], force[r, 2] = fx, fy, fz


@njit(cache=True, nogil=True)
def accumulate_anchors(position, anchors, force):
    """Add each anchor's force into ``force`` (float64 (N, 3), N)."""
    rows, point, stiffness, rest_length, bungee = anchors
    for s in range(rows.shape[0]):
        i = np.uint64(rows[s])  # unsigned: no wraparound check (see accumulate_springs)
        dx = position[i, 0] - point[s, 0]
        dy = position[i, 1] - point[s, 1]
        dz = position[i, 2] - point[s, 2]
        scale, pulls = hooke_scale(dx, dy, dz, stiffness[s], rest_length[s], bungee[s])
        if not pulls:
            continue
        force[i, 0] += scale * dx
        force[i, 1] += scale * dy
        force[i, 2] += scale * dz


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
def differential_springs(position, springs, dx, out):
    """Add (df/dx) dx of every live spring into ``out`` (float64 (N, 3), N); ``dx`` (N, 3), m.

    Serial, springs in entity-id order, for a reproducible sum.
    """
    end_a, end_b, stiffness, rest_length, bungee, alive = springs
    for s in range(end_a.shape[0]):
        if not alive[s]:
            continue
        i = np.uint64(end_a[s])  # unsigned: no wraparound check (see accumulate_springs)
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
def differential_anchors(position, anchors, dx, out):
    """Add (df/dx) dx of every anchor into ``out`` (float64 (N, 3), N); ``dx`` is (N, 3), m."""
    rows, point, stiffness, rest_length, bungee = anchors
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
def spring_energy(position, springs):
    """Elastic energy sum k (L - l)^2 / 2, J, of the live springs (a slack bungee: none)."""
    end_a, end_b, stiffness, rest_length, bungee, alive = springs
    energy = 0.0
    for s in range(end_a.shape[0]):
        if alive[s]:
            i, j = end_a[s], end_b[s]
            dx = position[i, 0] - position[j, 0]
            dy = position[i, 1] - position[j, 1]
            dz = position[i, 2] - position[j, 2]
            energy += elastic_energy(dx, dy, dz, stiffness[s], rest_length[s], bungee[s])
    return energy


@njit(cache=True, nogil=True)
def anchor_energy(position, anchors):
    """Elastic energy, J, of the anchors, as :func:`spring_energy`."""
    rows, point, stiffness, rest_length, bungee = anchors
    energy = 0.0
    for s in range(rows.shape[0]):
        i = rows[s]
        dx = position[i, 0] - point[s, 0]
        dy = position[i, 1] - point[s, 1]
        dz = position[i, 2] - point[s, 2]
        energy += elastic_energy(dx, dy, dz, stiffness[s], rest_length[s], bungee[s])
    return energy


@njit(cache=True, nogil=True, inline="always")
def elastic_energy(dx, dy, dz, stiffness, rest_length, bungee):
    """k (L - l)^2 / 2, J, of a spring of separation d = (dx, dy, dz) m; 0 for a slack bungee
    (adding it changes no sum: the sums start at +0 and add no negative term)."""
    stretch = np.sqrt(dx * dx + dy * dy + dz * dz) - rest_length
    if bungee and stretch < 0.0:
        return 0.0
    return 0.5 * stiffness * stretch * stretch
