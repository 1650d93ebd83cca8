#!/usr/bin/env python3
"""What the kept candidate list (the Verlet list, systems/constraints/neighbours.py) saves against
the plain grid search every step, on benchmarks/contacts.py's box (10,000 spheres settling,
60 Hz frames of 4 substeps): issue 18 finding 7 keeps it only if it pays at least 15 %.

    python benchmarks/verlet_list_gain.py [BLOCKS]

Two worlds settle for 1 s (not timed), one with the list, one whose solver's ``_plan`` is
replaced by one that never keeps a list (the plain search); then BLOCKS (default 6) blocks of
40 steps of each, interleaved so that both see the same load, are timed. The two worlds must
stay bit-identical (the list changes no result); the median and the minimum per 60 Hz frame are
printed, with the load.
"""

from __future__ import annotations

import os
import statistics
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from contacts import Motes

from motes.systems.constraints import grid, solver

original = solver._plan


def plain(x, count, s):
    """A ``_plan`` that keeps no list: every step searches the grid."""
    s.kept.valid = False
    return grid.NO_CHANGES


def block(engine, patched, steps=40):
    """Seconds per 60 Hz frame of ``steps`` substeps, with the plain search if ``patched``."""
    solver._plan = plain if patched else original
    t = time.perf_counter()
    for _ in range(steps):
        engine.step(1 / 240)
    solver._plan = original
    return (time.perf_counter() - t) / steps * 4  # per 60 Hz frame


def main(blocks: int) -> int:
    print("load before", os.getloadavg())
    listed, plain_search = Motes(10_000), Motes(10_000)
    for _ in range(240):
        listed.step(1 / 240)
    solver._plan = plain
    for _ in range(240):
        plain_search.step(1 / 240)
    solver._plan = original
    a, b = listed.world, plain_search.world
    same = np.array_equal(a.positions, b.positions) and np.array_equal(a.velocities, b.velocities)
    print("same bits after settling:", same)
    ta, tb = [], []
    for _ in range(blocks):
        ta.append(block(listed, False))
        tb.append(block(plain_search, True))
    print("same bits after timing:", np.array_equal(a.positions, b.positions))
    ma, mb = statistics.median(ta), statistics.median(tb)
    print(
        f"verlet list {1e3 * ma:.2f} ms a frame (min {1e3 * min(ta):.2f}), plain grid "
        f"{1e3 * mb:.2f} (min {1e3 * min(tb):.2f}); the list saves {100 * (1 - ma / mb):.1f} % "
        f"(of the minima {100 * (1 - min(ta) / min(tb)):.1f} %)"
    )
    print("load after", os.getloadavg())
    return 0


if __name__ == "__main__":
    raise SystemExit(main(int(sys.argv[1]) if len(sys.argv) > 1 else 6))
