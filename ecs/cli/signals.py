"""SIGINT and SIGTERM during ``motes run``: a request to stop, never an exception mid-write.

Python runs a signal's handler in the main thread, whichever thread the kernel delivered the
signal to, between two bytecodes. So while a recording is open (:class:`StopRequests`) the
handler only notes the signal: the simulation loop stops at its next step, and the recording is
closed, checked and moved into place with nothing cut short, however many signals follow (each is
noted; the first decides the exit status, 130 or 143). Before and after that, SIGINT raises
``KeyboardInterrupt`` and SIGTERM raises :class:`Interrupted`, which stop the command at once
with nothing written (``motes.ecs.cli.main`` turns both into one line).

The threads motes starts (the recorder's worker, the recording's drain) and the threads Rerun
starts while a stream is created do not take the signals at all (:func:`blocked`): they inherit
a mask that blocks both, so the kernel delivers them to the main thread, and no system call in
those threads is interrupted (``EINTR``) or has a handler's flag tripped under it.
"""

from __future__ import annotations

import signal
from collections.abc import Iterator
from contextlib import contextmanager
from types import FrameType
from typing import Any

STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interrupted(BaseException):
    """SIGTERM (or, with ``signum``, SIGINT) received while nothing was open: stop now.

    Not an error (the user asked to stop): a BaseException, like ``KeyboardInterrupt``, so that
    no ``except Exception`` swallows it."""

    def __init__(self, signum: int = signal.SIGTERM) -> None:
        super().__init__(signum)
        self.signum = signum


def signal_name(signum: int) -> str:
    """``SIGINT`` or ``SIGTERM``."""
    return signal.Signals(signum).name


def raise_interrupted(signum: int, frame: FrameType | None) -> None:
    """SIGTERM's handler outside a recording: stop the command (SIGINT keeps Python's own)."""
    raise Interrupted(signum)


@contextmanager
def blocked() -> Iterator[None]:
    """Block SIGINT and SIGTERM in this thread while the block runs; threads started inside it
    (by motes or by Rerun's native code) inherit the mask and never take either signal."""
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def block_in_this_thread() -> None:
    """First statement of a worker thread's target: this thread never takes SIGINT or SIGTERM
    (a thread started outside :func:`blocked` would otherwise inherit an open mask)."""
    signal.pthread_sigmask(signal.SIG_BLOCK, STOP_SIGNALS)


class StopRequests:
    """While open, SIGINT and SIGTERM only note a request to stop (:attr:`first`, :attr:`count`).

    A context manager for the main thread; outside the main thread it changes nothing (Python
    lets only the main thread set handlers) and notes nothing.
    """

    def __init__(self) -> None:
        self.first: int | None = None
        self.count = 0
        self._previous: dict[int, Any] = {}

    def note(self, signum: int, frame: FrameType | None = None) -> None:
        """The handler: remember the first signal, count them all; never raise."""
        if self.first is None:
            self.first = signum
        self.count += 1

    @property
    def requested(self) -> bool:
        return self.first is not None

    def __enter__(self) -> StopRequests:
        try:
            for signum in STOP_SIGNALS:
                self._previous[signum] = signal.signal(signum, self.note)
        except ValueError:  # not the main thread
            self.__exit__()
        return self

    def __exit__(self, *exc: object) -> None:
        for signum, previous in self._previous.items():
            signal.signal(signum, previous)
        self._previous.clear()
