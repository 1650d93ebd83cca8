"""The compiled update loops and row halves against plain numpy, bit for bit.

The loops run over flat components with an and-reduced state check (see
motes.systems.integrators.kernels); these tests pin down that this is only a speed change: the same
values as the textbook row-by-row update, and the same first bad (row, kind) as a row-by-row
scan, wherever the bad value sits.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motes.components import Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.parallel import PARALLEL_MIN_PARTICLES, copy_parallel, threads_pay, zero_parallel
from motes.systems.forces.hooke import accumulate_springs, gather_spring_terms, spring_terms
from motes.systems.integrators import kernels
from motes.systems.integrators.kernels import STATE_LIMIT

DT = 1.0 / 600.0
ROOT = Path(__file__).resolve().parents[2]


def random_state(count: int, seed: int):
    rng = np.random.default_rng(seed)
    mass = rng.uniform(0.1, 10.0, count)
    mass[::7] = np.inf
    inverse = np.where(np.isinf(mass), 0.0, 1.0 / np.where(np.isinf(mass), 1.0, mass))
    inverse_xyz = np.repeat(inverse, 3).reshape(count, 3)
    p, v, f = (rng.normal(0.0, 10.0, (count, 3)) for _ in range(3))
    return p, v, f, inverse, inverse_xyz


def first_bad_reference(p: np.ndarray, v: np.ndarray) -> tuple[int, int]:
    """The first row with a bad value; its position is reported before its velocity."""
    bad_p = ~(np.abs(p) <= STATE_LIMIT).all(axis=1)
    bad_v = ~(np.abs(v) <= STATE_LIMIT).all(axis=1)
    rows = np.flatnonzero(bad_p | bad_v)
    if rows.size == 0:
        return -1, -1
    return int(rows[0]), 0 if bad_p[rows[0]] else 1


def kick_drift_reference(p, v, f, inverse, dt):
    v_new = v + (inverse[:, None] * dt) * f
    return p + v_new * dt, v_new


def drift_kick_reference(p, v, f, inverse, dt):
    return p + v * dt, v + (inverse[:, None] * dt) * f


def semi_implicit(kernel):
    return lambda p, v, w, f, dt, limit: kernel(p, v, w, f, dt, dt, limit)


UPDATES = {
    "kick_drift": (semi_implicit(kernels.kick_drift), kick_drift_reference),
    "kick_drift_parallel": (semi_implicit(kernels.kick_drift_parallel), kick_drift_reference),
    "drift_kick": (kernels.drift_kick, drift_kick_reference),
    "drift_kick_parallel": (kernels.drift_kick_parallel, drift_kick_reference),
}
KICK_CHECKED = [kernels.kick_checked, kernels.kick_checked_parallel]


@pytest.mark.parametrize("name", UPDATES)
@pytest.mark.parametrize("count", [1, 2, 101, 2 * PARALLEL_MIN_PARTICLES + 1])
def test_update_matches_numpy_bit_for_bit(name, count):
    kernel, reference = UPDATES[name]
    p, v, f, inverse, inverse_xyz = random_state(count, seed=count)
    want_p, want_v = reference(p, v, f, inverse, DT)
    assert kernel(p, v, inverse_xyz, f, DT, STATE_LIMIT) == (-1, -1)
    assert np.array_equal(p, want_p) and np.array_equal(v, want_v)


@pytest.mark.parametrize("kick_drift", [kernels.kick_drift, kernels.kick_drift_parallel])
@pytest.mark.parametrize("kick_checked", KICK_CHECKED)
def test_kick_checked_and_verlet_half_step_match_numpy_bit_for_bit(kick_drift, kick_checked):
    p, v, f, inverse, inverse_xyz = random_state(2 * PARALLEL_MIN_PARTICLES + 1, seed=5)
    want_v = v + (inverse[:, None] * (0.5 * DT)) * f  # kick by dt / 2, drift by dt
    want_p = p + want_v * DT
    assert kick_drift(p, v, inverse_xyz, f, 0.5 * DT, DT, STATE_LIMIT) == (-1, -1)
    assert np.array_equal(v, want_v) and np.array_equal(p, want_p)
    want_v = v + (inverse[:, None] * DT) * f
    assert kick_checked(v, inverse_xyz, f, DT, p, STATE_LIMIT) == (-1, -1)
    assert np.array_equal(v, want_v) and np.array_equal(p, want_p)


BAD = [np.nan, np.inf, -np.inf, 1e39]


@pytest.mark.parametrize("name", UPDATES)
@pytest.mark.parametrize("seed", range(12))
def test_update_reports_the_first_bad_row_like_a_row_scan(name, seed):
    kernel, reference = UPDATES[name]
    rng = np.random.default_rng(seed)
    count = 2 * PARALLEL_MIN_PARTICLES + 3 if name.endswith("halves") else 500
    # in the halves, the bad values land in either half or both
    p, v, f, _, inverse_xyz = random_state(count, seed=100 + seed)
    inverse_xyz[:] = 1.0  # every row movable, so a bad force reaches v and p
    for _ in range(int(rng.integers(1, 4))):
        array = (p, v, f)[int(rng.integers(3))]
        array[int(rng.integers(count)), int(rng.integers(3))] = BAD[int(rng.integers(len(BAD)))]
    with np.errstate(invalid="ignore", over="ignore"):
        want_p, want_v = reference(p, v, f, np.ones(count), DT)
    assert kernel(p, v, inverse_xyz, f, DT, STATE_LIMIT) == first_bad_reference(want_p, want_v)


@pytest.mark.parametrize("kick_checked", KICK_CHECKED)
@pytest.mark.parametrize("where", ["position", "velocity", "force"])
def test_kick_checked_reports_the_first_bad_row_like_a_row_scan(kick_checked, where):
    p, v, f, _, inverse_xyz = random_state(2 * PARALLEL_MIN_PARTICLES + 1, seed=8)
    inverse_xyz[:] = 1.0
    {"position": p, "velocity": v, "force": f}[where][PARALLEL_MIN_PARTICLES + 123, 2] = np.inf
    p[PARALLEL_MIN_PARTICLES + 200, 0] = np.nan  # a later bad row must not win
    with np.errstate(invalid="ignore"):
        want_v = v + (inverse_xyz * DT) * f
    assert kick_checked(v, inverse_xyz, f, DT, p, STATE_LIMIT) == first_bad_reference(p, want_v)


HALF = PARALLEL_MIN_PARTICLES  # the cut of a 2 * HALF + 1 row state


@pytest.mark.parametrize("name", UPDATES)
def test_first_half_wins_and_position_before_velocity_within_a_row(name):
    kernel, _ = UPDATES[name]
    p, v, f, _, inverse_xyz = random_state(2 * HALF + 1, seed=12)
    p[HALF + 5, 0] = np.nan  # second half
    v[HALF - 3, 0], p[HALF - 3, 2] = np.inf, 1e39  # first half: bad v at x, bad p at z
    assert kernel(p, v, inverse_xyz, f, DT, STATE_LIMIT) == (HALF - 3, 0)


@pytest.mark.parametrize("kick_checked", KICK_CHECKED)
def test_kick_checked_first_half_wins_and_position_before_velocity(kick_checked):
    p, v, f, _, inverse_xyz = random_state(2 * HALF + 1, seed=13)
    inverse_xyz[:] = 1.0
    f[HALF + 7, 1] = np.inf  # second half, through the kick
    v[10, 0], p[10, 1] = np.nan, -np.inf  # first half: bad v at x, bad p at y
    assert kick_checked(v, inverse_xyz, f, DT, p, STATE_LIMIT) == (10, 0)
    p[10, 1] = 0.0
    assert kick_checked(v, inverse_xyz, f, DT, p, STATE_LIMIT) == (10, 1)


def test_halves_copy_and_zero():
    rng = np.random.default_rng(9)
    for count in (0, 1, 2, 7, 1001):
        source, target = rng.normal(size=(count, 3)), np.full((count, 3), 5.0)
        copy_parallel(source, target)
        assert np.array_equal(target, source)
        zero_parallel(target)
        assert np.array_equal(target, np.zeros((count, 3)))


def free_world(count: int) -> World:
    world = World(gravity=(0.0, 0.0, -9.807))
    for _ in range(count):
        world.spawn(Position(0.0, 0.0, 0.0), Velocity(0.0, 0.0, 0.0), Mass(1.0))
    world.schedule  # noqa: B018  (builds the model)
    return world


def test_rows_split_from_the_threshold_or_when_springs_split():
    assert not free_world(100).view.evaluator.splits_rows
    assert free_world(PARALLEL_MIN_PARTICLES).view.evaluator.splits_rows == threads_pay()
    cloth = World(gravity=(0.0, 0.0, -9.807))
    ids = [cloth.spawn(Position(i, 0, 0), Velocity(0, 0, 0), Mass(1.0)) for i in range(4500)]
    cloth.connect_grid(ids, columns=90, stiffness=10.0, rest_length=1.0)  # 8,910 springs
    cloth.schedule  # noqa: B018
    springs = cloth.view.force_models()[0]
    assert springs.splits_rows  # the order is the scene's, whatever the machine
    assert cloth.view.evaluator.splits_rows == threads_pay()  # the threads are the machine's


def test_two_pass_spring_sum_matches_the_serial_loop_bit_for_bit_with_holes():
    """Despawns leave holes and tombstones, spawns reuse rows out of id order: each row still
    gathers its springs' terms in id order, as the serial loop adds them."""
    world = World(gravity=(0.0, 0.0, 0.0))
    ids = world.spawn_particles(np.random.default_rng(3).normal(0.0, 1.0, (900, 3)))
    world.connect_grid(ids, columns=30, stiffness=10.0, rest_length=0.5)
    world.despawn_many(ids[::7])
    world.connect_many(ids[1:300:7], ids[2:301:7], 5.0)  # new springs, ids above the others
    fresh = world.spawn_particles(np.zeros((50, 3)))  # into the holes, out of id order
    world.connect_many(fresh, np.setdiff1d(ids[3:80], ids[::7])[:50], 7.0, rest_lengths=0.1)
    links = world.view.springs
    columns = world.view.columns
    p = columns.state.position + np.random.default_rng(4).normal(
        0.0, 0.05, columns.state.position.shape
    )
    springs = (links.a, links.b, links.field("stiffness"), links.field("rest_length"),
               links.field("bungee"), links.alive)  # fmt: skip
    serial, gathered = np.ones_like(p), np.ones_like(p)
    accumulate_springs(p, springs, serial)
    terms, pulls = np.zeros((links.count, 3)), np.zeros(links.count, dtype=np.bool_)
    spring_terms(p, springs, terms, pulls)
    gather_spring_terms(links.head[: p.shape[0]], links.next, terms, pulls, gathered)
    assert np.array_equal(serial, gathered) and not np.array_equal(serial, np.ones_like(p))


WORKQUEUE_RUN = """
import numpy as np
from motes.ecs.parallel import threads_pay
from motes.scene.cloth import Cloth
world = Cloth(70, pins="top").world()
world.run(30, 1 / 600)
print(threads_pay(), world.view.evaluator.splits_rows)
np.save({path!r}, world.positions)
"""


def test_without_a_fast_threading_layer_the_halves_run_in_turn_with_the_same_bits(
    tmp_path, big_cloth
):
    """numba falls back to its slow workqueue layer where no OpenMP or TBB runtime is installed;
    motes then runs the halves on one thread, and the results do not change."""
    path = tmp_path / "positions.npy"
    env = {**os.environ, "NUMBA_THREADING_LAYER": "workqueue"}
    done = subprocess.run(
        [sys.executable, "-c", WORKQUEUE_RUN.format(path=str(path))],
        env=env, capture_output=True, text=True, timeout=300, cwd=ROOT,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["False", "False"]
    here = big_cloth()
    here.run(30, 1 / 600)
    assert np.array_equal(np.load(path), here.positions)


def test_mass_edit_updates_the_per_component_inverse_mass():
    world = World(gravity=(0.0, 0.0, -9.807))
    a = world.spawn(Position(0, 0, 0), Velocity(0, 0, 0), Mass(2.0))
    world.spawn(Position(1, 0, 0), Velocity(0, 0, 0), Mass(np.inf))
    world.step(DT)
    world.component(a, Mass).kg = 4.0
    world.step(DT)
    columns = world.view.columns
    assert np.array_equal(columns.inverse_mass_xyz, np.repeat([0.25, 0.0], 3).reshape(2, 3))


def test_runge_kutta_increment_matches_numpy_and_reports_the_first_bad_row():
    p, v, dp, _, _ = random_state(400, seed=11)
    dv = -v.copy()
    want_p, want_v = p + dp, v + dv
    assert kernels.apply_increment(p, v, dp, dv, STATE_LIMIT) == (-1, -1)
    assert np.array_equal(p, want_p) and np.array_equal(v, want_v)
    dv[200, 1], dp[300, 0] = np.inf, np.nan
    with np.errstate(invalid="ignore"):
        want_p, want_v = p + dp, v + dv
    assert kernels.apply_increment(p, v, dp, dv, STATE_LIMIT) == first_bad_reference(want_p, want_v)


@pytest.mark.parametrize("name", UPDATES)
def test_update_rejects_a_per_row_inverse_mass(name):
    """(N,) instead of (N, 3) must raise, not read past the array."""
    kernel, _ = UPDATES[name]
    p, v, f, inverse, _ = random_state(5, seed=14)
    with pytest.raises(ValueError, match="size"):
        kernel(p, v, inverse, f, DT, STATE_LIMIT)
