"""The thread governor: one or two threads for a world's row halves, by the clock.

See :mod:`motes.ecs.parallel` for what the halves are and why either way gives the same bits.
"""

from __future__ import annotations


class ThreadGovernor:
    """Chooses, window by window, between the halves on two threads and in turn on one.

    Two threads win on an idle machine but lose several times over when another process keeps
    a core busy: a thread waiting at a parallel region's end for one the kernel has descheduled
    waits for its whole time slice (the figures are in docs/speed.md). Both ways give the same
    bits, so the
    choice is free to follow the clock: the world times each step's force and integrate stages,
    the governor takes the median over ``WINDOW`` steps per way, keeps the cheaper way, and now
    and then tries the other again: every ``PROBE_FIRST`` windows, twice as long after each try
    that clearly lost (up to ``PROBE_MOST``), at once when the way in use surges; a try is given
    up after a hopeless step. The tries of a way that costs ten times more stay well under a
    percent of the steps.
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
        cost = window[len(window) // 2]  # the median: deaf to one hiccup
        self.cost[current] = cost
        window.clear()
        if self._probing:  # a try just ended: keep the way that won
            self._probing = False
            won = other is None or cost < other * self.MARGIN
            clearly_lost = other is not None and cost > other * self.LOST
            longer = min(2 * self._probe_every, self.PROBE_MOST)
            self._probe_every = longer if clearly_lost else self.PROBE_FIRST
            self._probe_in = self._probe_every
            self.threads = current if won else not current
        elif other is None or self._probe_in <= 0 or other < cost * self.SURGE:
            # Never tried, due, or the way in use got much dearer than the other was: try it.
            self._probing = True
            self.threads = not current
        else:
            self._probe_in -= 1
