"""Issue 21: a played session replays. Every change made to a recorded world from outside its
steps goes into the recording's journal, and ``motes replay`` re-applies it at the same step
boundary: the replay is identical, and ``--from`` a keyframe after the change equals the
unbroken run.

Each test plays a world (the built-in bridge, composed as a game would, or small worlds of
rods and cables), changes it mid-run from outside the steps, and replays the file through the
command line. A wrong journal (a change left out, applied one step early or late, a value
rounded) makes the re-simulation differ from the recorded frames, which ``motes replay``
compares bit for bit: exit 1, or exit 2 when the re-simulation cannot even be built.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from motes.cli.main import main
from motes.components import (
    Anchor,
    ContactSettings,
    Drag,
    Emitter,
    Mass,
    Name,
    Radius,
    Rod,
    Spring,
    Velocity,
)
from motes.ecs import World
from motes.replay.journal import entries, run_to
from motes.replay.journal_codec import decode
from motes.replay.reader import RecordingError, read_recording
from motes.replay.replay import replay

DT = 1 / 600
EVERY, KEYFRAMES = 10, 3  # a recorded frame every 10 steps, the exact state on every 3rd


def bridge() -> World:
    world = World.from_scene("bridge")
    world.integrator = "velocity-verlet"
    return world


def chain() -> World:
    """Four particles hanging from a fixed point by rods, a cable to the last one."""
    world = World()
    ids = [world.spawn_particle((0.3 * i, 0.0, 2.0), mass=1.0) for i in range(4)]
    world.rod(ids[0], point=(0.0, 0.0, 2.0), length=0.1)
    for a, b in itertools.pairwise(ids):
        world.rod(a, b)
    world.cable(ids[3], point=(1.0, 0.0, 2.5), length=1.2, restitution=0.2)
    return world


def play(tmp_path, world: World, changes, frames: int = 120, name: str = "played"):
    """Record ``world`` for ``frames`` steps; ``changes`` maps a frame to a function of the
    world called from outside the steps at that frame's boundary."""
    out = tmp_path / f"{name}.rrd"
    with world.record(out, every=EVERY, keyframe_every=KEYFRAMES):
        for frame in range(frames):
            if frame in changes:
                changes[frame](world)
            world.step(DT)
    return out


def replays(path, capsys, *more: str) -> str:
    """``motes replay PATH MORE...`` must say identical (exit 0); its line."""
    capsys.readouterr()
    status = main(["replay", str(path), *more])
    captured = capsys.readouterr()
    assert status == 0 and captured.err == "", captured.out + captured.err
    return captured.out


def replays_everywhere(path, capsys, after: int) -> None:
    """Identical from frame 0 and from every keyframe from the one before ``after`` on."""
    recording = read_recording(path)
    replays(path, capsys)
    starts = [int(recording.frames[k]) for k in recording.keyframes]
    before = [f for f in starts if f <= after][-1]
    for start in [before, *[f for f in starts if f > after]][:3]:
        out = replays(path, capsys, "--from", str(start))
        assert f"frames {start}..{int(recording.frames[-1])}" in out, out


def entity(world: World, name: str) -> int:
    return next(e for e, n in world.query(Name) if n.text == name)


# --- the failing cases ------------------------------------------------------------------


def test_a_mass_edit_while_recording_replays(tmp_path, capsys):
    def heavier(world: World) -> None:
        world.component(entity(world, "plank-2"), Mass).kg = 7.25

    path = play(tmp_path, bridge(), {37: heavier})
    replays_everywhere(path, capsys, after=37)
    recording = read_recording(path)
    assert list(recording.journal) == [37]
    recording.journal.clear()  # the re-simulation without the edit: the failure
    result = replay(recording)
    assert result.mismatch is not None and result.mismatch.frame == 40
    assert result.mismatch.describe().startswith("differs from frame 40: particle 'plank-")


def test_a_despawned_rod_replays(tmp_path, capsys):
    world = chain()
    rods = [e for e, _ in world.query(Rod)]

    def cut(world: World) -> None:
        world.despawn(rods[2])

    path = play(tmp_path, world, {45: cut})
    replays_everywhere(path, capsys, after=45)


def test_a_spawn_and_a_despawn_in_a_world_without_emitters_replay(tmp_path, capsys):
    made: list[int] = []

    def throw(world: World) -> None:
        made.append(world.spawn_particle((0.5, 0.0, 3.0), (1.0, 0.0, 2.0), 0.4, Radius(0.05)))

    def debris(world: World) -> None:
        rng = np.random.default_rng(5)
        made.extend(world.spawn_particles(rng.normal(size=(5, 3)), rng.normal(size=(5, 3)), 0.1))

    def gone(world: World) -> None:
        world.despawn(made[0])
        world.despawn_many([made[2], entity(world, "plank-4")])

    path = play(tmp_path, bridge(), {21: throw, 22: debris, 64: gone})
    recording = read_recording(path)
    assert recording.ids is not None and len(recording.ids[-1]) == 10 + 6 - 3
    replays_everywhere(path, capsys, after=64)


# --- each kind of change -----------------------------------------------------------------------


def test_springs_edited_connected_and_components_added_and_removed_replay(tmp_path, capsys):
    def edits(world: World) -> None:
        spring = world.query(Spring)[3][0]
        world.component(spring, Spring).stiffness = 123.5
        a, b = entity(world, "plank-1"), entity(world, "plank-8")
        world.connect(a, b, stiffness=40.0)  # rests at their distance now, not at the start
        world.connect_many([a, b], [entity(world, "plank-5")] * 2, [10.0, 20.0], 0.7)
        world.add_component(entity(world, "plank-3"), Drag(k1=0.3, k2=0.05))

    def more(world: World) -> None:
        world.remove_component(entity(world, "plank-3"), Drag)
        world.add_many([entity(world, "plank-6")], Anchor, {"point": (0.0, 0.0, 3.0),
                                                            "stiffness": 5.0})  # fmt: skip

    def anchor(world: World) -> None:
        world.component(entity(world, "plank-6"), Anchor).point = (0.5, 0.25, 2.5)

    path = play(tmp_path, bridge(), {13: edits, 50: more, 77: anchor})
    replays_everywhere(path, capsys, after=77)


def test_world_settings_changed_mid_run_replay(tmp_path, capsys):
    """Gravity and the integrator as they were at each frame (the settings' integrator is the
    one at the start, not the end's)."""

    def tilt(world: World) -> None:
        world.gravity = (1.5, 0.0, -9.0)

    def switch(world: World) -> None:
        world.integrator = "rk4"

    path = play(tmp_path, bridge(), {30: tilt, 61: switch})
    assert read_recording(path).settings["integrator"] == "velocity-verlet"
    replays_everywhere(path, capsys, after=61)


def test_changes_between_recorded_frames_and_before_the_first_step(tmp_path, capsys):
    """Frame 0's boundary (after the recording began, before the first step) and frames that
    are no recorded frame: the journal holds an entry for each, and nothing else."""

    def first(world: World) -> None:
        world.component(entity(world, "plank-7"), Mass).kg = math.inf

    def later(world: World) -> None:
        world.component(entity(world, "plank-7"), Mass).kg = 2.0

    path = play(tmp_path, bridge(), {0: first, 33: later})
    assert sorted(read_recording(path).journal) == [0, 33]
    replays_everywhere(path, capsys, after=33)


def test_a_recording_without_changes_has_an_empty_journal(tmp_path, capsys):
    path = play(tmp_path, bridge(), {})
    assert read_recording(path).journal == {}
    replays(path, capsys)


def test_changes_among_an_emitters_sparks_replay(tmp_path, capsys):
    """Ids interleave: the game's spawns take ids between the emitter's sparks, so a restart
    must give them their recorded ids; a spark the game edited (kicked) or despawned is made
    again by the restart, then edited (or left out)."""
    world = World()
    world.spawn(Emitter((0.0, 0.0, 1.0), rate=300.0, speed=(1.0, 2.0), spread=0.3,
                        lifetime=0.3, mass=0.01, seed=3), Name("jet"))  # fmt: skip
    world.spawn_particle((0.0, 0.0, 0.0), mass=math.inf)
    noted: dict[str, int] = {}

    def play_with_sparks(world: World) -> None:
        sparks = world.entity_ids[world.entity_ids > 2]
        world.component(int(sparks[-1]), Velocity).value = (0.0, 1.0, 4.0)  # kicked
        world.add_component(int(sparks[-3]), Drag(k1=0.05, k2=0.0))  # made again, then slowed
        world.component(int(sparks[-4]), Mass).kg = 0.5
        world.despawn(int(sparks[-2]))
        noted["ball"] = world.spawn_particle((0.2, 0.0, 1.0), (0.0, 0.0, 3.0), 0.2)

    def more(world: World) -> None:
        world.spawn_particles(np.array([[0.1, 0.1, 1.0], [0.2, 0.2, 1.0]]), None, 0.1)

    path = play(tmp_path, world, {30: play_with_sparks, 44: more}, frames=70, name="jet")
    recording = read_recording(path)
    assert recording.settings.get("not_replayable") is None
    ball = noted["ball"]
    assert any(ball in ids for ids in recording.ids) and ball > 10  # after sparks' ids
    capsys.readouterr()
    assert main(["replay", str(path)]) == 0, capsys.readouterr().out
    for start in ("30", "60", "70"):  # keyframes 30 (the changes after it), 60 and 70
        assert main(["replay", str(path), "--from", start]) == 0, capsys.readouterr().out


def test_a_component_of_the_games_own_makes_the_recording_not_replayable(tmp_path, capsys):
    class Loot:
        pass

    def drop(world: World) -> None:
        world.spawn_particle((0.0, 0.0, 1.0), Loot(), mass=1.0)

    path = play(tmp_path, bridge(), {5: drop}, frames=20)
    capsys.readouterr()
    assert main(["replay", str(path)]) == 2
    err = capsys.readouterr().err
    assert "cannot be re-simulated" in err and "frame 5: a Loot component" in err, err


def test_assigned_positions_and_velocities_replay(tmp_path, capsys):
    """``world.positions = ...`` (every particle) and a component's value (one), mid-run."""

    def lift(world: World) -> None:
        world.positions = world.positions + np.array([0.0, 0.0, 0.125])
        world.velocities = (0.0, 0.0, 0.5)

    def nudge(world: World) -> None:
        world.component(entity(world, "plank-3"), Velocity).value = (0.0, 1.0, 0.0)

    path = play(tmp_path, bridge(), {17: lift, 52: nudge})
    ops = [op[0] for op in decode(read_recording(path).journal[17])]
    assert ops == ["assign", "assign"], ops
    replays_everywhere(path, capsys, after=52)


@pytest.mark.parametrize(
    ("text", "said"),
    [
        ("not json", "journal at frame 37: Expecting value"),
        ('{"a": 1}', "journal at frame 37: an entry is a list of ops"),
        ('[["teleport", 1]]', "journal at frame 37: op 0 is 'teleport'"),
        ('[["despawn", 999]]', "journal at frame 37: despawn: "),
        ('[["despawn"]]', "journal at frame 37: despawn: "),
        ('[["spawn", 20, [{"p": ["os", {}]}]]]', "'os' is no motes component"),
        ('[["set", 2, {"k": "Mass"}, "kg", -1.0]]', "journal at frame 37: set: Mass.kg"),
        ('[["despawn_many", {"a": ["<f8", [2], "AAAA"]}]]', "journal at frame 37: "),
        ('[["setting", "__class__", 1]]', "'__class__' is no world setting"),
    ],
)
def test_a_damaged_journal_is_one_line_naming_its_frame(tmp_path, text, said):
    path = play(tmp_path, bridge(), {37: lambda w: setattr(w, "gravity", (0.0, 0.0, -1.0))},
                frames=50)  # fmt: skip
    recording = read_recording(path)
    recording.journal[37] = text
    with pytest.raises(RecordingError) as caught:
        replay(recording)
    message = str(caught.value)
    assert said in message and "\n" not in message, message


def test_spheres_thrown_into_a_pile_replay(tmp_path, capsys):
    """Contacts: spheres spawned from outside onto a ground plane and each other, one of the
    pile despawned, a plane added and the contact settings changed mid-run."""
    world = World(contacts=ContactSettings(restitution=0.2, friction=0.3, iterations=2))
    world.plane((0.0, 0.0, 1.0), 0.0, restitution=0.3, friction=0.5)
    rng = np.random.default_rng(11)
    made: list[int] = []

    def throw(world: World) -> None:
        points = rng.uniform((-0.3, -0.3, 0.2), (0.3, 0.3, 0.8), (12, 3))
        made.extend(world.spawn_particles(points, None, 0.5, radii=0.08).tolist())

    def change(world: World) -> None:
        world.despawn(made[3])
        world.plane((1.0, 0.0, 1.0), -0.5)
        world.contacts = ContactSettings(restitution=0.5, friction=0.1, iterations=3)

    path = play(tmp_path, world, {5: throw, 30: throw, 61: change}, frames=120)
    replays_everywhere(path, capsys, after=61)


def test_an_emitter_aimed_while_recording_replays(tmp_path, capsys):
    """As examples/fountain.py aims its fountain: the emitter's own component, written."""
    world = World()
    jet = world.spawn(Emitter((0.0, 0.0, 1.0), rate=300.0, speed=(1.0, 2.0), spread=0.2,
                              lifetime=0.3, mass=0.01, seed=4))  # fmt: skip

    def aim(world: World) -> None:
        world.component(jet, Emitter).direction = (1.0, 0.0, 0.5)

    def faster(world: World) -> None:
        world.component(jet, Emitter).rate = 900.0

    path = play(tmp_path, world, {20: aim, 41: faster}, frames=90, name="aimed")
    assert [op[0] for op in decode(read_recording(path).journal[20])] == ["set"]
    replays_everywhere(path, capsys, after=41)


def test_the_world_at_a_frame_of_a_played_session_is_a_save_game(tmp_path):
    """World.from_recording(path, frame=F) at F = 0, a keyframe, a frame between keyframes and
    past the changes, the last: the world the unbroken replay has there, bit for bit (ids,
    positions, velocities), and it goes on stepping as that one does."""
    made: list[int] = []

    def throw(world: World) -> None:
        made.append(world.spawn_particle((0.5, 0.0, 3.0), (1.0, 0.0, 2.0), 0.4))

    def cut(world: World) -> None:
        world.despawn(entity(world, "plank-5"))
        world.component(made[0], Mass).kg = 3.0

    path = play(tmp_path, bridge(), {12: throw, 47: cut})
    for frame in (0, 30, 55, 120):
        saved = World.from_recording(path, frame=frame)
        reference = World.from_recording(path, frame=0)
        journal = entries(read_recording(path))
        run_to(reference, journal, sorted(journal), frame, DT)
        for name in ("entity_ids", "positions", "velocities"):
            assert getattr(saved, name).tobytes() == getattr(reference, name).tobytes(), name
        assert saved.frame == frame and saved.time == reference.time
    saved, reference = World.from_recording(path, frame=55), World.from_recording(path, frame=0)
    run_to(reference, journal, sorted(journal), 55, DT)
    saved.run(20, DT)
    reference.run(20, DT)
    assert saved.positions.tobytes() == reference.positions.tobytes()


def test_an_emitter_spawned_while_recording_replays(tmp_path, capsys):
    """A level script starts a fountain whose sparks carry a payload (children on expiry)."""
    from motes.components import Payload

    def fountain(world: World) -> None:
        world.spawn(Emitter((0.0, 0.0, 0.5), rate=200.0, speed=(1.0, 2.0), spread=0.3,
                            lifetime=0.05, mass=0.02, seed=9,
                            payload=Payload(count=3, speed=0.5, lifetime=0.04, mass=0.01)))  # fmt: skip

    path = play(tmp_path, bridge(), {15: fountain}, frames=120)
    recording = read_recording(path)
    assert max(len(ids) for ids in recording.ids) > 10 + 5  # sparks and their children
    replays_everywhere(path, capsys, after=15)


def test_replay_to_scene_writes_the_played_world_at_a_frame(tmp_path, capsys):
    """``motes replay FILE --to-scene 60 --out SCENE``: after the session's changes (a ball, a
    heavier plank, one despawned), the scene's world steps on as the recording did: 60 steps
    of it equal the recorded world at 120, bit for bit. Without --out: one line, exit 2."""

    def throw(world: World) -> None:
        world.spawn_particle((0.5, 0.0, 3.0), (1.0, 0.0, 2.0), 0.4)
        world.component(entity(world, "plank-2"), Mass).kg = 6.5

    def cut(world: World) -> None:
        world.despawn(entity(world, "plank-5"))

    path = play(tmp_path, bridge(), {12: throw, 47: cut})
    scene = tmp_path / "saved.toml"
    capsys.readouterr()
    assert main(["replay", str(path), "--to-scene", "60", "--out", str(scene)]) == 0
    assert "at frame 60" in capsys.readouterr().out
    world = World.from_scene(scene)
    world.run(60, DT)
    recorded = World.from_recording(path, frame=120)
    for name in ("entity_ids", "positions", "velocities"):
        assert getattr(world, name).tobytes() == getattr(recorded, name).tobytes(), name
    assert main(["replay", str(path), "--to-scene", "60"]) == 2
    assert capsys.readouterr().err.count("\n") == 1
