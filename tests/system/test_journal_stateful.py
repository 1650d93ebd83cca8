"""Issue 21: random played sessions replay. A hypothesis state machine plays a recorded world:
steps, spawns (one and many, some with lifetimes), despawns (particles and springs), mass,
stiffness, position and gravity edits, springs, rods and cables connected and cut, components
added and removed, the integrator switched, the emitter aimed, every particle moved at once, the
rows compacted, in any order and at any boundary, among an emitter's short-lived sparks (which
the rules pick too). At the end the recording must replay identical from frame 0 and from a
random keyframe (``--from``): a change the journal missed, misplaced or rounded, or a restart
that rebuilt the structure wrongly, makes the bits differ."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, invariant, precondition, rule

from motes.components import (
    Cable,
    Drag,
    Emitter,
    Mass,
    Position,
    Radius,
    Rod,
    Spring,
    Velocity,
)
from motes.components.base import FieldError
from motes.ecs import World
from motes.replay.reader import read_recording
from motes.replay.replay import replay

DT = 1 / 500
coordinate = st.floats(-2.0, 2.0, allow_nan=False, width=64)
vector = st.tuples(coordinate, coordinate, coordinate)
pick = st.integers(0, 2**16)


class PlayedWorld(RuleBasedStateMachine):
    def __init__(self) -> None:
        super().__init__()
        self.folder = Path(tempfile.mkdtemp(prefix="motes-journal-"))
        world = World()
        ids = world.spawn_particles(np.array([[0.0, 0, 1], [0.5, 0, 1], [1.0, 0, 1]]), None, 1.0)
        world.connect_many(ids[:-1], ids[1:], 30.0)
        world.spawn_particle((0.0, 0.0, 2.0), mass=float("inf"))
        spec = {"rate": 150.0, "speed": (0.5, 1.0), "spread": 0.5, "lifetime": 0.05}
        self.jet = world.spawn(Emitter((0.0, 0.0, 1.0), mass=0.05, seed=7, **spec))
        # (its sparks take ids among the game's)
        self.world = world
        self.path = self.folder / "played.rrd"
        self.recording = world.record(self.path, every=3, keyframe_every=2)
        self.recording.__enter__()

    def live(self) -> list[int]:
        return self.world.entity_ids.tolist()

    def bonds(self) -> list[int]:
        return [e for kind in (Rod, Cable) for e, _ in self.world.query(kind)]

    def springs(self) -> list[int]:
        return [e for e, _ in self.world.query(Spring)]

    @rule(steps=st.integers(1, 12))
    def step(self, steps: int) -> None:
        self.world.run(steps, DT)

    @rule(position=vector, velocity=vector, mass=st.floats(0.1, 5.0), radius=st.booleans())
    def spawn(self, position, velocity, mass, radius) -> None:
        extra = [Radius(0.05)] if radius else []
        self.world.spawn_particle(position, velocity, mass, *extra)

    @rule(count=st.integers(1, 4), seed=pick)
    def spawn_many(self, count: int, seed: int) -> None:
        rng = np.random.default_rng(seed)
        lifetimes = rng.uniform(0.005, 0.05, count) if seed % 2 else None  # some expire soon
        self.world.spawn_particles(rng.uniform(-2, 2, (count, 3)), rng.normal(size=(count, 3)),
                                   rng.uniform(0.2, 2.0, count), lifetimes=lifetimes)  # fmt: skip

    @precondition(lambda self: len(self.live()) > 2)
    @rule(which=pick)
    def despawn(self, which: int) -> None:
        live = self.live()
        self.world.despawn(live[which % len(live)])

    @precondition(lambda self: bool(self.springs()))
    @rule(which=pick)
    def cut_spring(self, which: int) -> None:
        springs = self.springs()
        self.world.despawn_many([springs[which % len(springs)]])

    @rule(which=pick, kg=st.floats(0.1, 10.0))
    def edit_mass(self, which: int, kg: float) -> None:
        live = self.live()
        self.world.component(live[which % len(live)], Mass).kg = kg

    @precondition(lambda self: bool(self.springs()))
    @rule(which=pick, stiffness=st.floats(1.0, 100.0))
    def edit_spring(self, which: int, stiffness: float) -> None:
        springs = self.springs()
        self.world.component(springs[which % len(springs)], Spring).stiffness = stiffness

    @rule(which=pick, position=vector, velocity=vector)
    def drag(self, which: int, position, velocity) -> None:
        live = self.live()
        particle = live[which % len(live)]
        self.world.component(particle, Position).value = position
        self.world.component(particle, Velocity).value = velocity

    @precondition(lambda self: len(self.live()) >= 2)
    @rule(first=pick, second=pick, rod=st.booleans())
    def link(self, first: int, second: int, rod: bool) -> None:
        live = self.live()
        a = live[first % len(live)]
        b = live[(first + 1 + second % (len(live) - 1)) % len(live)]
        movable = [self.world.component(e, Mass).kg < float("inf") for e in (a, b)]
        try:
            if rod and any(movable):
                self.world.rod(a, b)
            else:
                self.world.connect(a, b, stiffness=20.0)
        except FieldError:  # the ends at one point: no length to keep (the world is unchanged)
            pass

    @rule(which=pick, point=vector, slack=st.floats(1.0, 1.5))
    def hang(self, which: int, point, slack: float) -> None:
        live = self.live()
        particle = live[which % len(live)]
        if self.world.component(particle, Mass).kg == float("inf"):
            return
        here = self.world.component(particle, Position).value
        length = float(np.linalg.norm(here - np.array(point))) * slack
        if length > 1e-3:
            self.world.cable(particle, point=point, length=length, restitution=0.3)

    @precondition(lambda self: bool(self.bonds()))
    @rule(which=pick)
    def cut_bond(self, which: int) -> None:
        bonds = self.bonds()
        self.world.despawn(bonds[which % len(bonds)])

    @rule(which=pick, add=st.booleans())
    def drag_component(self, which: int, add: bool) -> None:
        live = self.live()
        particle = live[which % len(live)]
        if add:
            self.world.add_component(particle, Drag(k1=0.2, k2=0.01))
        elif self.world.has(particle, Drag):
            self.world.remove_component(particle, Drag)

    @rule(gravity=vector, integrator=st.sampled_from(["semi-implicit-euler", "velocity-verlet"]))
    def settings(self, gravity, integrator: str) -> None:
        self.world.gravity = gravity
        self.world.integrator = integrator

    @rule(direction=vector, rate=st.floats(0.0, 400.0))
    def aim(self, direction, rate: float) -> None:
        emitter = self.world.component(self.jet, Emitter)
        if any(direction):
            emitter.direction = direction
        emitter.rate = rate

    @rule(shift=vector)
    def move_all(self, shift) -> None:
        self.world.positions = self.world.positions + np.array(shift) * 0.01

    @rule()
    def compact(self) -> None:
        self.world.view.compact()

    @invariant()
    def finite(self) -> None:
        assert np.isfinite(self.world.positions).all()

    def teardown(self) -> None:
        try:
            self.world.run(3, DT)  # at least one recorded frame after the last change
            self.recording.__exit__(None, None, None)
            recording = read_recording(self.path)
            result = replay(recording)
            assert result.identical, result.mismatch.describe()  # type: ignore[union-attr]
            keyframes = recording.frames[recording.keyframes].tolist()
            start = keyframes[len(keyframes) // 2]
            again = replay(recording, from_frame=start)
            assert again.identical, f"--from {start}: " + again.mismatch.describe()  # type: ignore[union-attr]
        finally:
            shutil.rmtree(self.folder, ignore_errors=True)


PlayedWorld.TestCase.settings = settings(
    max_examples=25,
    stateful_step_count=25,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow],
)
test_played_sessions_replay = PlayedWorld.TestCase
