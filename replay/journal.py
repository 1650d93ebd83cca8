"""Re-applying a recording's journal: the changes a played world had from outside its steps.

:mod:`motes.ecs.journal` notes each change with the frame at whose boundary it was made; the
recording holds them per frame (:data:`~motes.systems.record.layout.JOURNAL`). A replay applies
a frame's ops when its world reaches that frame, before the next step, by the same calls the
played world got, with the values it used: the same ids come out (checked), the queue is applied
at the same flushes, and the re-simulation goes on bit for bit.

A restart from keyframe K (``motes replay --from``) first *restores* the structure: the scene's
world gets the sparks of its emitters live at K (with their ids), then every op of the frames
before K (no step taken), each change given its recorded ids (claimed: the world has passed
them), so that springs and tables hold their entries in the order the played world did; ops on
entities gone by K are skipped. Then the keyframe's state: who is live, positions, velocities,
birth times.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from contextlib import nullcontext
from typing import Any

import numpy as np

from motes.components import Gravitating
from motes.ecs.errors import MotesError, UnknownEntityError
from motes.ecs.journal import edit, given_ids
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


def restore(world: World, journal: Entries, before: int) -> None:
    """Apply the ops of frames below ``before`` to ``world`` (built, its keyframe's sparks
    spawned, no step taken), skipping those on entities it does not have (gone by the
    keyframe: the restart's state says who is live) and the assignments of every particle's
    position or velocity (the keyframe's state supersedes them)."""
    for frame in sorted(journal):
        if frame >= before:
            break
        apply(world, frame, journal[frame], skip_missing=True)


def apply(world: World, frame: int, ops: list[list[Any]], skip_missing: bool = False) -> None:
    """Apply ``ops`` (one frame's) to ``world``; RecordingError naming the frame and the op when
    one cannot be. ``skip_missing``: restoring; ops on entities the world lacks are skipped."""
    for number, op in enumerate(ops):
        name, arguments = op[0], op[1:]
        action = _ACTIONS.get(name) if isinstance(name, str) else None
        if action is None:
            raise RecordingError(f"journal at frame {frame}: op {number} is {str(name)[:40]!r}")
        if skip_missing and name == "assign":
            continue  # every particle's state: the keyframe's supersedes it (and it has sparks)
        if name in ("spawn", "add"):  # the world binds the components given: a copy is its own
            arguments = copy.deepcopy(arguments)
        try:
            action(world, *arguments)
        except UnknownEntityError as error:
            if not skip_missing:
                raise RecordingError(f"journal at frame {frame}: {name}: {error}") from None
        except (MotesError, ValueError, TypeError, KeyError, IndexError) as error:
            raise RecordingError(f"journal at frame {frame}: {name}: {error}") from None


def _align(world: World, ids: Any) -> Any:
    """Where a change's recorded ``ids`` come from: the next ids (a restoring world first passes
    over those its emitters took), or, below the world's next id (a change applied after a
    restart), those ids claimed."""
    next_id = world.view.next_id
    first = int(np.asarray(ids).reshape(-1)[0]) if np.size(ids) else next_id
    if first >= next_id:
        if first > next_id:
            world.view.skip_ids(first)
        return nullcontext()
    return given_ids(world, ids)


def _made(what: str, got: Any, recorded: Any) -> None:
    if not np.array_equal(np.asarray(got), np.asarray(recorded)):
        shown = np.asarray(got).reshape(-1)[:1].tolist()
        wanted = np.asarray(recorded).reshape(-1)[:1].tolist()
        raise ValueError(f"{what} made entity {shown}, the recorded run {wanted}")


def _spawn(world: World, entity: int, components: list[Any]) -> None:
    with _align(world, entity):
        made = world.spawn(*components)
    _made("spawn", made, entity)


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
    with _align(world, ids):
        made = world.spawn_particles(position, velocity, mass, gravitating=flags, names=names,
                                     components=columns)  # fmt: skip
    _made("spawn_particles", made, ids)


def _connect(
    world: World, ids: np.ndarray, a: np.ndarray, b: np.ndarray, values: dict[str, np.ndarray]
) -> None:
    with _align(world, ids):
        made = world.connect_many(
            a, b, *(values[k] for k in ("stiffness", "rest_length", "bungee"))
        )
    _made("connect", made, ids)


def _setting(world: World, name: str, value: Any) -> None:
    if name not in SETTINGS:
        raise ValueError(f"{name!r} is no world setting")
    setattr(world, name, value)


def _assign(world: World, name: str, values: np.ndarray) -> None:
    if name not in ("positions", "velocities"):
        raise ValueError(f"{name!r} is not a column the world assigns")
    setattr(world, name, values)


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
    "compact": lambda world: world.view.compact(),
    "assign": _assign,
}
