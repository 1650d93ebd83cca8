"""The recorder's compiled pass over one frame: gather, strain colour and energy at once.

One pass over the particles and one over the segments, writing straight into the chunk buffers the
frame is logged from, makes no temporary array: numpy's fancy indexing and ``linalg.norm`` would
make several (S, 3) arrays a frame. The kernels release the GIL, so the simulation thread runs
on while the recorder's worker draws.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def draw_segments(position, segments, per_full, pairs, colours):
    """Segments, colours and elastic energy of the ``segments``: (start, end, point, rest,
    inverse_rest, stiffness, bungee), from ``start`` rows to ``end`` rows (int64 (L,)), or to
    the fixed ``point`` (float64 (L, 3), m) where ``end`` is negative (anchors).

    ``position``: float64 (rows, 3), m. ``rest``: float64 (L,), m, and ``inverse_rest`` its
    inverse (1/m, from at least 1e-9 m); ``stiffness``: float64 (L,), N/m (0 for segments whose
    model is not a Hooke spring: drawn, no energy); ``bungee``: bool (L,); ``per_full``: 1 over
    the strain drawn in full colour. Writes ``pairs`` (float32 (L, 2, 3), m) and ``colours``
    (uint32 RGBA (L,)): grey at rest, towards red stretched and blue compressed, full from
    that strain on; a bungee shorter than its rest length is slack, grey. Returns the energy
    sum k (|d| - l)^2 / 2 (J), a bungee counting only while stretched, as the force models do.
    """
    start, end, point, rest, inverse_rest, stiffness, bungee = segments
    energy = 0.0
    for s in range(start.shape[0]):
        i = start[s]
        j = end[s]
        ax, ay, az = position[i, 0], position[i, 1], position[i, 2]
        if j >= 0:
            bx, by, bz = position[j, 0], position[j, 1], position[j, 2]
        else:
            bx, by, bz = point[s, 0], point[s, 1], point[s, 2]
        pairs[s, 0, 0], pairs[s, 0, 1], pairs[s, 0, 2] = ax, ay, az
        pairs[s, 1, 0], pairs[s, 1, 1], pairs[s, 1, 2] = bx, by, bz
        dx, dy, dz = ax - bx, ay - by, az - bz
        stretch = np.sqrt(dx * dx + dy * dy + dz * dz) - rest[s]
        slack = bungee[s] and stretch < 0.0  # a slack cord pushes nothing: grey, not blue
        t = 0.0 if slack else min(max(stretch * inverse_rest[s] * per_full, -1.0), 1.0)
        grey = 200.0 - 200.0 * abs(t)
        red, blue = grey, grey
        if t > 0:
            red = min(grey + 255.0 * t, 255.0)
        else:
            blue = min(grey - 255.0 * t, 255.0)
        colours[s] = (
            (np.uint32(red) << 24)
            | (np.uint32(grey) << 16)
            | (np.uint32(blue) << 8)
            | np.uint32(255)
        )
        if not slack:
            energy += 0.5 * stiffness[s] * stretch * stretch
    return energy


@njit(cache=True, nogil=True)
def draw_particles(position, velocity, mass, order, gravity, points, bounds):
    """Points in drawing order, kinetic energy and uniform gravity's potential energy.

    ``position``, ``velocity``: float64 (rows, 3), m and m/s; ``mass``: float64 (rows,), kg
    (inf: immovable, no energy); ``order``: int64 (N,), the rows to draw; ``gravity``: float64
    (3,), m/s^2 (zeros when the world has no uniform gravity). Writes ``points`` (float32
    (N, 3), m), widens ``bounds`` (float64 (2, 3): lower and upper corner, m) to hold them, and
    returns (sum m |v|^2 / 2, -sum m g.p), J.
    """
    kinetic = 0.0
    potential = 0.0
    gx, gy, gz = gravity[0], gravity[1], gravity[2]
    for k in range(order.shape[0]):
        r = order[k]
        px, py, pz = position[r, 0], position[r, 1], position[r, 2]
        points[k, 0], points[k, 1], points[k, 2] = px, py, pz
        bounds[0, 0], bounds[1, 0] = min(bounds[0, 0], px), max(bounds[1, 0], px)
        bounds[0, 1], bounds[1, 1] = min(bounds[0, 1], py), max(bounds[1, 1], py)
        bounds[0, 2], bounds[1, 2] = min(bounds[0, 2], pz), max(bounds[1, 2], pz)
        m = mass[r]
        if np.isfinite(m):
            vx, vy, vz = velocity[r, 0], velocity[r, 1], velocity[r, 2]
            kinetic += 0.5 * m * (vx * vx + vy * vy + vz * vz)
            potential -= m * (gx * px + gy * py + gz * pz)
    return kinetic, potential
