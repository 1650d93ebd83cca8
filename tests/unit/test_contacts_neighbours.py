"""The candidate list kept between steps gives the grid search's bits: the same pairs in the same
order every step, so the state is the same whether a step builds, reuses or searches afresh."""

from __future__ import annotations

import numpy as np
import pytest

from motes.components import ContactSettings, Velocity
from motes.ecs import World
from motes.ecs.schedule import Stage
from motes.scene.pile import box_world
from motes.systems.constraints import grid, solver
from motes.systems.constraints.solver import Scratch, VerletList

DT = 1 / 240


def pile() -> World:
    """288 spheres settling in a box with friction and restitution, two sweeps."""
    contacts = ContactSettings(restitution=0.1, friction=0.3, iterations=2)
    world = box_world(6, 8, friction=0.4, restitution=0.2, contacts=contacts)
    world.step(DT)
    return world


def modes(monkeypatch) -> list[int]:
    """Record how each step found its pairs."""
    seen: list[int] = []
    real = solver._mode

    def spy(*args):
        mode = real(*args)
        seen.append(mode)
        return mode

    monkeypatch.setattr(solver, "_mode", spy)
    return seen


def run(world: World, steps: int, kick=None) -> list[np.ndarray]:
    states = []
    for k in range(steps):
        if kick is not None:
            kick(world, k)
        world.step(DT)
        last = world.schedule.stage(Stage.CONSTRAIN)[0].last  # the counts, which see doubles
        counts = np.array([*last[:5], last.max_penetration])
        states.append(np.concatenate([world.positions.ravel(), world.velocities.ravel(), counts]))
    return states


def searched(monkeypatch, make, steps, kick=None) -> list[np.ndarray]:
    """The same run with the grid searched afresh every step (no list kept)."""
    with monkeypatch.context() as patch:
        patch.setattr(solver, "_mode", lambda *args: grid.SEARCH)
        return run(make(), steps, kick)


def same(a: list[np.ndarray], b: list[np.ndarray]) -> None:
    for step, (x, y) in enumerate(zip(a, b, strict=True)):
        assert np.array_equal(x, y), f"step {step} differs"


def test_a_kept_list_steps_like_a_fresh_search_every_step(monkeypatch):
    expected = searched(monkeypatch, pile, 120)
    seen = modes(monkeypatch)
    same(run(pile(), 120), expected)
    assert seen.count(grid.REUSE) >= 20, "the test must reuse the list"
    assert seen.count(grid.BUILD) >= 2


def test_a_fast_particle_through_the_pile_changes_nothing(monkeypatch):
    # One sphere shot down through the pile at 20 m/s moves 8 cm (most of a cell, 16 skins) a
    # step: it is changed at every step, and its pairs come from the search around it.
    def kick(world: World, k: int) -> None:
        if k == 30:
            world.component(int(world.entity_ids[200]), Velocity).value = (0.3, -0.2, -20.0)

    expected = searched(monkeypatch, pile, 60, kick)
    seen = modes(monkeypatch)
    same(run(pile(), 60, kick), expected)
    assert seen[31:].count(grid.REUSE) >= 5


def test_two_threads_and_one_reuse_alike(monkeypatch):
    monkeypatch.setattr(VerletList, "REBUILD", 0.2)  # reuse longer: more changed particles
    monkeypatch.setattr("motes.systems.constraints.system.PARALLEL_MIN_SPHERES", 0)
    monkeypatch.setattr("motes.systems.constraints.system.threads_pay", lambda: True)
    runs = []
    for threads in (False, True):
        world = pile()
        governor = world.schedule.stage(Stage.CONSTRAIN)[0].governor
        assert governor is not None
        governor.pin(threads)
        runs.append(run(world, 60))
    same(runs[0], runs[1])
    same(runs[0], searched(monkeypatch, pile, 60))


@pytest.mark.parametrize("rebuild", [0.0, 0.02, 1.0])
def test_any_rebuild_policy_gives_the_same_bits(monkeypatch, rebuild):
    # Whether a step builds or reuses depends on the history, the list's content does not.
    monkeypatch.setattr(VerletList, "REBUILD", rebuild)
    expected = searched(monkeypatch, pile, 60)
    same(run(pile(), 60), expected)


def solve_steps(x, v, radius, inverse_mass, scratch_for, steps=12):
    """Free flight plus the solver on plain arrays, a Scratch per step from ``scratch_for``."""
    order = np.arange(x.shape[0], dtype=np.int64)
    planes = solver.Planes(np.array([[0.0, 0.0, 1.0]]), np.zeros(1), np.zeros(1), np.full(1, 0.5))
    out = []
    for k in range(steps):
        x0, v0 = x.copy(), v.copy()
        v = v + DT * np.array([0.0, 0.0, -9.807])
        x = x + DT * v
        r = radius(k)
        solver.solve(
            x0, v0, x, v, inverse_mass, r, order, planes, solver.no_bonds(), (0.2, 0.3, 0.0, 1),
            DT, scratch_for(k),
        )  # fmt: skip
        out.append(np.concatenate([x, v]))
    return out


def test_a_radius_edit_or_an_escaping_particle_rebuilds():
    # Same rows between calls, but a radius changes (step 5) and a particle leaves the pile's
    # box upwards (the layout changes): one Scratch gives the bits of a new Scratch each step.
    rng = np.random.default_rng(3)
    x = np.column_stack([rng.uniform(-0.3, 0.3, (400, 2)), rng.uniform(0.05, 0.6, 400)])
    v = rng.normal(0.0, 0.3, x.shape)
    v[7] = (0.0, 0.0, 40.0)
    inverse_mass = np.ones(400)
    inverse_mass[:5] = 0.0  # immovable spheres among them

    def radius(k):
        r = np.full(400, 0.04)
        if k >= 5:
            r[11] = 0.05
        return r

    kept = Scratch()
    reused = solve_steps(x, v, radius, inverse_mass, lambda k: kept)
    fresh = solve_steps(x, v, radius, inverse_mass, lambda k: Scratch())
    same(reused, fresh)


def test_a_particle_faster_than_the_skin_inside_its_cell_is_searched_afresh():
    # B rushes at A along the diagonal of the cell they share: 55 mm in one step, far more than
    # the skin (8 mm), without changing cell. The pair was not kept at the build (13.5 cm apart,
    # beyond the margin and the skin); it must come from the search around B.
    cell = solver.MARGIN * 0.08  # r = 0.04 m
    pair = np.array([[0.005, 0.005, 0.005], [0.083, 0.083, 0.083]]) + np.array([0.0, 0.0, 4 * cell])
    # Others at rest 9.7 cm apart (beyond margin and skin), filling the box so that the grid
    # is dense (no wrapped axes, where nothing is kept), none near the pair.
    rest = np.stack(np.meshgrid(*[np.arange(12) * 0.097] * 3, indexing="ij"), -1).reshape(-1, 3)
    rest = rest[np.min(np.linalg.norm(rest[:, None] - pair[None], axis=2), axis=1) > 0.2]
    x = np.concatenate([rest, pair])
    n = x.shape[0]
    rush = -0.055 / 3**0.5 / DT  # per axis: the diagonal closes 13.5 -> 8 cm in a step
    order = np.arange(n, dtype=np.int64)
    radius = np.full(n, 0.04)
    kept = Scratch()
    found = []
    for scratch_for in (lambda: kept, Scratch):
        xs, vs = x.copy(), np.zeros((n, 3))
        states = []
        for k in range(2):
            vs[-1] = rush if k == 1 else 0.0  # at rest for the build, then the rush
            x0, v0 = xs.copy(), vs.copy()
            xs = xs + DT * vs
            last = solver.solve(
                x0, v0, xs, vs, np.ones(n), radius, order, solver.no_planes(), solver.no_bonds(),
                (0.0, 0.0, 0.0, 1), DT, scratch_for(),
            )  # fmt: skip
            states.append(np.concatenate([xs, vs]))
        found.append((states, last.pair_candidates))
    assert np.floor(x[-1] / cell).tolist() == np.floor(x[-2] / cell).tolist()
    assert kept.kept.valid and found[0][1] == found[1][1] == 1
    same(found[0][0], found[1][0])
