"""Row halves: how motes uses two threads without changing a single bit of the result.

From a size on, the per-row passes that dominate a step (the clear stage, the spring sum, and
the update of semi-implicit Euler, explicit Euler and velocity Verlet) cut the rows into the
same two halves, [0, N // 2) and [N // 2, N), and run each half on a thread of its own; RK4's
and implicit Euler's stages and the other force models stay serial. Keeping the cut the same
in every pass keeps a row's data in the cache of the core that last wrote it; a serial pass
between two parallel ones moves half the columns between the cores twice a step (G = 100
cloth: 91 -> 69 us a step once the clear and the update were split like the spring sum). Rows
are independent in these passes, so the results do not depend on the number of threads.

A world splits its rows when it has ``PARALLEL_MIN_PARTICLES`` particles or when a force model
sums by halves (``row_halves = True``, the spring model from its own threshold on), and only if
:func:`threads_pay`; then its :class:`ThreadGovernor` picks, from the measured step times,
whether the halves run on two threads or in turn on one. On one thread the same passes run in
the same order: the results are the same bits either way.
"""

from __future__ import annotations

import numba
import numpy as np
from numba import njit, prange

PARALLEL_MIN_PARTICLES = 20_000
"""From this many particles the split pays for free particles (measured, clear and update of a
step: 20,000 particles 60 -> 54 us; at 10,000, 20 -> 28 us, the threads' start-up dominates)."""


@njit(cache=True, nogil=True, parallel=True)
def copy_halves(source, target):
    """``target[:] = source`` (float64 (N, 3) each), each half of the rows on its own thread."""
    n = source.shape[0]
    for half in prange(2):
        start, stop = half * n // 2, (half + 1) * n // 2
        target[start:stop] = source[start:stop]


@njit(cache=True, nogil=True, parallel=True)
def zero_halves(target):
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

    The workqueue starts each parallel region so slowly that the halves would cost 6x (G = 100
    cloth: 22-25 M particle-steps/s against 126-143 M with OpenMP). numba picks it when neither
    TBB nor the system's OpenMP runtime (libgomp, Debian package ``libgomp1``) is installed.
    The answer is found once per process, by starting the threading layer.
    """
    global _threads_pay
    if _threads_pay is None:
        _threads_pay = numba.config.NUMBA_NUM_THREADS >= 2  # e.g. NUMBA_NUM_THREADS=1, one core
        if _threads_pay:
            _start_threads(np.zeros(2))
            _threads_pay = numba.threading_layer() != "workqueue"
    return _threads_pay


class ThreadGovernor:
    """Chooses, window by window, between the halves on two threads and in turn on one.

    Two threads win on an idle machine (G = 100 cloth: about 70 against 110 us a step here) but
    lose tenfold when another process keeps a core busy: a thread waiting at a parallel region's
    end for one the kernel has descheduled waits for its whole time slice (14 against 88 M
    particle-steps/s with a busy loop on the second core). Both ways give the same bits, so the
    choice is free to follow the clock: the world times each step's force and integrate stages,
    the governor takes the median over ``WINDOW`` steps per way, keeps the cheaper way, and now
    and then tries the other again: every ``PROBE_FIRST`` windows, twice as long after each try
    that clearly lost (up to ``PROBE_MOST``), at once when the way in use surges; a try is given
    up after a hopeless step. A way that costs 10x costs well under a percent in tries.
    """

    WINDOW = 8
    """Steps a way is timed over before it is compared."""
    PROBE_FIRST = 16
    PROBE_MOST = 1024
    """Windows between tries of the way not in use: doubled after each losing try, up to this."""
    MARGIN = 0.95
    """A try must come out this much cheaper (median time ratio) than the way in use to be kept."""
    SURGE = 0.7
    """A window of the way in use this much dearer than the other way's median (other / current)
    starts a try at once: a core that just got busy is left within a window."""
    LOST = 1.2
    """A try that came out this much dearer (try / other) waits twice as long for the next."""
    HOPELESS = 4.0
    """A try ends after a step (its second or later) that took this many times the other way's
    median."""

    def __init__(self) -> None:
        self.threads = True
        self.cost: dict[bool, float | None] = {True: None, False: None}
        self._window: list[float] = []  # step times of the window under way, s
        self._probing = False
        self._probe_in = 0  # windows until the next try of the other way
        self._probe_every = self.PROBE_FIRST
        self._pinned = False

    def pin(self, threads: bool) -> None:
        """Use one way from now on and stop timing (for tests and measurements)."""
        self.threads = threads
        self._pinned = True

    def observe(self, seconds: float) -> None:
        """Count one step of the current way that took ``seconds``; may switch ways."""
        if self._pinned:
            return
        window = self._window
        window.append(seconds)
        other = self.cost[not self.threads]
        # A try's first step may wake sleeping threads or cold caches: judge from its second.
        hopeless = (
            self._probing
            and other is not None
            and len(window) >= 2
            and seconds > self.HOPELESS * other
        )
        if len(window) < self.WINDOW and not hopeless:
            return
        current = self.threads
        window.sort()
        self.cost[current] = window[len(window) // 2]  # the median: deaf to one hiccup
        window.clear()
        if self._probing:  # a try just ended: keep the way that won
            self._probing = False
            cost = self.cost[current]
            won = other is None or cost < other * self.MARGIN
            clearly_lost = other is not None and cost > other * self.LOST
            longer = min(2 * self._probe_every, self.PROBE_MOST)
            self._probe_every = longer if clearly_lost else self.PROBE_FIRST
            self._probe_in = self._probe_every
            self.threads = current if won else not current
        elif other is None or self._probe_in <= 0 or other < self.cost[current] * self.SURGE:
            # Never tried, due, or the way in use got much dearer than the other was: try it.
            self._probing = True
            self.threads = not current
        else:
            self._probe_in -= 1
