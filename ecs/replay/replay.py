"""Replays: re-simulate a recording's scene and compare every recorded frame with its exact state.

A recording made by ``motes run`` carries the scene text, the effective settings and the float64
state of every recorded frame, so nothing else is needed. A replay from frame 0 checks that the
engine still produces the run; a replay ``from_frame=F`` restarts from the state recorded at F and
checks that the rest equals the unbroken run, bit for bit.

A recording is data from anywhere, so before anything is built its scene must agree with its own
frames (:func:`check_consistent`): as many particles and springs as the frames draw, and every
recorded frame a multiple of ``record_every`` within the scene's frame count. A replay then
simulates at most the scene's own frames, never what a crafted frame number asks for.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motes.ecs.replay.reader import Recording, RecordingError, read_recording
from motes.ecs.scene.build import build_world
from motes.ecs.scene.schema import Scene, parse_scene
from motes.ecs.world import World


@dataclass(frozen=True)
class Mismatch:
    """The first difference: recorded ``frame``, particle ``row`` and ``name``, which quantity."""

    frame: int
    row: int
    name: str
    quantity: str
    deviation: float


@dataclass(frozen=True)
class ReplayResult:
    """Frames compared, the largest absolute deviation (m or m/s) and the first mismatch."""

    frames_compared: int
    first_frame: int
    last_frame: int
    max_deviation: float
    mismatch: Mismatch | None

    @property
    def identical(self) -> bool:
        return self.mismatch is None


def recorded_scene(recording: Recording) -> Scene:
    """The scene of ``recording`` with the settings it was run with."""
    if recording.scene_text is None:
        raise RecordingError(f"{recording.path}: holds no scene (/scene is missing)")
    if recording.position is None:
        raise RecordingError(f"{recording.path}: holds no exact state (/world/state is missing)")
    settings = recording.settings
    name = str(settings.get("scene", Path(recording.path).stem))
    scene = parse_scene(recording.scene_text, f"{recording.path}:/scene", name=name)
    keys = ("dt", "frames", "integrator", "record_every")
    scene = scene.with_settings(**{k: settings[k] for k in keys if k in settings})
    check_consistent(scene, recording)
    return scene


def check_consistent(scene: Scene, recording: Recording) -> None:
    """RecordingError unless ``recording``'s frames are what ``scene`` would record."""
    where = recording.path
    particles = recording.points.shape[1]
    if len(scene.particles) != particles:
        raise RecordingError(
            f"{where}: its scene has {len(scene.particles)} particles, its frames {particles}"
        )
    if len(scene.springs) != recording.spring_count:
        raise RecordingError(
            f"{where}: its scene has {len(scene.springs)} springs, its frames draw "
            f"{recording.spring_count}"
        )
    frames, every = scene.settings.frames, scene.settings.record_every
    outside = recording.frames[(recording.frames > frames) | (recording.frames % every != 0)]
    if outside.size:
        raise RecordingError(
            f"{where}: frame {int(outside[0])} is not one the scene records "
            f"(every {every} of frames 0..{frames})"
        )


def replay(recording: Recording | str | Path, from_frame: int | None = None) -> ReplayResult:
    """Re-simulate ``recording`` (from frame 0 or from ``from_frame``) and compare its frames."""
    if not isinstance(recording, Recording):
        recording = read_recording(recording)
    scene = recorded_scene(recording)
    world, _ = build_world(scene)
    # From frame 0 the scene's initial state is the start, whether or not frame 0 is recorded.
    start = 0 if from_frame is None else from_frame
    index = 0 if from_frame is None else recording.frame_index(start)
    if from_frame is not None:
        world.positions[:], world.velocities[:] = recording.exact_state(index)
        world.frame = start
        if recording.state_time is not None:
            world.time = float(recording.state_time[index])
    names = scene.particle_names()
    dt, largest, compared = scene.settings.dt, 0.0, 0
    for i in range(index, len(recording.frames)):
        world.run(int(recording.frames[i]) - world.frame, dt)
        deviation, mismatch = compare_frame(world, recording, i, names)
        largest, compared = max(largest, deviation), compared + 1
        if mismatch is not None:
            return ReplayResult(compared, start, int(recording.frames[i]), largest, mismatch)
    return ReplayResult(compared, start, int(recording.frames[-1]), largest, None)


def compare_frame(
    world: World, recording: Recording, index: int, names: list[str]
) -> tuple[float, Mismatch | None]:
    """Largest deviation at recorded frame ``index`` and the first differing particle, if any."""
    deviation = 0.0
    position, velocity = recording.exact_state(index)
    for quantity, live, recorded in (
        ("position", world.positions, position),
        ("velocity", world.velocities, velocity),
    ):
        difference = np.abs(live - recorded)
        differs = ~((live == recorded) | (np.isnan(live) & np.isnan(recorded)))
        deviation = max(deviation, float(np.nanmax(difference)) if difference.size else 0.0)
        if differs.any():
            row = int(np.flatnonzero(differs.any(axis=1))[0])
            amount = float(np.nanmax(difference[row]))
            frame = int(recording.frames[index])
            return deviation, Mismatch(frame, row, names[row], quantity, amount)
    return deviation, None
