"""Testing game worlds with motes: recordings as arrays, golden replays, invariants over a run.

Use it from pytest (or anything that reports ``AssertionError``)::

    from motes.replay import testing

    def test_my_level_still_plays_the_same():
        testing.assert_reproduces("replays/golden/my-level.rrd")

    def test_my_level_keeps_its_energy():
        run = testing.trace_scene("levels/my-level.toml", frames=600)
        testing.assert_energy_within(run, relative=1e-3)
        testing.assert_within_region(run, lower=(-10, -10, 0), upper=(10, 10, 20))

A :class:`Trace` holds per-frame arrays: ``positions`` and ``velocities`` float64 (F, P, 3),
``kinetic`` / ``potential`` / ``total`` energy float64 (F,), J, and per particle ``ids`` (P,),
``mass`` (P,) and ``names``. It follows particles by entity id: column j is particle
``ids[j]`` in every frame. In a world that changes (spawns, despawns, emitters, lifetimes) the
columns are every particle live in any traced frame, ``alive`` (F, P) says which are live in
which frame, and the others' positions and velocities are NaN (the region check skips them,
the momentum sums leave them out); ``trace.index(ids)`` finds particles' columns. Memory is
F x P x 48 bytes: trace a long-running fountain with ``every`` > 1.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from motes.ecs.world import World
from motes.replay.reader import Recording, read_recording
from motes.replay.replay import ReplayResult, recorded_scene, replay
from motes.replay.restart import restart
from motes.scene import builtin
from motes.scene.build import build_world
from motes.scene.schema import load_scene

__all__ = [
    "Trace",
    "assert_angular_momentum_conserved",
    "assert_energy_within",
    "assert_momentum_conserved",
    "assert_reproduces",
    "assert_within_region",
    "load_recording",
    "trace",
    "trace_recording",
    "trace_scene",
]

load_recording = read_recording
"""Load a motes ``.rrd`` into numpy arrays per frame (a
:class:`~motes.replay.reader.Recording`)."""


@dataclass
class Trace:
    """The state of a world at a sequence of frames, with energies (see the module docstring)."""

    frames: np.ndarray
    time: np.ndarray
    positions: np.ndarray
    velocities: np.ndarray
    kinetic: np.ndarray
    potential: np.ndarray
    mass: np.ndarray
    names: list[str]
    ids: np.ndarray
    alive: np.ndarray

    @property
    def total(self) -> np.ndarray:
        """Kinetic plus potential energy per frame, J."""
        return self.kinetic + self.potential

    def rows(self, names: Sequence[str] | None) -> np.ndarray:
        """Column indices of particles called ``names`` (all columns when None)."""
        if names is None:
            return np.arange(len(self.names))
        missing = [n for n in names if n not in self.names]
        if missing:
            raise KeyError(f"no particle named {missing[0]!r}")
        return np.array([self.names.index(n) for n in names], dtype=np.int64)

    def index(self, ids: Any) -> np.ndarray:
        """Column indices of the particles with entity ``ids`` (int64, same shape);
        ``KeyError`` naming an id that is live in no traced frame."""
        ids = np.asarray(ids, dtype=np.int64)
        found = np.searchsorted(self.ids, ids)
        known = np.zeros(ids.shape, dtype=bool)
        inside = found < self.ids.shape[0]
        known[inside] = self.ids[found[inside]] == ids[inside]
        if not known.all():
            missing = int(ids[~known].reshape(-1)[0])
            raise KeyError(f"entity {missing} is live in no traced frame")
        return found


def trace(world: World, frames: int, dt: float, every: int = 1) -> Trace:
    """Step ``world`` ``frames`` times by ``dt`` s, keeping frame 0 and every ``every``-th frame."""
    names: dict[int, str] = {}
    snapshots = [_snapshot(world, names)]
    for done in range(1, frames + 1):
        world.step(dt)
        if done % every == 0:
            snapshots.append(_snapshot(world, names))
    return _trace_of(snapshots, names)


def trace_scene(scene: str | Path, frames: int | None = None, every: int = 1) -> Trace:
    """Build a scene file or built-in scene and :func:`trace` it (its own frames by default)."""
    loaded = load_scene(builtin.resolve(str(scene)))
    world, _ = build_world(loaded)
    settings = loaded.settings
    count = settings.frames if frames is None else frames
    return trace(world, count, settings.dt, every)


def trace_recording(recording: Recording | str | Path) -> Trace:
    """A :class:`Trace` of a recording's exact states (its keyframes: every recorded frame of a
    format-1 recording), with energies from its scene's model (a changing world is rebuilt from
    the scene and restarted at each keyframe)."""
    if not isinstance(recording, Recording):
        recording = read_recording(recording)
    scene = recorded_scene(recording)
    names: dict[int, str] = {}
    snapshots = []
    world, _ = build_world(scene)
    for at, i in enumerate(recording.keyframes.tolist()):
        frame = int(recording.frames[i])
        if recording.dynamic is not None:
            world, _ = build_world(scene)
            restart(world, recording.dynamic[at], frame)
        else:
            world.positions, world.velocities = recording.exact_state(i)
            world.frame, world.time = frame, float(recording.sim_time[i])
        snapshots.append(_snapshot(world, names))
    return _trace_of(snapshots, names)


def assert_reproduces(recording: str | Path, from_frame: int | None = None) -> ReplayResult:
    """Fail unless re-simulating ``recording`` gives every recorded frame bit for bit."""
    result = replay(recording, from_frame)
    m = result.mismatch
    if m is not None:
        raise AssertionError(
            f"{recording}: the engine no longer reproduces it: first diverging frame {m.frame}, "
            f"particle {m.name!r}, {m.quantity} off by {m.deviation:.3g} "
            f"(after {result.frames_compared - 1} identical frames)"
        )
    return result


def assert_energy_within(
    run: Trace, relative: float | None = None, absolute: float | None = None
) -> None:
    """Fail if the total energy strays from its initial value by more than the bounds (J)."""
    if relative is None and absolute is None:
        raise ValueError("give relative and/or absolute")
    drift = np.abs(run.total - run.total[0])
    bound = max(relative * abs(run.total[0]) if relative else 0.0, absolute or 0.0)
    worst = int(np.argmax(drift))
    if drift[worst] > bound:
        raise AssertionError(
            f"energy drifted by {drift[worst]:.3g} J at frame {int(run.frames[worst])} "
            f"(allowed {bound:.3g} J from {run.total[0]:.6g} J)"
        )


def assert_within_region(
    run: Trace,
    lower: Sequence[float],
    upper: Sequence[float],
    names: Sequence[str] | None = None,
) -> None:
    """Fail if a particle (of ``names``, or any) leaves the box ``lower`` <= p <= ``upper`` (m)."""
    rows = run.rows(names)
    p = run.positions[:, rows]
    outside = (p < np.asarray(lower)) | (p > np.asarray(upper))
    if outside.any():
        f, r, axis = (int(i) for i in np.argwhere(outside)[0])
        raise AssertionError(
            f"particle {run.names[rows[r]]!r} left the region at frame {int(run.frames[f])}: "
            f"{'xyz'[axis]} = {p[f, r, axis]:.6g} m not in [{lower[axis]}, {upper[axis]}]"
        )


def assert_momentum_conserved(run: Trace, tolerance: float = 1e-9) -> None:
    """Fail if the momentum of the movable particles changes by more than ``tolerance`` kg m/s."""
    _assert_conserved(run, _momentum(run), "momentum", tolerance)


def assert_angular_momentum_conserved(run: Trace, tolerance: float = 1e-9) -> None:
    """Fail if total angular momentum about the origin changes by more than ``tolerance``."""
    mass = _movable_mass(run)[None, :, None]
    angular = (mass * np.cross(_live(run.positions, run), _live(run.velocities, run))).sum(axis=1)
    _assert_conserved(run, angular, "angular momentum", tolerance)


def _assert_conserved(run: Trace, series: np.ndarray, what: str, tolerance: float) -> None:
    change = np.abs(series - series[0]).max(axis=1)
    worst = int(np.argmax(change))
    if change[worst] > tolerance:
        raise AssertionError(
            f"{what} changed by {change[worst]:.3g} at frame {int(run.frames[worst])} "
            f"(allowed {tolerance:.3g})"
        )


def _movable_mass(run: Trace) -> np.ndarray:
    return np.where(np.isfinite(run.mass), run.mass, 0.0)


def _live(values: np.ndarray, run: Trace) -> np.ndarray:
    """``values`` (F, P, 3) with 0 for the particles not live in a frame."""
    return np.where(run.alive[:, :, None], values, 0.0)


def _momentum(run: Trace) -> np.ndarray:
    return (_movable_mass(run)[None, :, None] * _live(run.velocities, run)).sum(axis=1)


def _snapshot(world: World, names: dict[int, str]) -> _Snapshot:
    """The world's live particles now; the names of those not seen before go into ``names``."""
    ids = world.entity_ids
    known = np.fromiter(names, dtype=np.int64, count=len(names))
    for entity in ids[~np.isin(ids, known)].tolist():
        name = world.view.name(entity)
        names[entity] = name if name is not None else f"entity {entity}"
    rows = world.view.live_rows()
    columns = world.view.columns
    return _Snapshot(
        world.frame, world.time, ids, world.positions.copy(),
        world.velocities.copy(), columns.mass[rows], world.view.kinetic_energy(),
        world.view.potential_energy(),
    )  # fmt: skip


@dataclass(frozen=True)
class _Snapshot:
    frame: int
    time: float
    ids: np.ndarray  # int64 (N,), ascending
    position: np.ndarray  # float64 (N, 3), m
    velocity: np.ndarray  # float64 (N, 3), m/s
    mass: np.ndarray  # (N,), kg (inf: immovable)
    kinetic: float
    potential: float


def _trace_of(snapshots: list[_Snapshot], names: dict[int, str]) -> Trace:
    """Columns by id: the union of the frames' ids; NaN where a particle is not live."""
    ids = np.unique(np.concatenate([s.ids for s in snapshots]))
    count, width = len(snapshots), ids.shape[0]
    positions = np.full((count, width, 3), np.nan)
    velocities = np.full((count, width, 3), np.nan)
    alive = np.zeros((count, width), dtype=bool)
    mass = np.full(width, np.nan)
    for f, snapshot in enumerate(snapshots):
        columns = np.searchsorted(ids, snapshot.ids)
        positions[f, columns] = snapshot.position
        velocities[f, columns] = snapshot.velocity
        alive[f, columns] = True
        mass[columns] = snapshot.mass
    labels = [names[entity] for entity in ids.tolist()]
    return Trace(
        np.array([s.frame for s in snapshots]), np.array([s.time for s in snapshots]),
        positions, velocities, np.array([s.kinetic for s in snapshots]),
        np.array([s.potential for s in snapshots]), mass, labels, ids, alive,
    )  # fmt: skip
