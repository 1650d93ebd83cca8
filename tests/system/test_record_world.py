"""Worlds composed in code: world.to_scene / World.from_scene exact, world.record replayable."""

from __future__ import annotations

import math
import tomllib

import numpy as np
import pytest

from motes.cli.main import main
from motes.components import (
    Anchor,
    Buoyancy,
    ContactSettings,
    Emitter,
    Lifetime,
    Mass,
    Name,
    Plane,
    Position,
    Velocity,
)
from motes.ecs import Stage, World
from motes.ecs.errors import SceneError
from motes.replay.reader import read_recording
from motes.scene.build import build_world
from motes.scene.builtin import list_scenes, scene_path
from motes.scene.schema import load_scene
from motes.scene.write import InexpressibleError

DT = 1 / 600


def readme_world() -> World:
    """The README's world: a post, a bob on a spring and an anchor, a buoy (ids interleaved:
    the spring is entity 3, the buoy 4)."""
    world = World(gravity=(0.0, 0.0, -9.807), integrator="semi-implicit-euler")
    post = world.spawn(Position(0.0, 0.0, 2.0), Mass(math.inf))
    bob = world.spawn(Position(0.0, 0.0, 1.0), Velocity(0.5, 0.0, 0.0), Mass(1.0))
    world.connect(post, bob, stiffness=50.0, rest_length=0.8)
    buoy = world.spawn_particle((2.0, 0.0, 0.5), mass=0.3)
    world.add_component(buoy, Buoyancy(volume=1e-3, max_depth=0.05))
    world.add_component(bob, Anchor((1.0, 0.0, 2.0), stiffness=5.0, rest_length=0.5))
    return world


def same_bits(a: World, b: World) -> bool:
    return (
        np.array_equal(a.entity_ids, b.entity_ids)
        and a.positions.tobytes() == b.positions.tobytes()
        and a.velocities.tobytes() == b.velocities.tobytes()
    )


def test_to_scene_reads_back_to_a_world_that_steps_bit_for_bit():
    world = readme_world()
    copy = World.from_scene_text(world.to_scene(dt=DT))
    assert same_bits(world, copy)
    world.run(600, DT)
    copy.run(600, DT)
    assert same_bits(world, copy)


def test_to_scene_of_a_stepped_world_holds_its_current_state():
    """Velocities of -0.0 and the last dt included: the copy goes on as the original does."""
    world = readme_world()
    world.run(300, DT)
    world.component(int(world.entity_ids[0]), Velocity).value = (
        -0.0,
        -0.0,
        -0.0,
    )  # the post: immovable, its sign of zero kept anyway
    text = world.to_scene()
    assert tomllib.loads(text)["world"]["dt"] == DT
    copy = World.from_scene_text(text)
    assert same_bits(world, copy)
    world.run(300, DT)
    copy.run(300, DT)
    assert same_bits(world, copy)


def test_ids_are_written_only_when_they_are_not_the_scene_order():
    interleaved = tomllib.loads(readme_world().to_scene())
    assert [p["id"] for p in interleaved["particles"]] == [1, 2, 4]
    assert interleaved["springs"][0]["id"] == 3
    built, _ = build_world(load_scene(scene_path("bridge")))
    assert "id =" not in built.to_scene()


@pytest.mark.parametrize("name", [name for name, _ in list_scenes()])
def test_every_built_in_scene_round_trips(name):
    scene = load_scene(scene_path(name))
    original, _ = build_world(scene)
    copy = World.from_scene_text(original.to_scene(dt=scene.settings.dt))
    steps = min(scene.settings.frames, 120)
    original.run(steps, scene.settings.dt)
    copy.run(steps, scene.settings.dt)
    assert same_bits(original, copy)


def test_an_emitter_made_before_its_particles_keeps_its_id_and_its_sparks():
    """An emitter's random draws are keyed by its id: the scene carries the ids."""
    world = World()
    world.spawn(Emitter((0.0, 0.0, 0.0), rate=300.0, speed=(2.0, 3.0), spread=0.4,
                        lifetime=0.5, mass=0.01, direction=(1.0, 2.0, 3.0), seed=7), Name("jet"))  # fmt: skip
    world.spawn_particle((1.0, 0.0, 0.0), mass=1.0)
    copy = World.from_scene_text(world.to_scene())
    world.run(120, 1 / 60)
    copy.run(120, 1 / 60)
    assert world.particle_count() > 10 and same_bits(world, copy)


class Wind:
    """A user system: a scene cannot say what it does."""

    name, stage, order = "wind", Stage.FORCE, 5

    def accumulate(self, position, velocity, force):
        force[:, 0] += 0.1


def test_to_scene_names_what_a_scene_cannot_express():
    world = readme_world()
    world.add_system(Wind())
    with pytest.raises(InexpressibleError, match="the user system 'wind'"):
        world.to_scene()
    tagged = World()
    tagged.spawn(Position(0, 0, 0), Mass(1.0), Lifetime(2.0), Name("spark"))
    with pytest.raises(InexpressibleError, match="Lifetime components on 1 particles"):
        tagged.to_scene()


def test_from_scene_takes_a_path_or_a_built_in_name_and_from_scene_text_text(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text(scene_path("bungee").read_text())
    worlds = [World.from_scene(source) for source in (path, str(path), "bungee")]
    worlds.append(World.from_scene_text(path.read_text()))
    assert all(same_bits(worlds[0], w) for w in worlds[1:])


def test_a_path_with_an_equals_sign_is_a_path_and_text_is_not_one(tmp_path):
    """A string is a path whatever it holds (it was read as TOML once it held a '=')."""
    folder = tmp_path / "levels"
    folder.mkdir()
    path = folder / "dt=0.01.toml"
    path.write_text(scene_path("bungee").read_text())
    assert same_bits(World.from_scene(str(path)), World.from_scene("bungee"))
    with pytest.raises(SceneError, match=r"no such scene file \(for a scene's TOML text use "
                       r"World.from_scene_text\)"):  # fmt: skip
        World.from_scene(path.read_text())


def test_a_recorded_code_world_replays_bit_for_bit(tmp_path, capsys):
    out = tmp_path / "mine.rrd"
    world = readme_world()
    with world.record(out, every=10) as recorder:
        world.run(600, DT)
    assert recorder.frames_logged == 61 and not list(tmp_path.glob(".*.tmp"))
    recording = read_recording(out)
    assert recording.settings["dt"] == DT and recording.settings["frames"] == 600
    assert recording.scene_text is not None and "[world]" in recording.scene_text
    capsys.readouterr()
    assert main(["replay", str(out)]) == 0
    assert main(["replay", str(out), "--from", "450"]) == 0
    assert "frames 400..600" in capsys.readouterr().out


def test_a_code_world_that_changes_records_ids_and_replays(tmp_path):
    out = tmp_path / "jet.rrd"
    world = World()
    world.spawn(Emitter((0.0, 0.0, 1.0), rate=200.0, speed=(1.0, 2.0), spread=0.3,
                        lifetime=0.4, mass=0.01, seed=3), Name("jet"))  # fmt: skip
    world.spawn_particle((0.0, 0.0, 0.0), mass=math.inf)
    with world.record(out, every=3, keyframe_every=4):
        world.run(90, 1 / 60)
    recording = read_recording(out)
    assert recording.ids is not None and recording.dynamic is not None
    assert main(["replay", str(out)]) == 0
    assert main(["replay", str(out), "--from", "45"]) == 0


def contact_world() -> World:
    """Spheres on a ramp and the ground, a pendulum on a rod, a chain link on a cable, made in
    an order a scene's world would not give them (planes first, a sphere despawned)."""
    world = World(contacts=ContactSettings(restitution=0.3, friction=0.2, iterations=2))
    world.plane((0.0, 0.0, 1.0), 0.0, restitution=0.5, friction=0.4)
    ids = world.spawn_particles(
        np.array([[0.0, 0.0, 0.5], [0.05, 0.0, 1.0], [0.5, 0.0, 0.3], [3.0, 0.0, 2.0]]),
        np.zeros((4, 3)), np.array([1.0, 2.0, 0.5, 1.0]), radii=np.array([0.1, 0.1, 0.2, 0.05]),
    )  # fmt: skip
    world.despawn(int(ids[2]))
    world.plane((-1.0, 0.0, 1.0), -2.0)
    world.rod(int(ids[3]), point=(3.0, 0.0, 3.0))
    world.cable(int(ids[0]), int(ids[1]), length=0.6, restitution=0.2)
    return world


def test_a_contact_world_round_trips_and_replays(tmp_path, capsys):
    world = contact_world()
    text = world.to_scene(dt=1 / 120)
    data = tomllib.loads(text)
    assert [len(data[k]) for k in ("planes", "rods", "cables")] == [2, 1, 1]
    assert data["contacts"]["iterations"] == 2 and "id" in data["planes"][0]
    copy = World.from_scene_text(text)
    assert [e for e, _ in copy.query(Plane)] == [e for e, _ in world.query(Plane)]
    world.run(240, 1 / 120)
    copy.run(240, 1 / 120)
    assert same_bits(world, copy)
    out = tmp_path / "contacts.rrd"
    world = contact_world()
    with world.record(out, every=4):
        world.run(240, 1 / 120)
    capsys.readouterr()
    assert main(["replay", str(out)]) == 0
    assert main(["replay", str(out), "--from", "120"]) == 0


def test_a_world_with_a_user_system_is_recorded_but_not_replayed(tmp_path, capsys):
    out = tmp_path / "windy.rrd"
    world = readme_world()
    world.add_system(Wind())
    with world.record(out, every=50):
        world.run(200, DT)
    assert len(read_recording(out).frames) == 5
    capsys.readouterr()
    assert main(["replay", str(out)]) == 2
    err = capsys.readouterr().err
    assert "cannot be re-simulated: a scene cannot express the user system 'wind'" in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_steps_of_different_dt_are_recorded_but_not_replayed(tmp_path, capsys):
    out = tmp_path / "uneven.rrd"
    world = readme_world()
    with world.record(out, every=5):
        world.run(10, DT)
        world.run(10, 2 * DT)
    capsys.readouterr()
    assert main(["replay", str(out)]) == 2
    assert "the steps had different dt" in capsys.readouterr().err


def test_the_same_script_records_the_same_frames(tmp_path):
    paths = [tmp_path / "a.rrd", tmp_path / "b.rrd"]
    for path in paths:
        world = readme_world()
        with world.record(path, every=20, keyframe_every=3):
            world.run(300, DT)
    a, b = (read_recording(p) for p in paths)
    assert np.array_equal(a.points, b.points) and np.array_equal(a.position, b.position)
    assert np.array_equal(a.keyframes, b.keyframes) and a.scene_text == b.scene_text
