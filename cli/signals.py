"""SIGINT and SIGTERM during ``motes run``: a request to stop, never an exception mid-write.

Python runs a signal's handler in the main thread, whichever thread the kernel delivered the
signal to, between two bytecodes. So while a recording is open (:class:`StopRequests`) the
handler only notes the signal: the simulation loop stops at its next step, and the recording is
closed, checked and moved into place with nothing cut short, however many signals follow (each is
noted; the first handled decides the exit status, 130 or 143: Python handles signals that
arrived during one C call together, SIGINT first). Before that (:func:`interruptible`: the
scene is read, the world built, kernels compiled) the first signal raises ``KeyboardInterrupt``
or :class:`Interrupted`, which stop the command at once with nothing written
(``motes.cli.main`` turns both into one line), and later ones are ignored: a second Ctrl-C
must not interrupt the report of the first.

When motes owns the process (the console script, ``python -m motes``: :data:`owns_process`),
the handlers stay as they are once a command has set them, and once the command has returned
both signals are ignored (:func:`ignore_from_now`): Python restores the default disposition of
every signal it handles while it shuts down, so a signal then would kill the process, whatever
its exit status was to be. A program that calls ``main`` itself gets its own handlers back
after each command.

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
owns_process = False
"""Set by the console entry point: then handlers are not given back (see the module)."""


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


def ignore_from_now() -> None:
    """Ignore both signals for the rest of the process (Python's shutdown leaves an ignored
    signal ignored, where it resets a handled one to the default, which kills)."""
    for signum in STOP_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


@contextmanager
def interruptible() -> Iterator[None]:
    """The first SIGINT raises ``KeyboardInterrupt``, the first SIGTERM :class:`Interrupted`;
    any signal after the first is ignored. For the main thread; elsewhere nothing changes."""
    raised: list[int] = []

    def handler(signum: int, frame: FrameType | None) -> None:
        if raised:
            return
        raised.append(signum)
        raise KeyboardInterrupt() if signum == signal.SIGINT else Interrupted(signum)

    with _handlers(handler):
        yield


@contextmanager
def _handlers(handler: Any) -> Iterator[None]:
    """``handler`` for both signals while the block runs (given back unless motes owns the
    process); nothing if this is not the main thread."""
    previous = {}
    try:
        for signum in STOP_SIGNALS:
            previous[signum] = signal.signal(signum, handler)
    except ValueError:  # not the main thread: Python lets only it set handlers
        pass
    try:
        yield
    finally:
        if not owns_process:
            for signum, old in previous.items():
                signal.signal(signum, old)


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
        self._installed: Any = None

    def note(self, signum: int, frame: FrameType | None = None) -> None:
        """The handler: remember the first signal, count them all; never raise."""
        if self.first is None:
            self.first = signum
        self.count += 1

    @property
    def requested(self) -> bool:
        return self.first is not None

    def __enter__(self) -> StopRequests:
        self._installed = _handlers(self.note)
        self._installed.__enter__()
        return self

    def __exit__(self, *exc: object) -> None:
        self._installed.__exit__(None, None, None)
