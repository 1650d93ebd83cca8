"""The thread governor of motes.ecs.parallel: it follows the clock, and the bits never depend on it."""

from __future__ import annotations

import numpy as np
import pytest

from motes.ecs.governor import ThreadGovernor
from motes.ecs.parallel import threads_pay

US = 1e-6


def drive(governor: ThreadGovernor, steps: int, cost_us) -> int:
    """Feed ``steps`` steps whose time is ``cost_us(threads, step)``; return those on threads."""
    on_threads = 0
    for step in range(steps):
        on_threads += governor.threads
        governor.observe(cost_us(governor.threads, step) * US)
    return on_threads


def test_keeps_two_threads_when_they_are_faster():
    governor = ThreadGovernor()
    on_threads = drive(governor, 10_000, lambda threads, _: 70.0 if threads else 110.0)
    assert on_threads > 0.97 * 10_000  # tries of one thread cost under 3 % of the steps
    assert governor.threads


def test_leaves_threads_that_a_busy_core_makes_ten_times_dearer():
    governor = ThreadGovernor()
    on_threads = drive(governor, 10_000, lambda threads, _: 1000.0 if threads else 110.0)
    assert on_threads < 0.01 * 10_000 and not governor.threads
    # The price of the tries, against one thread throughout:
    spent = on_threads * 1000.0 + (10_000 - on_threads) * 110.0
    assert spent < 1.05 * 10_000 * 110.0


def test_follows_a_core_that_gets_busy_and_free_again():
    governor = ThreadGovernor()

    def cost(threads: bool, step: int) -> float:
        busy = 3000 <= step < 6000
        return (1000.0 if busy else 70.0) if threads else 110.0

    drive(governor, 3000, cost)
    assert governor.threads
    drive_from = 3000
    for step in range(drive_from, drive_from + 2 * ThreadGovernor.WINDOW):
        governor.observe(cost(governor.threads, step) * US)
    assert not governor.threads  # left within two windows of the core getting busy
    for step in range(drive_from + 2 * ThreadGovernor.WINDOW, 6000):
        governor.observe(cost(governor.threads, step) * US)
    steps_back = 0
    while not governor.threads:
        governor.observe(cost(governor.threads, 6000 + steps_back) * US)
        steps_back += 1
    # back on two threads by the next try: at most PROBE_MOST windows later
    assert steps_back <= ThreadGovernor.PROBE_MOST * ThreadGovernor.WINDOW + ThreadGovernor.WINDOW


def test_one_hiccup_does_not_switch():
    governor = ThreadGovernor()
    drive(governor, 1000, lambda threads, _: 70.0 if threads else 110.0)
    assert governor.threads
    drive(governor, ThreadGovernor.WINDOW, lambda threads, step: 5000.0 if step == 3 else 70.0)
    assert governor.threads


def test_pinned_governor_never_switches():
    governor = ThreadGovernor()
    governor.pin(False)
    assert drive(governor, 1000, lambda threads, _: 1.0 if threads else 1000.0) == 0


@pytest.mark.skipif(not threads_pay(), reason="two threads do not pay on this machine")
@pytest.mark.parametrize("integrator", ["semi-implicit-euler", "velocity-verlet"])
def test_switching_ways_every_step_changes_no_bit(integrator, big_cloth):
    runs = []
    for way in ("threads", "one thread", "flip"):
        world = big_cloth(integrator=integrator)
        world.run(1, 1 / 600)
        governor = world.view.evaluator.governor
        if way == "flip":
            governor.observe = lambda seconds, g=governor: setattr(g, "threads", not g.threads)
        else:
            governor.pin(way == "threads")
        world.run(40, 1 / 600)
        runs.append(world.positions.copy())
    assert np.array_equal(runs[0], runs[1]) and np.array_equal(runs[0], runs[2])


def test_ways_within_the_margin_never_switch_after_the_first_tries():
    governor = ThreadGovernor()
    drive(governor, 100, lambda threads, _: 100.0 if threads else 97.0)  # 3 % cheaper
    assert governor.threads
    switches, last = 0, True
    for _ in range(20_000):
        governor.observe((100.0 if governor.threads else 97.0) * US)
        if governor._probing is False and governor.threads != last:
            switches += 1
            last = governor.threads
    # Tries of the other way come and go (often: it is close), but none of them is kept.
    assert switches == 0 and governor.threads


def test_a_long_busy_period_is_left_and_threads_return_within_the_cap():
    governor = ThreadGovernor()
    window, cap = ThreadGovernor.WINDOW, ThreadGovernor.PROBE_MOST
    busy_steps = 3 * cap * window  # long enough for the tries to back off to the cap

    def cost(threads: bool, step: int) -> float:
        return (1000.0 if step < busy_steps else 70.0) if threads else 110.0

    on_threads = drive(governor, busy_steps, cost)
    assert not governor.threads and on_threads < 0.001 * busy_steps
    step = busy_steps
    while not governor.threads:
        governor.observe(cost(governor.threads, step) * US)
        step += 1
    assert step - busy_steps <= (cap + 1) * window


def test_a_hopeless_try_is_given_up_after_its_second_step():
    governor = ThreadGovernor()
    drive(governor, 200, lambda threads, _: 1000.0 if threads else 100.0)  # settled on one
    assert not governor.threads
    tries = []
    for step in range(20_000):
        if governor.threads:
            tries.append(step)
        governor.observe((1000.0 if governor.threads else 100.0) * US)
    runs, start = [], None
    for a, b in zip(tries, [*tries[1:], None], strict=True):
        start = a if start is None else start
        if b != a + 1:
            runs.append(a - start + 1)
            start = None
    assert runs and max(runs) == 2  # the first step is forgiven, the second ends the try


@pytest.mark.skipif(not threads_pay(), reason="two threads do not pay on this machine")
def test_world_step_times_every_step_and_keeps_its_governor_across_rebuilds(big_cloth):
    world = big_cloth()
    world.run(1, 1 / 600)
    governor = world.view.evaluator.governor
    seen = []
    governor.observe = seen.append
    world.run(10, 1 / 600)
    assert len(seen) == 10 and all(s > 0.0 for s in seen)
    world.gravity = (0.0, 0.0, -1.0)  # a model setting: the model is rebuilt
    world.run(1, 1 / 600)
    assert world.view.evaluator.governor is governor and len(seen) == 11
