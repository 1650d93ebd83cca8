"""A world as a scene file: ``world.to_scene()``, the TOML of its current state and parameters.

Exact: floats are written by tomli-w as Python's ``repr`` (``inf`` for immovable masses, ``-0.0``
kept), which reads back to the same bits, so the world built from the text steps bit for bit as
the original. Particles, springs, planes, rods, cables and emitters are written in entity-id
order; when the world's ids are not the ones a scene's world gets by itself (particles from 1 in
file order, then the springs, the planes, the rods, the cables, then the emitters) every entry
carries its ``id`` too. Particles without a name get ``particle-ID``.

A scene expresses particles with their damping, drag, anchor, buoyancy, radius and gravitating
flag, springs, planes, rods, cables, emitters, the ``[contacts]`` settings and the ``[world]``
settings; anything else (lifetimes of live sparks, user components, user systems) makes
:func:`scene_text` raise :class:`InexpressibleError` naming it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import tomli_w

from motes.components import (
    Anchor,
    Buoyancy,
    Cable,
    ContactSettings,
    Damping,
    Drag,
    Emitter,
    Gravitating,
    Name,
    Plane,
    Radius,
    Rod,
)
from motes.ecs.errors import MotesError
from motes.ecs.world import World
from motes.scene.schema import Settings
from motes.systems.integrators.tolerance import AdaptiveTolerance

EXPRESSED = (Damping, Drag, Gravitating, Anchor, Buoyancy, Radius)
"""The per-particle components a scene file has a key for."""
RECORDERS = ("rerun-recorder",)
"""User systems a scene leaves out: they watch the world, they do not change it."""


class InexpressibleError(MotesError):
    """A world holds something a scene file cannot say."""


def inexpressible(world: World) -> list[str]:
    """What in ``world`` a scene cannot express, one phrase each (empty: everything can)."""
    found = [
        f"{kind.__name__} components on {world.view.table(kind).count} particles"
        for kind in world.view.parameter_types()
        if kind not in EXPRESSED
    ]
    particles = set(world.entity_ids.tolist())
    for entity, components in world.view.esper_components():
        kinds = {type(c) for c in components} - {Name}
        if entity in particles or kinds not in ({Emitter}, {Plane}, {Rod}, {Cable}):
            names = ", ".join(sorted(k.__name__ for k in kinds)) or "no component"
            found.append(f"{world.view.label(entity)} with {names}")
    for system in world.view.user_systems:
        if not isinstance(system, AdaptiveTolerance) and system.name not in RECORDERS:
            found.append(f"the user system {system.name!r} ({type(system).__name__})")
    return found


def scene_data(world: World, dt: float | None = None, frames: int | None = None) -> dict[str, Any]:
    """The scene of ``world`` as TOML-ready data; :class:`InexpressibleError` if there is none.

    ``dt`` (s) and ``frames`` fill ``[world]`` (default: the world's last dt, else the scene
    default, and the scene default frames)."""
    problems = inexpressible(world)
    if problems:
        raise InexpressibleError(
            "a scene cannot express " + "; ".join(problems) + " (to_scene writes particles, "
            "springs, planes, rods, cables, emitters and their built-in components only)"
        )
    names = _names(world)
    # in the order a scene's world hands out ids
    groups = {
        "particles": _particles(world, names),
        "springs": _springs(world, names),
        "planes": _planes(world),
        "rods": _bonds(world, Rod, names),
        "cables": _bonds(world, Cable, names),
        "emitters": _emitters(world, names),
    }
    entries = [entry for group in groups.values() for entry in group]
    keep_ids = not _default_ids(world, entries)
    for entry in entries:
        given = entry.pop("_id")
        if keep_ids:
            entry["id"] = given
    data: dict[str, Any] = {"world": _settings(world, dt, frames)}
    data["pairwise_gravity"] = {"G": world.gravitational_constant, "softening": world.softening}
    if world.contacts != ContactSettings():
        contacts = world.contacts
        table: dict[str, Any] = {
            "restitution": contacts.restitution, "friction": contacts.friction,
            "iterations": contacts.iterations,
        }  # fmt: skip
        if contacts.restitution_threshold is not None:
            table["restitution_threshold"] = contacts.restitution_threshold
        data["contacts"] = table
    data.update({key: group for key, group in groups.items() if group or key == "particles"})
    return data


def scene_text(world: World, dt: float | None = None, frames: int | None = None) -> str:
    """:func:`scene_data` as TOML text, after a comment line (``motes scenes`` prints it)."""
    head = f"# a world composed in code: {world.particle_count()} particles, saved by to_scene\n"
    return head + tomli_w.dumps(scene_data(world, dt, frames))


def _settings(world: World, dt: float | None, frames: int | None) -> dict[str, Any]:
    defaults = Settings()
    table: dict[str, Any] = {
        "dt": float(dt if dt is not None else (world.view.last_dt or defaults.dt)),
        "frames": int(frames if frames is not None else defaults.frames),
        "integrator": world.integrator,
        "gravity": world.gravity.tolist(),
    }
    for system in world.view.user_systems:
        if isinstance(system, AdaptiveTolerance):
            table["tolerance"] = system.tolerance
    return table


def _names(world: World) -> dict[int, str]:
    """A unique name for every particle and emitter: its own, else ``particle-ID`` /
    ``emitter-ID`` (a clash gets ``-ID`` appended)."""
    given = {entity: name.text for entity, name in world.query(Name)}
    out: dict[int, str] = {}
    taken: set[str] = set()
    ids = world.entity_ids.tolist() + [e for e, _ in world.query(Emitter)]
    for entity in sorted(ids):
        kind = "emitter" if world.has(entity, Emitter) else "particle"
        name = given.get(entity) or f"{kind}-{entity}"
        if name in taken:
            name = f"{name}-{entity}"
        taken.add(name)
        out[entity] = name
    return out


def _particles(world: World, names: dict[int, str]) -> list[dict[str, Any]]:
    ids = world.entity_ids
    rows = world.view.rows(ids)
    columns = world.view.columns
    position, velocity = columns.state.position[rows], columns.state.velocity[rows]
    entries: list[dict[str, Any]] = []
    for i, entity in enumerate(ids.tolist()):
        entry: dict[str, Any] = {"_id": entity, "name": names[entity]}
        entry["position"] = position[i].tolist()
        if np.signbit(velocity[i]).any() or velocity[i].any():
            entry["velocity"] = velocity[i].tolist()
        entry["mass"] = float(columns.mass[rows[i]])
        entries.append(entry)
    at = {row: i for i, row in enumerate(rows.tolist())}
    damping = world.view.table(Damping)
    for row, keep in zip(
        damping.rows.tolist(), damping.field("keep_per_second").tolist(), strict=True
    ):
        entries[at[row]]["damping"] = keep
    for row in world.view.table(Gravitating).rows.tolist():
        entries[at[row]]["gravitating"] = True
    spheres = world.view.table(Radius)
    for row, metres in zip(spheres.rows.tolist(), spheres.field("metres").tolist(), strict=True):
        if metres > 0.0:
            entries[at[row]]["radius"] = metres
    for kind, key in ((Anchor, "anchor"), (Buoyancy, "buoyancy"), (Drag, "drag")):
        table = world.view.table(kind)
        fields = {name: table.field(name).tolist() for name in kind.FIELDS}
        for slot, row in enumerate(table.rows.tolist()):
            entries[at[row]][key] = {name: values[slot] for name, values in fields.items()}
    return entries


def _springs(world: World, names: dict[int, str]) -> list[dict[str, Any]]:
    links = world.view.springs
    alive = np.flatnonzero(links.alive)
    owner = world.view.columns.entity_ids
    stiffness = links.field("stiffness")[alive].tolist()
    rest = links.field("rest_length")[alive].tolist()
    bungee = links.field("bungee")[alive].tolist()
    a, b = owner[links.a[alive]].tolist(), owner[links.b[alive]].tolist()
    entities = links.entities[alive].tolist()
    return [
        {"_id": entities[s], "a": names[a[s]], "b": names[b[s]], "stiffness": stiffness[s],
         "rest_length": rest[s], **({"bungee": True} if bungee[s] else {})}
        for s in range(alive.shape[0])
    ]  # fmt: skip


def _emitters(world: World, names: dict[int, str]) -> list[dict[str, Any]]:
    entries = []
    for entity, emitter in world.query(Emitter):
        entry: dict[str, Any] = {
            "_id": entity, "name": names[entity], "position": np.asarray(emitter.position).tolist(),
            "direction": np.asarray(emitter.direction).tolist(), "rate": float(emitter.rate),
            "speed": np.asarray(emitter.speed).tolist(), "spread": float(emitter.spread),
            "lifetime": float(emitter.lifetime), "mass": float(emitter.mass),
            "seed": int(emitter.seed),
        }  # fmt: skip
        drag = np.asarray(emitter.drag).tolist()
        if any(drag):
            entry["drag"] = {"k1": drag[0], "k2": drag[1]}
        payload = emitter.payload
        if payload is not None:
            entry["payload"] = {
                "count": int(payload.count), "speed": np.asarray(payload.speed).tolist(),
                "lifetime": float(payload.lifetime), "mass": float(payload.mass),
            }  # fmt: skip
        entries.append(entry)
    return entries


def _planes(world: World) -> list[dict[str, Any]]:
    return [
        {"_id": entity, "normal": list(plane.normal), "offset": plane.offset,
         "restitution": plane.restitution, "friction": plane.friction}
        for entity, plane in world.query(Plane)
    ]  # fmt: skip


def _bonds(
    world: World, kind: type[Rod] | type[Cable], names: dict[int, str]
) -> list[dict[str, Any]]:
    entries = []
    for entity, bond in world.query(kind):
        entry: dict[str, Any] = {"_id": entity, "a": names[bond.a]}
        if bond.b is not None:
            entry["b"] = names[bond.b]
        else:
            assert bond.point is not None  # a bond has one of b and point
            entry["point"] = list(bond.point)
        entry["length"] = bond.length
        if isinstance(bond, Cable):
            entry["restitution"] = bond.restitution
        entries.append(entry)
    return entries


def _default_ids(world: World, entries: list[dict[str, Any]]) -> bool:
    """Whether the ids are those a scene's world hands out by itself: 1, 2, ... through the
    particles, then the springs, planes, rods, cables and emitters, and nothing else ever
    made."""
    ids = [entry["_id"] for entry in entries]
    return ids == list(range(1, len(ids) + 1)) and world.view.next_id == len(ids) + 1
