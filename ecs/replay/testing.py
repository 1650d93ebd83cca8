"""Testing game worlds with motes: recordings as arrays, golden replays, invariants over a run.

Use it from pytest (or anything that reports ``AssertionError``)::

    from motes.ecs.replay import testing

    def test_my_level_still_plays_the_same():
        testing.assert_reproduces("replays/golden/my-level.rrd")

    def test_my_level_keeps_its_energy():
        run = testing.trace_scene("levels/my-level.toml", frames=600)
        testing.assert_energy_within(run, relative=1e-3)
        testing.assert_within_region(run, lower=(-10, -10, 0), upper=(10, 10, 20))

A :class:`Trace` holds per-frame arrays: ``positions`` and ``velocities`` float64 (F, N, 3),
``kinetic`` / ``potential`` / ``total`` energy float64 (F,), J, ``mass`` (N,), ``names``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from motes.ecs.replay.reader import Recording, read_recording
from motes.ecs.replay.replay import ReplayResult, recorded_scene, replay
from motes.ecs.scene import builtin
from motes.ecs.scene.build import build_world
from motes.ecs.scene.schema import load_scene
from motes.ecs.world import World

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
:class:`~motes.ecs.replay.reader.Recording`)."""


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

    @property
    def total(self) -> np.ndarray:
        """Kinetic plus potential energy per frame, J."""
        return self.kinetic + self.potential

    def rows(self, names: Sequence[str] | None) -> np.ndarray:
        """Row indices of particles called ``names`` (all rows when None)."""
        if names is None:
            return np.arange(len(self.names))
        missing = [n for n in names if n not in self.names]
        if missing:
            raise KeyError(f"no particle named {missing[0]!r}")
        return np.array([self.names.index(n) for n in names], dtype=np.int64)


def trace(world: World, frames: int, dt: float, every: int = 1, names: Sequence[str] = ()) -> Trace:
    """Step ``world`` ``frames`` times by ``dt`` s, keeping frame 0 and every ``every``-th frame."""
    snapshots = [_snapshot(world)]
    for done in range(1, frames + 1):
        world.step(dt)
        if done % every == 0:
            snapshots.append(_snapshot(world))
    return _trace_of(world, snapshots, names)


def trace_scene(scene: str | Path, frames: int | None = None, every: int = 1) -> Trace:
    """Build a scene file or built-in scene and :func:`trace` it (its own frames by default)."""
    loaded = load_scene(builtin.resolve(str(scene)))
    world, _ = build_world(loaded)
    settings = loaded.settings
    count = settings.frames if frames is None else frames
    return trace(world, count, settings.dt, every, loaded.particle_names())


def trace_recording(recording: Recording | str | Path) -> Trace:
    """A :class:`Trace` of a recording's exact states (its keyframes: every recorded frame of a
    format-1 recording), with energies from its scene's model."""
    if not isinstance(recording, Recording):
        recording = read_recording(recording)
    scene = recorded_scene(recording)
    world, _ = build_world(scene)
    snapshots = []
    for i in recording.keyframes.tolist():
        world.positions[:], world.velocities[:] = recording.exact_state(i)
        frame, time = int(recording.frames[i]), float(recording.sim_time[i])
        snapshots.append((frame, time, *_energies(world)))
    return _trace_of(world, snapshots, scene.particle_names())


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
    angular = (mass * np.cross(run.positions, run.velocities)).sum(axis=1)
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


def _momentum(run: Trace) -> np.ndarray:
    return (_movable_mass(run)[None, :, None] * run.velocities).sum(axis=1)


def _energies(world: World) -> tuple[np.ndarray, np.ndarray, float, float]:
    return (
        world.positions.copy(),
        world.velocities.copy(),
        world.kinetic_energy(),
        world.potential_energy(),
    )


def _snapshot(world: World) -> tuple:
    return (world.frame, world.time, *_energies(world))


def _trace_of(world: World, snapshots: list[tuple], names: Sequence[str]) -> Trace:
    frames, times, positions, velocities, kinetic, potential = zip(*snapshots, strict=True)
    labels = list(names) or [world.label(int(e)) for e in world.particles]
    return Trace(
        np.array(frames), np.array(times), np.array(positions), np.array(velocities),
        np.array(kinetic), np.array(potential), world.columns.mass.copy(), labels,
    )  # fmt: skip
