"""Compiled helpers of the recorder: spring segments and strain colours in one pass.

numpy's fancy indexing and ``linalg.norm`` would make several temporary (S, 3) arrays a frame;
one compiled pass makes none.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def segments_and_colours(start, end, rest_length, full_strain, pairs, colours):
    """Fill ``pairs`` (float32 (S, 2, 3)) from ``start``/``end`` rows and ``colours`` (uint32 (S,)).

    ``start`` and ``end``: float64 (S, 3), m, the two ends of each link.
    Colour: grey at rest, towards red when stretched, blue when compressed, saturating at a
    relative strain of ``full_strain``.
    """
    for s in range(start.shape[0]):
        dx = start[s, 0] - end[s, 0]
        dy = start[s, 1] - end[s, 1]
        dz = start[s, 2] - end[s, 2]
        for k in range(3):
            pairs[s, 0, k] = start[s, k]
            pairs[s, 1, k] = end[s, k]
        length = np.sqrt(dx * dx + dy * dy + dz * dz)
        strain = (length - rest_length[s]) / max(rest_length[s], 1e-9)
        t = min(max(strain / full_strain, -1.0), 1.0)
        grey = 200.0 * (1.0 - abs(t))
        red = min(grey + 255.0 * t, 255.0) if t > 0 else grey
        blue = min(grey - 255.0 * t, 255.0) if t < 0 else grey
        colours[s] = (np.uint32(red) << 24) | (np.uint32(grey) << 16) | (np.uint32(blue) << 8) | 255


@njit(cache=True, nogil=True)
def gather_rows(position, rows, out):
    """out[i] = position[rows[i]] for (N, 3) float64 ``position``."""
    for i in range(rows.shape[0]):
        r = rows[i]
        out[i, 0] = position[r, 0]
        out[i, 1] = position[r, 1]
        out[i, 2] = position[r, 2]
