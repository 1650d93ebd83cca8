"""Row halves: how motes uses two threads without changing a single bit of the result.

From a size on, the per-row passes that dominate a step (the clear stage, the spring sum, and
the update of semi-implicit Euler, explicit Euler and velocity Verlet) cut the rows into the
same two halves, [0, N // 2) and [N // 2, N), and run each half on a thread of its own; RK4's
and implicit Euler's stages and the other force models stay serial. Keeping the cut the same
in every pass keeps a row's data in the cache of the core that last wrote it; a serial pass
between two parallel ones moves half the columns between the cores twice a step (the figures
are in docs/speed.md). Rows are independent in these passes, so the results do not depend on
the number of threads.

A world splits its rows when it has ``PARALLEL_MIN_PARTICLES`` particles or when a force model
sums by halves (``splits_rows = True``, the spring model from its own threshold on), and only if
:func:`threads_pay`; then its governor (:mod:`motes.ecs.governor`) picks, from the measured step
times, whether the halves run on two threads or in turn on one. On one thread the same passes
run in the same order: the results are the same bits either way.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

PARALLEL_MIN_PARTICLES = 20_000
"""From this many particles the split pays for free particles: below it, starting the threads
costs more than the clear and the update save (measured: docs/speed.md)."""


@njit(cache=True, nogil=True, parallel=True)
def copy_parallel(source, target):
    """``target[:] = source`` (float64 (N, 3) each), each half of the rows on its own thread."""
    n = source.shape[0]
    for half in prange(2):
        start, stop = half * n // 2, (half + 1) * n // 2
        target[start:stop] = source[start:stop]


@njit(cache=True, nogil=True, parallel=True)
def zero_parallel(target):
    """``target[:] = 0`` (float64 (N, 3)), each half of the rows on its own thread."""
    n = target.shape[0]
    for half in prange(2):
        target[half * n // 2 : (half + 1) * n // 2] = 0.0


@njit(cache=True, nogil=True, parallel=True)
def _start_threads(out):
    for half in prange(2):
        out[half] = half


_threads_pay: bool | None = None


def threads_pay() -> bool:
    """Whether a parallel region is cheap enough for the halves: numba may use two or more
    threads (``numba.config.NUMBA_NUM_THREADS``, the most it will start) and its threading layer
    is OpenMP or TBB, not its fallback, the workqueue.

    The workqueue starts each parallel region so slowly that the halves would cost several
    times what they save (docs/speed.md). numba picks it when neither
    TBB nor the system's OpenMP runtime (libgomp, Debian package ``libgomp1``) is installed.
    The answer is found once per process, by starting the threading layer.
    """
    global _threads_pay
    if _threads_pay is None:
        most = int(getattr(numba.config, "NUMBA_NUM_THREADS", 1))  # e.g. NUMBA_NUM_THREADS=1
        _threads_pay = most >= 2
        if _threads_pay:
            _start_threads(np.zeros(2))
            _threads_pay = numba.threading_layer() != "workqueue"
    return _threads_pay
