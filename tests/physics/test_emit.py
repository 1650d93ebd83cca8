"""Lifetimes, emitters and payloads: counts, ages and bursts against their definitions, and every
bad field of an ``[[emitters]]`` table rejected in one line."""

from __future__ import annotations

import math
import textwrap

import numpy as np
import pytest

from motes.components import Emitter, Lifetime, Payload, Spark
from motes.ecs import World
from motes.ecs.errors import SceneError
from motes.scene import parse_scene

DT = 1 / 60


def test_an_emitter_spawns_floor_rate_t_particles_by_time_t():
    world = World(gravity=(0, 0, 0))
    world.spawn(Emitter((0, 0, 0), rate=137.0, speed=(1, 2), spread=0.5, lifetime=100.0, mass=1.0))
    for _ in range(180):
        world.step(DT)
        # the count telescopes: floor(rate t) in all, within one of rate t
        assert world.particle_count() == math.floor(137.0 * world.time)
    assert abs(world.particle_count() - 137.0 * world.time) < 1.0


def test_no_particle_outlives_its_lifetime_and_each_dies_at_its_first_chance():
    world = World()
    world.spawn(Emitter((0, 0, 0), rate=300.0, speed=5.0, spread=0.2, lifetime=0.5, mass=0.1))
    ages_seen = []
    for _ in range(120):
        world.step(DT)
        ages = world.time - world.view.born[world.view.live_rows()]
        ages_seen.append(ages.max(initial=0.0))
        assert np.all(ages < 0.5)  # despawned at the end of the step its age reached 0.5 s
    # ... and not earlier: the oldest live particle is within one step of its lifetime.
    assert max(ages_seen[60:]) > 0.5 - DT - 1e-12


def test_lifetimes_in_code_count_from_the_end_of_the_spawning_step():
    world = World(gravity=(0, 0, 0))
    world.step(DT)
    world.spawn_particles(np.zeros((3, 3)), lifetimes=[DT * 0.5, DT * 1.0, DT * 2.5])
    counts = []
    for _ in range(4):
        world.step(DT)
        counts.append(world.particle_count())
    assert counts == [1, 1, 0, 0]  # ages DT, 2 DT, 3 DT at the ends of the steps


def test_directions_lie_in_the_cone_and_speeds_in_their_range():
    world = World(gravity=(0, 0, 0))
    axis = np.array([1.0, 2.0, 0.5])
    world.spawn(Emitter((0, 0, 0), rate=6000.0, speed=(3.0, 4.0), spread=0.3, lifetime=1.0,
                        mass=1.0, direction=axis))  # fmt: skip
    world.step(1e-9)  # nothing yet: floor(6000 * 1e-9) = 0
    world.step(0.1)
    v = world.velocities
    speed = np.linalg.norm(v, axis=1)
    cosine = v @ (axis / np.linalg.norm(axis)) / speed
    assert v.shape[0] == 600
    assert speed.min() >= 3.0 and speed.max() <= 4.0 and speed.max() - speed.min() > 0.9
    assert cosine.min() >= math.cos(0.3) - 1e-12 and cosine.min() < math.cos(0.29)
    # uniform on the cap: cos(theta) is uniform in [cos 0.3, 1], so its mean is their midpoint
    assert abs(cosine.mean() - (1 + math.cos(0.3)) / 2) < 4 * (1 - math.cos(0.3)) / math.sqrt(
        12 * 600
    )


def test_a_payload_bursts_each_expiring_spark_into_count_children_where_it_was():
    world = World(gravity=(0, 0, 0))
    payload = Payload(count=12, speed=(1.0, 1.0), lifetime=10.0, mass=0.01)
    emitter = world.spawn(Emitter((0, 0, 0), rate=30.0, speed=2.0, spread=0.0, lifetime=0.2,
                                  mass=1.0, payload=payload))  # fmt: skip
    for _ in range(60):
        world.step(DT)
    sparks = world.view.table(Spark)
    generation = sparks.field("generation")
    born = world.view.born[sparks.rows]
    expired = int(np.count_nonzero(generation == 1)) // 12
    assert expired * 12 == int(np.count_nonzero(generation == 1)) > 0
    assert np.all(sparks.field("emitter") == emitter)
    # every spark older than its lifetime has burst, none younger has
    sparks_left = int(np.count_nonzero(generation == 0))
    assert expired + sparks_left == math.floor(30.0 * world.time)
    children = sparks.rows[generation == 1]
    # children leave at the parent's velocity (2 m/s along +z) plus 1 m/s in any direction
    relative = world.view.columns.state.velocity[children] - np.array([0.0, 0.0, 2.0])
    ages = world.time - born[generation == 1]
    assert np.allclose(np.linalg.norm(relative, axis=1), 1.0, atol=1e-12)
    assert ages.max() < 10.0 and world.view.table(Lifetime).count == sparks.count


def test_the_same_seed_gives_the_same_sparks_and_another_seed_others():
    def fountain(seed: int) -> np.ndarray:
        world = World()
        world.spawn(Emitter((0, 0, 0), 600.0, (8, 12), 0.3, 2.0, 0.01, seed=seed))
        world.run(30, DT)
        return world.positions

    assert np.array_equal(fountain(1), fountain(1))
    assert not np.array_equal(fountain(1), fountain(2))


EMITTER = """\
[world]
dt = 0.01
frames = 10

[[emitters]]
name = "jet"
position = [0.0, 0.0, 0.0]
rate = 10.0
speed = [1.0, 2.0]
spread = 0.3
lifetime = 1.0
mass = 0.1
{extra}
"""

BAD_EMITTERS = {
    "negative rate": ("rate = 10.0", "rate = -1.0", "emitters[0] (jet): rate: must be >= 0"),
    "spread above pi": ("spread = 0.3", "spread = 3.2", "spread: must be in [0, pi], got 3.2"),
    "lifetime zero": ("lifetime = 1.0", "lifetime = 0.0", "lifetime: must be > 0, got 0.0"),
    "mass negative": ("mass = 0.1", "mass = -0.1", "mass: must be > 0, got -0.1"),
    "speed min above max": (
        "speed = [1.0, 2.0]",
        "speed = [3.0, 2.0]",
        "speed: must be finite with 0 <= min <= max",
    ),
    "speed not numbers": (
        "speed = [1.0, 2.0]",
        'speed = "fast"',
        "speed: must be [min, max] in m/s",
    ),
    "zero direction": (
        "{extra}",
        "direction = [0.0, 0.0, 0.0]",
        "direction: must be non-zero, got [0.0, 0.0, 0.0]",
    ),
    "unknown key": ("{extra}", "colour = 3", "emitters[0] (jet): colour: unknown key"),
    "float seed": ("{extra}", "seed = 1.5", "seed: must be an integer, got 1.5"),
    "bad payload count": (
        "{extra}",
        "payload = { count = 0, speed = 1.0, lifetime = 1.0, mass = 0.1 }",
        "payload: count: must be >= 1, got 0",
    ),
    "payload unknown key": (
        "{extra}",
        "payload = { count = 2, speed = 1.0, lifetime = 1.0, mass = 0.1, fuse = 2 }",
        "payload: fuse: unknown key",
    ),
    "negative drag": ("{extra}", "drag = { k1 = -1.0 }", "drag: k1: must be >= 0, got -1.0"),
    "missing name": ('name = "jet"', "", "emitters[0]: name: missing"),
}


@pytest.mark.parametrize("case", BAD_EMITTERS, ids=list(BAD_EMITTERS))
def test_every_bad_emitter_field_is_one_line_naming_it(case):
    old, new, expected = BAD_EMITTERS[case]
    text = EMITTER.replace(old, new).replace("{extra}", "")
    with pytest.raises(SceneError) as caught:
        parse_scene(text, "fountain.toml")
    message = str(caught.value)
    assert "\n" not in message and message.startswith("fountain.toml: ")
    assert expected in message


def test_an_emitter_name_must_not_repeat_a_particle_s():
    text = (
        EMITTER.replace("{extra}", "")
        + '\n[[particles]]\nname = "jet"\nposition = [0.0, 0.0, 0.0]\nmass = 1.0\n'
    )
    with pytest.raises(
        SceneError, match=r"emitters\[0\] \(jet\): name: duplicate of particles\[0\]"
    ):
        parse_scene(textwrap.dedent(text), "s.toml")


@pytest.mark.parametrize(
    "command", [["study", "fountain"], ["tune", "fireworks", "--tolerance", "1e-3"]]
)
def test_study_and_tune_refuse_a_scene_with_emitters(command, capsys):
    from motes.cli.main import main

    assert main(command) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "[[emitters]]" in err and "cannot be studied or tuned" in err
