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

from motes.ecs.world import World
from motes.replay.reader import Recording, RecordingError, read_recording
from motes.replay.restart import restart
from motes.scene.build import build_world
from motes.scene.schema import Scene, parse_scene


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
    """Frames compared (``keyframes`` of them on the exact state, all on the float32 points),
    the span, the largest absolute deviation (m or m/s) and the first mismatch."""

    frames_compared: int
    first_frame: int
    last_frame: int
    max_deviation: float
    mismatch: Mismatch | None
    keyframes: int = 0

    @property
    def identical(self) -> bool:
        return self.mismatch is None


def recorded_scene(recording: Recording) -> Scene:
    """The scene of ``recording`` with the settings it was run with; :class:`RecordingError`
    saying why when it cannot be re-simulated."""
    why = recording.settings.get("not_replayable")
    if why:
        raise RecordingError(f"{recording.path}: cannot be re-simulated: {why}")
    if recording.scene_text is None:
        raise RecordingError(f"{recording.path}: holds no scene (/scene is missing)")
    if recording.position is None and recording.dynamic is None:
        raise RecordingError(f"{recording.path}: holds no exact state (/world/state is missing)")
    settings = recording.settings
    name = str(settings.get("scene", Path(recording.path).stem))
    scene = parse_scene(recording.scene_text, f"{recording.path}:/scene", name=name)
    keys = ("dt", "frames", "integrator", "record_every", "tolerance")
    scene = scene.with_settings(**{k: settings[k] for k in keys if k in settings})
    check_consistent(scene, recording)
    return scene


def check_consistent(scene: Scene, recording: Recording) -> None:
    """RecordingError unless ``recording``'s frames are what ``scene`` would record: as many
    particles (a world that never changes) and springs (when drawn), frames it records."""
    where = recording.path
    points = recording.points
    if recording.ids is None and not scene.changes:
        if isinstance(points, list):  # no points recorded, or frames of different counts
            if points:
                raise RecordingError(f"{where}: its frames hold different numbers of particles")
            particles = len(scene.particles)
        else:
            particles = points.shape[1] if points.size else len(scene.particles)
        if len(scene.particles) != particles:
            raise RecordingError(
                f"{where}: its scene has {len(scene.particles)} particles, its frames {particles}"
            )
    springs_drawn = "springs" in recording.settings.get("layers", ["springs"])
    if springs_drawn and recording.ids is None and len(scene.springs) != recording.spring_count:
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
    """Re-simulate ``recording`` from its first frame, or from the keyframe at or before
    ``from_frame``, and compare every recorded frame: the float32 points of each, the exact
    state of each keyframe, bit for bit."""
    if not isinstance(recording, Recording):
        recording = read_recording(recording)
    scene = recorded_scene(recording)
    world, _ = build_world(scene)
    index = 0 if from_frame is None else recording.keyframe_at_or_before(from_frame)
    if index or int(recording.frames[0]) != 0:
        restart_at(world, recording, index)
    elif recording.dynamic is not None and recording.dynamic[0].next_id > world.view.next_id:
        world.view.skip_ids(recording.dynamic[0].next_id)  # ids the recorded world had passed over
    names = scene.particle_names()
    dt, largest, compared, keyframes = scene.settings.dt, 0.0, 0, 0
    start = int(recording.frames[index])
    for i in range(index, len(recording.frames)):
        world.run(int(recording.frames[i]) - world.frame, dt)
        deviation, mismatch = compare_frame(world, recording, i, names)
        largest, compared = max(largest, deviation), compared + 1
        keyframes += recording.is_keyframe(i)
        if mismatch is not None:
            frame = int(recording.frames[i])
            return ReplayResult(compared, start, frame, largest, mismatch, keyframes)
    return ReplayResult(compared, start, int(recording.frames[-1]), largest, None, keyframes)


def restart_at(world: World, recording: Recording, index: int) -> None:
    """Put ``world`` (just built from the recording's scene) at keyframe ``index``."""
    frame = int(recording.frames[index])
    k = recording.keyframe(index)
    if recording.dynamic is not None:
        restart(world, recording.dynamic[k], frame)
        return
    world.positions, world.velocities = recording.exact_state(index)
    world.frame = frame
    if recording.state_time is not None:
        world.time = float(recording.state_time[k])


def compare_frame(
    world: World, recording: Recording, index: int, names: list[str]
) -> tuple[float, Mismatch | None]:
    """Largest deviation at recorded frame ``index`` and the first differing particle, if any:
    the live ids (a changing world), the float32 points, then (a keyframe) the exact state."""
    frame = int(recording.frames[index])
    ids = world.entity_ids
    if recording.ids is not None and not np.array_equal(ids, recording.ids[index]):
        extra = np.setxor1d(ids, recording.ids[index])
        first = int(extra[0]) if extra.size else -1
        return np.inf, Mismatch(frame, -1, f"entity {first}", "live particles", np.inf)
    label = (lambda row: names[row]) if recording.dynamic is None else (
        lambda row: world.view.label(int(ids[row]))
    )  # fmt: skip
    deviation = 0.0
    if len(recording.points):
        drawn = world.positions.astype(np.float32)
        deviation, mismatch = _differs(drawn, recording.points[index], "position (float32)")
        if mismatch is not None:
            row, amount, quantity = mismatch
            return deviation, Mismatch(frame, row, label(row), quantity, amount)
    if not recording.is_keyframe(index):
        return deviation, None
    k = recording.keyframe(index)
    if recording.dynamic is not None:
        state = recording.dynamic[k]
        if not np.array_equal(ids, state.ids):
            extra = np.setxor1d(ids, state.ids)
            first = int(extra[0]) if extra.size else -1
            return np.inf, Mismatch(frame, -1, f"entity {first}", "live particles", np.inf)
        position, velocity = state.position, state.velocity
    else:
        position, velocity = recording.exact_state(index)
    for quantity, live, recorded in (
        ("position", world.positions, position),
        ("velocity", world.velocities, velocity),
    ):
        largest, mismatch = _differs(live, recorded, quantity)
        deviation = max(deviation, largest)
        if mismatch is not None:
            row, amount, what = mismatch
            return deviation, Mismatch(frame, row, label(row), what, amount)
    return deviation, None


def _differs(
    live: np.ndarray, recorded: np.ndarray, quantity: str
) -> tuple[float, tuple[int, float, str] | None]:
    """The largest |live - recorded| and, if any value differs (NaN equal to NaN), the first
    row that does, its largest difference and ``quantity``."""
    if live.shape != recorded.shape:
        return np.inf, (-1, np.inf, f"{quantity}: {live.shape[0]} particles, recorded "
                                    f"{recorded.shape[0]}")  # fmt: skip
    difference = np.abs(live.astype(np.float64) - recorded.astype(np.float64))
    largest = float(np.nanmax(difference)) if difference.size else 0.0
    differs = ~((live == recorded) | (np.isnan(live) & np.isnan(recorded)))
    if not differs.any():
        return largest, None
    row = int(np.flatnonzero(differs.any(axis=1))[0])
    return largest, (row, float(np.nanmax(difference[row])), quantity)
