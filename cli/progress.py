"""Progress of a long run on a terminal (rich's bar): frames done, frames per second, time left.

Prints nothing when the stream is not a terminal (a pipe, a file, CI), so logs stay clean. The
bar is redrawn by the run's own calls, at most every quarter second (no refresh thread: it would
take the GIL from the simulation and the recorder).
"""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO

MIN_INTERVAL_S = 0.25


class Progress:
    """A transient bar on ``stream`` (default stderr) for ``total`` frames."""

    def __init__(self, total: int, stream: TextIO | None = None) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.started = self.last = time.perf_counter()
        self.bar: Any = None
        self.task: Any = None

    def _start(self) -> None:
        from rich.console import Console
        from rich.progress import BarColumn, MofNCompleteColumn, TaskProgressColumn, TextColumn
        from rich.progress import Progress as Bar

        console = Console(file=self.stream, force_terminal=True)
        self.bar = Bar(
            TextColumn("frame"), MofNCompleteColumn(), BarColumn(), TaskProgressColumn(),
            TextColumn("{task.fields[rate]} frames/s, {task.fields[left]} s left"),
            console=console, transient=True, auto_refresh=False, redirect_stdout=False,
            redirect_stderr=False,
        )  # fmt: skip
        self.bar.start()
        self.task = self.bar.add_task("run", total=self.total, rate="-", left="-")

    def update(self, done: int) -> None:
        """Report ``done`` frames, at most every quarter second."""
        if not self.enabled:
            return
        now = time.perf_counter()
        if now - self.last < MIN_INTERVAL_S:
            return
        self.last = now
        if self.bar is None:
            self._start()
        rate = done / max(now - self.started, 1e-9)
        left = (self.total - done) / rate if rate > 0 else float("inf")
        self.bar.update(self.task, completed=done, rate=f"{rate:,.0f}", left=f"{left:,.1f}")
        self.bar.refresh()

    def finish(self) -> None:
        """Remove the bar if one was shown."""
        if self.bar is not None:
            self.bar.stop()
            self.bar = None
