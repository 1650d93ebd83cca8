"""The pool a sweep runs on (motes.study.pool) and the progress bar over its tasks."""

from __future__ import annotations

import io

import pytest

from motes.cli.taskbar import TaskBar
from motes.ecs.errors import MotesError
from motes.study.pool import Call, InProcess, Shared, drive, open_pool

CALLS: list[int] = []


def square(x: int) -> int:
    CALLS.append(x)
    return x * x


def add(x: int, y: int) -> int:
    return x + y


def halving(start: int):
    """A chain that decides each next call from the last result: square until above 100."""
    value = start
    seen = []
    while value <= 100:
        value = yield Call(square, (value,))
        seen.append(value)
    return seen


def test_chains_get_their_results_and_return_in_their_order():
    assert drive(InProcess(), [halving(2), halving(3), halving(200)]) == [
        [4, 16, 256], [9, 81, 6561], [],
    ]  # fmt: skip


def test_a_shared_task_runs_once_for_every_chain_that_waits_for_it_and_counts_in_progress():
    CALLS.clear()
    pool = InProcess()
    shared = Shared(pool)
    base = shared.task("base", Call(square, (7,)))

    def user(offset: int):
        total = yield Call(add, (base, offset))  # a task as an argument: its result is passed
        again = yield base  # a task yielded: waited for, not run again
        return total, again

    progress: list[tuple[int, int]] = []
    results = drive(pool, [user(1), user(2)], lambda done, total: progress.append((done, total)),
                    shared)  # fmt: skip
    assert results == [(50, 49), (51, 49)]
    assert CALLS == [7]
    assert progress[-1] == (3, 3)  # the shared task and the two additions


def test_one_worker_is_this_process_and_bad_options_are_refused():
    with open_pool(workers=1) as pool:
        assert isinstance(pool, InProcess)
    with pytest.raises(MotesError, match="give one or the other"), open_pool("tcp://x:1", 2):
        pass
    with pytest.raises(MotesError, match="--workers: must be >= 1"), open_pool(workers=0):
        pass


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_the_task_bar_draws_on_a_terminal_only():
    for stream, drawn in ((Terminal(), True), (io.StringIO(), False)):
        with TaskBar("study", stream) as bar:
            for done in range(1, 4):
                bar(done, 3)
        assert bool(stream.getvalue()) is drawn
