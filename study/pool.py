"""Where a sweep's runs execute: in this process, or as tasks on a Dask distributed cluster.

A sweep is a list of *chains*: generators that yield what they need next, a :class:`Call` (a
function and its arguments, to be run as a task) or a task already submitted, and receive its
result. A chain decides its next run from its last (a dt sweep that stops once it reaches
rounding, a tuner's search that stops at the first dt meeting the tolerance), so what runs
depends only on results, never on which task finished first: the same inputs give the same
runs and the same rows wherever they ran. :func:`drive` runs every chain to its end on a pool.

- :class:`InProcess` runs each call when it is submitted, in this process (``--workers 1``).
- :class:`OnDask` submits calls to a ``distributed.Client``; a task's arguments may be other
  tasks (Dask passes their results between workers). A worker that dies loses nothing: the
  scheduler runs its tasks again elsewhere, and the chain waiting for one simply waits longer.

Run tasks hold :func:`one_run` while they are timed: one run at a time per worker process,
whatever its thread count, with numba's threads pinned to 1 on a worker, so that runs do not
fight over cores and wall times mean the same thing on every worker.
"""

from __future__ import annotations

import importlib.util
import itertools
import logging
import os
import sys
import threading
import warnings
from collections import deque
from collections.abc import Callable, Generator, Hashable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol

from motes.ecs.errors import MotesError

Progress = Callable[[int, int], None]
"""Called with (tasks finished, tasks submitted) after each task finishes."""

CONNECT_TIMEOUT = "10s"
"""How long ``--scheduler`` waits for the scheduler to answer."""


@dataclass(frozen=True)
class Call:
    """``function(*args)`` as a task; ``function`` must be importable (a module-level function)."""

    function: Callable[..., Any]
    args: tuple[Any, ...] = ()


class Task(Protocol):
    """A submitted call: an in-process result or a Dask future."""

    @property
    def key(self) -> Hashable: ...


Chain = Generator["Call | Any", Any, Any]
"""Yields calls (or tasks), receives their results, returns its own result."""


class Pool(Protocol):
    """What :func:`drive` needs of a place to run calls."""

    def submit(self, call: Call) -> Any: ...

    def completion(self) -> Any:
        """An iterable of finished tasks to which more can be added while it is iterated."""
        ...

    def result(self, task: Any) -> Any: ...


# --- in this process -----------------------------------------------------------------------------


@dataclass(frozen=True)
class Done:
    """A call already run in this process: its result, under a unique key."""

    key: int
    value: Any


class _Queue:
    """In-process completion: tasks come out in the order they were added."""

    def __init__(self) -> None:
        self.tasks: deque[Done] = deque()

    def add(self, task: Done) -> None:
        self.tasks.append(task)

    def __iter__(self) -> Iterator[Done]:
        while self.tasks:
            yield self.tasks.popleft()


class InProcess:
    """Run every call at once, here: no cluster, for debugging and for ``--workers 1``."""

    workers = 1

    def __init__(self) -> None:
        self._keys = itertools.count()

    def submit(self, call: Call) -> Done:
        args = [a.value if isinstance(a, Done) else a for a in call.args]
        return Done(next(self._keys), call.function(*args))

    def completion(self) -> _Queue:
        return _Queue()

    def result(self, task: Done) -> Any:
        return task.value


# --- on a Dask cluster ---------------------------------------------------------------------------


class OnDask:
    """Submit calls as tasks to a ``distributed.Client`` (every task is impure: it is timed)."""

    def __init__(self, client: Any) -> None:
        self.client = client

    @property
    def workers(self) -> int:
        return len(self.client.scheduler_info(n_workers=-1)["workers"])

    def submit(self, call: Call) -> Any:
        return self.client.submit(call.function, *call.args, pure=False)

    def completion(self) -> Any:
        from distributed import as_completed

        return as_completed()

    def result(self, task: Any) -> Any:
        return task.result()


WORKERS_PER_CORE = 4
"""``--workers`` may start at most this many worker processes a core: each is a Python process
with its own compiled kernels (about 200 MB), and more than a few a core only wait."""


def has_cluster_extra() -> bool:
    """Whether Dask's ``distributed`` is installed (the ``cluster`` extra), without importing it."""
    return importlib.util.find_spec("distributed") is not None


def cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


@contextmanager
def open_pool(scheduler: str | None = None, workers: int | None = None) -> Iterator[Pool]:
    """The pool a command asked for: ``scheduler``, an existing cluster's address; ``workers``,
    a ``LocalCluster`` of that many single-threaded processes (1: in this process, no cluster);
    neither, one worker process per core when the ``cluster`` extra (Dask) is installed, else
    this process. A cluster started here is closed on leaving."""
    if scheduler is not None and workers is not None:
        raise MotesError("--scheduler and --workers: give one or the other, not both")
    if workers is not None and workers < 1:
        raise MotesError(f"--workers: must be >= 1, got {workers}")
    most = WORKERS_PER_CORE * cores()
    if workers is not None and workers > most:
        raise MotesError(
            f"--workers: at most {most} on this machine ({WORKERS_PER_CORE} a core), got {workers}"
        )
    if workers is None and scheduler is None and not has_cluster_extra():
        workers = 1
    if workers == 1:
        yield InProcess()
        return
    if not has_cluster_extra():
        asked = f"--scheduler {scheduler}" if scheduler is not None else f"--workers {workers}"
        raise MotesError(
            f"{asked} runs on Dask, which is not installed: pip install 'motes[cluster]'"
        )
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout=CONNECT_TIMEOUT)
        except (OSError, TimeoutError, ValueError, TypeError) as error:
            raise MotesError(f"--scheduler {scheduler}: cannot connect: {error}") from None
        with client:
            yield OnDask(client)
        return
    with warnings.catch_warnings():  # its HTTP server moves off a busy default port: say nothing
        warnings.filterwarnings("ignore", "Port .* is already in use", UserWarning)
        cluster = LocalCluster(
            n_workers=workers or cores(),
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.ERROR,
            # No NUMBA_NUM_THREADS here: Dask sets a worker's env only after the process has
            # imported its parent's main module, which under the `motes` script imports numba;
            # numba then holds a thread count its environment contradicts, and its next compile
            # raises. Each run pins numba to one thread instead (one_run).
        )
    with cluster, Client(cluster) as client:
        yield OnDask(client)


# --- driving chains ------------------------------------------------------------------------------


def drive(
    pool: Pool, chains: list[Chain], progress: Progress | None = None, shared: Shared | None = None
) -> list[Any]:
    """Run every chain to its end on ``pool``; their return values, in the chains' order.

    A task several chains yield (a shared reference) is waited for once and handed to each. The
    tasks of ``shared`` (submitted for chains to pass on as arguments) count in the progress.
    """
    results: list[Any] = [None] * len(chains)
    waiting: dict[Hashable, list[int]] = {}
    seen: set[Hashable] = set()
    finished: set[Hashable] = set()
    completion = pool.completion()

    def watch(task: Any) -> list[int]:
        """The chains waiting for ``task``, which is watched from now on."""
        seen.add(task.key)
        if task.key not in waiting:
            waiting[task.key] = []
            completion.add(task)
        return waiting[task.key]

    def advance(index: int, value: Any) -> None:
        try:
            item = chains[index].send(value)
        except StopIteration as stop:
            results[index] = stop.value
            return
        watch(pool.submit(item) if isinstance(item, Call) else item).append(index)
        while shared is not None and shared.new:
            watch(shared.new.pop(0))

    for index in range(len(chains)):
        advance(index, None)
    for task in completion:
        value = pool.result(task)
        finished.add(task.key)
        if progress is not None:
            progress(len(finished), len(seen))
        for index in waiting.pop(task.key):
            advance(index, value)
    return results


class Shared:
    """Calls submitted once and yielded by many chains (references), by a key of the caller's."""

    def __init__(self, pool: Pool) -> None:
        self.pool = pool
        self.tasks: dict[Hashable, Any] = {}
        self.new: list[Any] = []
        """Submitted but not yet watched by :func:`drive`."""

    def task(self, key: Hashable, call: Call) -> Any:
        """The task of ``call``, submitted the first time ``key`` is asked for."""
        if key not in self.tasks:
            self.tasks[key] = self.pool.submit(call)
            self.new.append(self.tasks[key])
        return self.tasks[key]


# --- inside a task -------------------------------------------------------------------------------

_ONE_RUN = threading.Lock()


def on_worker() -> bool:
    """Whether this code runs inside a Dask worker's task."""
    if "distributed" not in sys.modules:  # no worker without it; and importing it costs 0.5 s
        return False
    try:
        from distributed import get_worker

        get_worker()
    except (ImportError, ValueError):
        return False
    return True


@contextmanager
def one_run() -> Iterator[bool]:
    """Hold this process's run lock (one timed run at a time) with numba on one thread when on a
    worker; yields whether it is on a worker."""
    with _ONE_RUN:
        worker = on_worker()
        if worker:
            import numba

            numba.set_num_threads(1)
        yield worker
