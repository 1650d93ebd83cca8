"""``motes check`` and the stability prediction behind it (motes.ecs.stability)."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from motes.cli.main import main
from motes.components import Anchor, Drag, Gravitating, Mass, Position
from motes.ecs import World
from motes.ecs.stability import estimate


def anchored(k: float, m: float, integrator: str = "semi-implicit-euler") -> World:
    world = World(gravity=(0, 0, 0), integrator=integrator)
    world.spawn(Position(1, 0, 0), Mass(m), Anchor((0, 0, 0), stiffness=k, rest_length=0.0))
    return world


def true_omega_max(world: World) -> float:
    """sqrt of the largest eigenvalue of M^-1/2 (-df/dx) M^-1/2, assembled by finite differences."""
    n = world.particle_count()
    movable = np.flatnonzero(world.view.columns.inverse_mass > 0)
    base = world.view.columns.state.copy()
    jacobian = np.zeros((3 * n, 3 * n))
    out_plus, out_minus = np.zeros((n, 3)), np.zeros((n, 3))
    h = 1e-6
    for column in range(3 * n):
        for sign, out in ((1, out_plus), (-1, out_minus)):
            probe = base.copy()
            probe.position.reshape(-1)[column] += sign * h
            world.view.evaluator(probe, out)
        jacobian[:, column] = (out_plus - out_minus).reshape(-1) / (2 * h)
    keep = np.concatenate([3 * movable + k for k in range(3)])
    keep.sort()
    scale = np.sqrt(np.repeat(world.view.columns.inverse_mass, 3))[keep]
    a = -scale[:, None] * jacobian[np.ix_(keep, keep)] * scale[None, :]
    return float(np.sqrt(max(np.linalg.eigvalsh(0.5 * (a + a.T)).max(), 0.0)))


@pytest.mark.parametrize(
    ("integrator", "limit"),
    [("semi-implicit-euler", 2.0), ("velocity-verlet", 2.0), ("rk4", 2 * math.sqrt(2))],
)
def test_single_anchored_spring_limit_is_within_2_percent(integrator, limit):
    k, m = 50.0, 2.0
    prediction = estimate(anchored(k, m, integrator).view, 0.01)
    assert prediction.dt_max == pytest.approx(limit / math.sqrt(k / m), rel=0.02)


def test_prediction_separates_stable_from_unstable_runs():
    k, m = 400.0, 1.0
    dt_max = estimate(anchored(k, m).view, 0.01).dt_max
    for factor, finite in ((0.98, True), (1.02, False)):
        world = anchored(k, m)
        try:
            world.run(3000, factor * dt_max)
            grew = np.abs(world.positions).max() > 1e3
        except FloatingPointError:  # motes.ecs.BlowUpError: the guard stopped it
            grew = True
        assert grew is not finite


def network(kind: str, rng: np.random.Generator) -> World:
    world = World(gravity=(0, 0, 0))
    if kind == "chain":
        ids = [
            world.spawn_particle((i, 0, 0), mass=math.inf if i in (0, 9) else 1.0)
            for i in range(10)
        ]
        for a, b in itertools.pairwise(ids):
            world.connect(a, b, stiffness=100.0, rest_length=1.0)
    elif kind == "cloth":
        g = 6
        ids = [
            world.spawn_particle(
                (j, i, 0), mass=math.inf if (i, j) in ((0, 0), (0, g - 1)) else 0.5
            )
            for i in range(g)
            for j in range(g)
        ]
        world.connect_grid(ids, g, 300.0, 1.0)
    else:
        ids = [
            world.spawn_particle(rng.normal(size=3), mass=rng.uniform(0.1, 5.0)) for _ in range(8)
        ]
        for _ in range(14):
            a, b = rng.choice(8, size=2, replace=False)
            world.connect(ids[a], ids[b], stiffness=rng.uniform(1, 1000))  # at rest length
        world.add_component(ids[0], Anchor((0, 0, 0), 50.0, 0.0))
    return world


@pytest.mark.parametrize("kind", ["chain", "cloth", "random-0", "random-1", "random-2", "random-3"])
def test_network_prediction_is_conservative_but_not_below_half(kind):
    rng = np.random.default_rng(int(kind[-1]) if kind[-1].isdigit() else 0)
    world = network(kind.split("-")[0], rng)
    world.step(0.0)
    true_dt_max = 2.0 / true_omega_max(world)
    predicted = estimate(world.view, 0.001).dt_max
    assert 0.5 * true_dt_max <= predicted <= true_dt_max * (1 + 1e-6)


def test_check_prints_a_line_and_json(capsys):
    assert main(["check", "cloth"]) == 0
    assert "predicted dt_max" in capsys.readouterr().out
    assert main(["check", "cloth", "--json", "--dt", "0.01"]) == 1
    data = json.loads(capsys.readouterr().out)
    assert {"integrator", "dt", "dt_max", "stable"} <= set(data)
    assert data["stable"] is False and data["dt"] == 0.01
    assert data["dt_max"] == pytest.approx(
        2 / 800, rel=1e-9
    )  # 2 / sqrt(8 k / m), k = 4000, m = 0.05


def test_check_warns_about_a_scene_that_starts_violated_naming_its_first_bond(capsys):
    # rope-bridge's ten side cables start at 2.0 m for a length of 1.9 m: one warning line on
    # stderr naming the first (by entity id) and its excess, and the excess in --json. The
    # cradle's rods start off by the file's rounding only (5e-8 of 1 m, below start.WARN).
    assert main(["check", "rope-bridge"]) == 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("warning: ")
    assert "cable entity 31 ('p-0' to 'p-2') starts 0.1 m longer than its length 1.9 m" in err[0]
    assert "(and 9 more)" in err[0]
    assert main(["check", "rope-bridge", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["start_violation_m"] == pytest.approx(0.1, rel=1e-9)
    assert main(["check", "cradle"]) == 0
    assert capsys.readouterr().err == ""


def test_check_of_explicit_euler_and_implicit_euler(capsys):
    assert main(["check", "hanging-spring", "--integrator", "explicit-euler"]) == 1
    assert "UNSTABLE" in capsys.readouterr().out
    assert main(["check", "cloth", "--integrator", "implicit-euler", "--dt", "0.1", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["dt_max"] is None  # no limit from any model


def test_run_warns_but_still_runs_when_dt_is_above_the_limit(tmp_path, capsys):
    status = main(["run", "hanging-spring", "--dt", "0.3", "--frames", "3", "--no-record"])
    err = capsys.readouterr().err
    assert status == 0
    assert err.startswith("warning: ") and "dt <= 0.242 s would be stable" in err


def test_explain_lists_only_the_active_models_with_their_cost(capsys):
    assert main(["run", "buoys", "--explain", "--no-record", "--frames", "5"]) == 0
    out = capsys.readouterr().out
    assert "buoyancy" in out and "semi-implicit-euler" in out and "whole step" in out
    assert "springs" not in out and "pairwise-gravity" not in out and "anchors" not in out
    assert " us " in out


def dragged(k1: float, mass: float, speed: float, integrator: str = "implicit-euler") -> World:
    """A particle with linear drag ``k1`` N s/m moving at ``speed`` m/s, no gravity."""
    world = World(gravity=(0, 0, 0), integrator=integrator)
    world.spawn_particle((0, 0, 0), (speed, 0, 0), mass, Drag(k1=k1))
    return world


def test_implicit_euler_is_limited_by_the_drag_it_treats_explicitly():
    # Implicit Euler takes drag from the step's start: v1 = v0 (1 - h k1 / m), which grows in size
    # once h k1 / m > 2. So the prediction is exactly 2 m / k1, and it separates decay from growth.
    k1, m = 4.0, 0.5
    prediction = estimate(dragged(k1, m, 1.0).view, 0.01)
    assert prediction.dt_max == pytest.approx(2 * m / k1, rel=1e-12)
    assert "drag" in prediction.limiting and "treated explicitly" in prediction.limiting
    for factor, grows in ((0.98, False), (1.02, True)):
        world = dragged(k1, m, 1.0)
        world.run(200, factor * prediction.dt_max)
        assert bool(abs(world.velocities[0, 0]) > 1.0) is grows


def test_implicit_euler_is_limited_by_softened_pairwise_gravity():
    world = World(gravity=(0, 0, 0), integrator="implicit-euler", gravitational_constant=1.0,
                  softening=0.1)  # fmt: skip
    for x in (0.0, 1.0):
        world.spawn(Position(x, 0, 0), Mass(1.0), Gravitating())
    prediction = estimate(world.view, 0.01)
    semi_implicit = World(gravity=(0, 0, 0), gravitational_constant=1.0, softening=0.1)
    for x in (0.0, 1.0):
        semi_implicit.spawn(Position(x, 0, 0), Mass(1.0), Gravitating())
    # Pairwise gravity is stepped by semi-implicit Euler inside implicit Euler: the same bound.
    assert prediction.dt_max == pytest.approx(estimate(semi_implicit.view, 0.01).dt_max, rel=1e-12)
    assert math.isfinite(prediction.dt_max) and "pairwise-gravity" in prediction.limiting


def test_check_reports_dopri5_as_adaptive_with_one_substeps_limit(capsys):
    assert main(["check", "cloth", "--integrator", "dopri5", "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["dt_max"] is None and data["adaptive"] is True and data["stable"] is True
    assert data["substep_dt_max"] == pytest.approx(0.99718900863 / data["omega_max"], rel=1e-9)
