"""A progress bar over a sweep's tasks, on a terminal only (rich's); nothing off a terminal."""

from __future__ import annotations

import sys
from types import TracebackType
from typing import Any, TextIO


class TaskBar:
    """``with TaskBar("study") as bar: ... bar(done, total)``: tasks finished of those submitted.

    The total grows while chains submit their next runs. Drawn on ``stream`` (default stderr)
    when it is a terminal, and removed when done; otherwise calling it does nothing.
    """

    def __init__(self, description: str, stream: TextIO | None = None) -> None:
        self.stream = stream if stream is not None else sys.stderr
        self.description = description
        self.enabled = bool(getattr(self.stream, "isatty", lambda: False)())
        self.progress: Any = None
        self.task: Any = None

    def __enter__(self) -> TaskBar:
        if self.enabled:
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TimeElapsedColumn

            self.progress = Progress(
                f"[bold]{self.description}[/]", BarColumn(), MofNCompleteColumn(), "tasks",
                TimeElapsedColumn(), console=Console(file=self.stream), transient=True,
            )  # fmt: skip
            self.progress.start()
            self.task = self.progress.add_task(self.description, total=None)
        return self

    def __call__(self, done: int, total: int) -> None:
        if self.progress is not None:
            self.progress.update(self.task, completed=done, total=total)

    def __exit__(
        self, kind: type[BaseException] | None, error: BaseException | None, trace: TracebackType
    ) -> None:
        if self.progress is not None:
            self.progress.stop()
            self.progress = None
