"""Re-applying a recording's journal: the changes a played world had from outside its steps.

:mod:`motes.ecs.journal` notes each change with the frame at whose boundary it was made; the
recording holds them per frame (:data:`~motes.systems.record.layout.JOURNAL`). A replay applies
a frame's ops when its world reaches that frame, before the next step, by the same calls the
played world got, with the values it used: the same ids come out (checked), the queue is applied
at the same flushes, and the re-simulation goes on bit for bit.

A restart from keyframe K (``motes replay --from``) first *restores* the structure: the scene's
world gets every op of the frames before K (no step taken), each spawn given its recorded ids
(ids the world's emitters took in between are passed over and claimed later by the restart),
then the keyframe's state. Ops on entities a restored world does not have (an emitter's spark,
made again by the restart) are skipped when they despawn it, and applied after the restart
otherwise.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np

from motes.components import Gravitating
from motes.ecs.errors import MotesError, UnknownEntityError
from motes.ecs.journal import edit
from motes.ecs.world import World
from motes.replay.journal_codec import decode
from motes.replay.reader import Recording, RecordingError

Entries = dict[int, list[list[Any]]]


def entries(recording: Recording) -> Entries:
    """Frame -> decoded ops of ``recording``'s journal; RecordingError naming a bad frame."""
    found: Entries = {}
    for frame, text in sorted(recording.journal.items()):
        try:
            found[frame] = decode(text)
        except (ValueError, TypeError, RecursionError) as error:
            raise RecordingError(f"{recording.path}: journal at frame {frame}: {error}") from None
    return found


def run_to(world: World, journal: Entries, frames: list[int], target: int, dt: float) -> None:
    """Step ``world`` to frame ``target``, applying the ops of each frame from its current one
    (included) to ``target`` (excluded) before the step that leaves it. ``frames``: the
    journal's frames, ascending."""
    start = int(np.searchsorted(frames, world.frame))
    for frame in frames[start:]:
        if frame >= target:
            break
        world.run(frame - world.frame, dt)
        apply(world, frame, journal[frame])
    world.run(target - world.frame, dt)


def restore(world: World, journal: Entries, before: int) -> list[tuple[int, list[Any]]]:
    """Apply the ops of frames below ``before`` to ``world`` (just built, no step taken); the
    ops it had to leave for after the restart (entities it does not have), with their frames."""
    later: list[tuple[int, list[Any]]] = []
    for frame in sorted(journal):
        if frame >= before:
            break
        apply(world, frame, journal[frame], later)
    return later


def apply_later(world: World, later: list[tuple[int, list[Any]]]) -> None:
    """After a restart: the ops :func:`restore` left, on the entities the world now has."""
    for frame, op in later:
        apply(world, frame, [op], None, skip_missing=True)


def apply(
    world: World,
    frame: int,
    ops: list[list[Any]],
    later: list[tuple[int, list[Any]]] | None = None,
    skip_missing: bool = False,
) -> None:
    """Apply ``ops`` (one frame's) to ``world``; RecordingError naming the frame and the op when
    one cannot be. ``later``: restoring; ops on entities the world lacks go there."""
    for number, op in enumerate(ops):
        name, arguments = op[0], op[1:]
        action = _ACTIONS.get(name) if isinstance(name, str) else None
        if action is None:
            raise RecordingError(f"journal at frame {frame}: op {number} is {str(name)[:40]!r}")
        try:
            action(world, *arguments)
        except UnknownEntityError as error:
            if later is not None:
                if name not in ("despawn", "despawn_many"):
                    later.append((frame, op))
                continue
            if skip_missing:
                continue
            raise RecordingError(f"journal at frame {frame}: {name}: {error}") from None
        except (MotesError, ValueError, TypeError, KeyError, IndexError) as error:
            raise RecordingError(f"journal at frame {frame}: {name}: {error}") from None


def _align(world: World, first: int) -> None:
    """Make ``first`` the next id (a restoring world passes over the ids its emitters took)."""
    if world.next_id < first:
        world.skip_ids(first)


def _made(what: str, got: Any, recorded: Any) -> None:
    if not np.array_equal(np.asarray(got), np.asarray(recorded)):
        shown = np.asarray(got).reshape(-1)[:1].tolist()
        wanted = np.asarray(recorded).reshape(-1)[:1].tolist()
        raise ValueError(f"{what} made entity {shown}, the recorded run {wanted}")


def _spawn(world: World, entity: int, components: list[Any]) -> None:
    _align(world, entity)
    _made("spawn", world.spawn(*components), entity)


def _spawn_particles(
    world: World, ids: np.ndarray, position: np.ndarray, velocity: np.ndarray,
    mass: np.ndarray, tables: dict[type, tuple[Any, dict[str, np.ndarray]]],
    names: list[str] | None,
) -> None:  # fmt: skip
    n = ids.shape[0]
    flags: Any = False
    columns: dict[type, dict[str, np.ndarray]] = {}
    for kind, (subset, values) in tables.items():
        if kind is Gravitating:
            flags = np.zeros(n, dtype=bool)
            flags[slice(None) if subset is None else subset] = True
        elif subset is None:
            columns[kind] = values
        else:
            raise ValueError(f"{kind.__name__} for part of a batch: spawn_particles makes none")
    if n:
        _align(world, int(ids[0]))
    made = world.spawn_particles(position, velocity, mass, gravitating=flags, names=names,
                                 components=columns)  # fmt: skip
    _made("spawn_particles", made, ids)


def _connect(
    world: World, ids: np.ndarray, a: np.ndarray, b: np.ndarray, values: dict[str, np.ndarray]
) -> None:
    if ids.size:
        _align(world, int(ids[0]))
    made = world.connect_many(a, b, values["stiffness"], values["rest_length"], values["bungee"])
    _made("connect", made, ids)


def _setting(world: World, name: str, value: Any) -> None:
    if name not in SETTINGS:
        raise ValueError(f"{name!r} is no world setting")
    setattr(world, name, value)


SETTINGS = ("gravity", "integrator", "gravitational_constant", "softening", "contacts")

_ACTIONS: dict[str, Callable[..., None]] = {
    "spawn": _spawn,
    "spawn_particles": _spawn_particles,
    "despawn": lambda world, entity: world.despawn(entity),
    "despawn_many": lambda world, ids: world.despawn_many(ids),
    "add": lambda world, entity, component: world.add_component(entity, component),
    "add_many": lambda world, ids, kind, values: world.add_many(ids, kind, values),
    "remove": lambda world, entity, kind: world.remove_component(entity, kind),
    "connect": _connect,
    "set": edit,
    "setting": _setting,
    "flush": lambda world: world.particle_count(),  # (a read: applies the queue)
    "compact": lambda world: world.compact(),
}
