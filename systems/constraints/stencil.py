"""The half stencil of the pair search: the rows of cells a cell looks into for its pairs.

Cells are visited in index order (x fastest, z slowest). A cell meets its later particles and
the cells after it once: its own x-row (row 0: its own later particles and the next cell in x),
then four rows of three cells each in x (k0 - 1 to k0 + 1): the next y-row at the same z (row
1) and the three y-rows of the next z-layer (rows 2-4). Every pair of neighbouring cells is
met exactly once, from the earlier cell.
"""

from __future__ import annotations

from numba import njit

ROWS = 5
"""Rows of the half stencil."""


@njit(inline="always")
def row_offsets(row):
    """(e1, e2): the y and z offsets (in cells) of half-stencil row ``row`` in [0, ROWS)."""
    if row == 0:
        return 0, 0
    if row == 1:
        return 1, 0
    return row - 3, 1
