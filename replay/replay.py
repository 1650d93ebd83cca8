"""Replays: re-simulate a recording's scene and compare every recorded frame with its exact state.

The changes a played world had from outside its steps (its journal) are applied again at the
same step boundaries (:mod:`motes.replay.journal`).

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
from typing import Any

import numpy as np

from motes.ecs.world import World
from motes.replay.journal import Entries, entries, restore, run_to
from motes.replay.reader import Recording, RecordingError, read_recording
from motes.replay.restart import respawn_sparks, restart
from motes.scene.build import build_world
from motes.scene.schema import Scene, parse_scene

AXES = "xyz"
UNITS = {"position": "m", "velocity": "m/s"}


@dataclass(frozen=True)
class Mismatch:
    """The first difference: recorded ``frame``, particle ``row`` and ``name`` (as messages
    name it: its Name quoted, else ``entity N``), which ``quantity`` ("position", "velocity" or
    "live particles") and, for the points, ``points`` (the float32 picture, not the exact
    state); its ``axis`` (0 x, 1 y, 2 z; -1 none), the ``recorded`` and ``replayed`` values and
    ``deviation`` = |replayed - recorded| (m or m/s). For "live particles", ``missing`` and
    ``extra`` ids (int64) say which differ."""

    frame: int
    row: int
    name: str
    quantity: str
    deviation: float
    axis: int = -1
    recorded: float = float("nan")
    replayed: float = float("nan")
    points: bool = False
    missing: tuple[int, ...] = ()
    extra: tuple[int, ...] = ()

    def describe(self) -> str:
        """``differs from frame 120: particle 'p-7' position z: recorded 1.25, replayed 1.2499
        (1.0e-4 m)``: where first, which value and both."""
        where = f"differs from frame {self.frame}"
        if self.quantity == "live particles":
            said = [f"missing from the replay: {_ids(self.missing)}"] if self.missing else []
            said += [f"not in the recording: {_ids(self.extra)}"] if self.extra else []
            return f"{where}: live particles: {'; '.join(said) or 'a different order'}"
        if self.axis < 0:  # a row count that differs
            return f"{where}: {self.quantity}"
        what = f"{self.quantity} {AXES[self.axis]}" + (" (float32 points)" if self.points else "")
        cast = np.float32 if self.points else float
        recorded, replayed = str(cast(self.recorded)), str(cast(self.replayed))
        unit = UNITS.get(self.quantity, "")
        return (
            f"{where}: particle {self.name} {what}: recorded {recorded}, replayed {replayed} "
            f"({self.deviation:.1e} {unit})"
        )


def _ids(ids: tuple[int, ...], shown: int = 3) -> str:
    text = ", ".join(str(i) for i in ids[:shown])
    return f"{text} and {len(ids) - shown} more" if len(ids) > shown else text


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
    index = 0 if from_frame is None else recording.keyframe_at_or_before(from_frame)
    world, scene, journal = started(recording, index)
    names = scene.particle_names()
    dt, largest, compared, keyframes = scene.settings.dt, 0.0, 0, 0
    start, changed = int(recording.frames[index]), sorted(journal)
    for i in range(index, len(recording.frames)):
        run_to(world, journal, changed, int(recording.frames[i]), dt)
        deviation, mismatch = compare_frame(world, recording, i, names)
        largest, compared = max(largest, deviation), compared + 1
        keyframes += recording.is_keyframe(i)
        if mismatch is not None:
            frame = int(recording.frames[i])
            return ReplayResult(compared, start, frame, largest, mismatch, keyframes)
    return ReplayResult(compared, start, int(recording.frames[-1]), largest, None, keyframes)


def started(recording: Recording, index: int) -> tuple[World, Scene, Entries]:
    """The recording's world at recorded frame ``index`` (0: as it began; else restarted from
    that keyframe, its journal restored), its scene and its journal."""
    scene = recorded_scene(recording)
    world, _ = build_world(scene)
    journal = entries(recording)
    if index or int(recording.frames[0]) != 0:
        restore_journal(world, recording, journal, index)
        restart_at(world, recording, index)
    elif recording.dynamic is not None and recording.dynamic[0].next_id > world.view.next_id:
        world.view.skip_ids(recording.dynamic[0].next_id)  # ids the recorded world had passed over
    return world, scene, journal


def world_at(recording: Recording | str | Path, frame: int) -> World:
    """The world of ``recording`` at ``frame`` (a save game): restarted from the keyframe at or
    before it, then stepped on with the journal's changes, bit for bit the played world after
    step ``frame`` (before the changes made at that frame's boundary)."""
    if not isinstance(recording, Recording):
        recording = read_recording(recording)
    world, scene, journal = started(recording, recording.keyframe_at_or_before(frame))
    run_to(world, journal, sorted(journal), frame, scene.settings.dt)
    return world


def restore_journal(world: World, recording: Recording, journal: Entries, index: int) -> None:
    """Before a restart at recorded frame ``index``: its sparks, then the journal's changes of
    the frames before it (:func:`motes.replay.journal.restore`)."""
    frame = int(recording.frames[index])
    if not any(f < frame for f in journal):
        return
    if recording.dynamic is None:
        raise RecordingError(f"{recording.path}: a journal without the dynamic exact state")
    respawn_sparks(world, recording.dynamic[recording.keyframe(index)], emitted_only=True)
    restore(world, journal, frame)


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
        return np.inf, _live_differ(frame, recording.ids[index], ids)
    label = (lambda row: repr(names[row])) if recording.dynamic is None else (
        lambda row: world.view.label(int(ids[row]))
    )  # fmt: skip
    deviation = 0.0
    if len(recording.points):
        drawn = world.positions.astype(np.float32)
        deviation, found = _differs(drawn, recording.points[index])
        if found is not None:
            return deviation, _mismatch(frame, found, label, "position", points=True)
    if not recording.is_keyframe(index):
        return deviation, None
    k = recording.keyframe(index)
    if recording.dynamic is not None:
        state = recording.dynamic[k]
        if not np.array_equal(ids, state.ids):
            return np.inf, _live_differ(frame, state.ids, ids)
        position, velocity = state.position, state.velocity
    else:
        position, velocity = recording.exact_state(index)
    for quantity, live, recorded in (
        ("position", world.positions, position),
        ("velocity", world.velocities, velocity),
    ):
        largest, found = _differs(live, recorded)
        deviation = max(deviation, largest)
        if found is not None:
            return deviation, _mismatch(frame, found, label, quantity)
    return deviation, None


def _live_differ(frame: int, recorded: np.ndarray, replayed: np.ndarray) -> Mismatch:
    missing = tuple(np.setdiff1d(recorded, replayed).tolist())
    extra = tuple(np.setdiff1d(replayed, recorded).tolist())
    first = (missing or extra or (-1,))[0]
    return Mismatch(frame, -1, f"entity {first}", "live particles", np.inf,
                    missing=missing, extra=extra)  # fmt: skip


def _mismatch(
    frame: int, found: tuple[int, int, float, float], label: Any, quantity: str,
    points: bool = False,
) -> Mismatch:  # fmt: skip
    row, axis, recorded, replayed = found
    if row < 0:  # the particle counts differ (axis holds the replayed count)
        text = f"{quantity}: {axis} particles, recorded {int(recorded)}"
        return Mismatch(frame, -1, "", text, np.inf)
    deviation = abs(float(replayed) - float(recorded))
    return Mismatch(frame, row, label(row), quantity, deviation, axis, recorded, replayed,
                    points)  # fmt: skip


def _differs(
    live: np.ndarray, recorded: np.ndarray
) -> tuple[float, tuple[int, int, float, float] | None]:
    """The largest |live - recorded| and, if any value differs (NaN equal to NaN), the first
    (row, axis, recorded value, replayed value) that does; (-1, live rows, recorded rows, nan)
    when the shapes differ."""
    if live.shape != recorded.shape:
        return np.inf, (-1, live.shape[0], float(recorded.shape[0]), np.nan)
    difference = np.abs(live.astype(np.float64) - recorded.astype(np.float64))
    largest = float(np.nanmax(difference)) if difference.size else 0.0
    differs = ~((live == recorded) | (np.isnan(live) & np.isnan(recorded)))
    if not differs.any():
        return largest, None
    row, axis = (int(i) for i in np.argwhere(differs)[0])
    return largest, (row, axis, float(recorded[row, axis]), float(live[row, axis]))
