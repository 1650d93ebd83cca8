"""Progress of a long run on a terminal: frames done, frames per second, time left.

Prints nothing when the stream is not a terminal (a pipe, a file, CI), so logs stay clean.
"""

from __future__ import annotations

import sys
import time
from typing import TextIO

MIN_INTERVAL_S = 0.25


class Progress:
    """One self-overwriting status line on ``stream`` (default stderr) for ``total`` frames."""

    def __init__(self, total: int, stream: TextIO | None = None) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.started = time.perf_counter()
        self.last = self.started
        self.shown = False

    def update(self, done: int) -> None:
        """Report ``done`` frames, at most every quarter second."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < MIN_INTERVAL_S:
            return
        self.last = now
        rate = done / max(now - self.started, 1e-9)
        left = (self.total - done) / rate if rate > 0 else float("inf")
        self.stream.write(
            f"\r  frame {done}/{self.total}  {rate:,.0f} frames/s  {left:,.1f} s left "
        )
        self.stream.flush()
        self.shown = True

    def finish(self) -> None:
        """Clear the status line if one was shown."""
        if self.shown:
            self.stream.write("\r\033[K")
            self.stream.flush()
            self.shown = False
