"""The scene file's contact tables: ``[contacts]``, ``[[planes]]``, ``[[rods]]`` and ``[[cables]]``.

Checked with the schema's :class:`~motes.scene.schema._Checker` (types and structure) and the
components' fields (values), so every error is one line naming the file, the entry and the
field, e.g. ``box.toml: planes[1] (wall): normal: must be non-zero, got [0.0, 0.0, 0.0]``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from motes.components import ContactSettings
from motes.components.contacts import (
    FRACTION,
    FRICTION,
    ITERATIONS,
    LENGTH,
    OFFSET,
    POINT,
    THRESHOLD,
    does_nothing,
    joins_itself,
)
from motes.components.fields import DIRECTION, direction
from motes.ecs.errors import SceneError

# The schema's checker and particle entries are passed in (the schema imports this module, so
# naming their types here would be an import cycle).
_Checker = Any
ParticleSpec = Any

CONTACT_KEYS = {"restitution", "friction", "restitution_threshold", "iterations"}
PLANE_KEYS = {"name", "normal", "offset", "restitution", "friction", "id"}
ROD_KEYS = {"a", "b", "point", "length", "id"}
CABLE_KEYS = ROD_KEYS | {"restitution"}


@dataclass(frozen=True)
class PlaneSpec:
    """One ``[[planes]]`` entry: the normal as given (normalised when built), offset m."""

    name: str | None
    normal: tuple[float, float, float]
    offset: float = 0.0
    restitution: float = 0.0
    friction: float = 0.0
    id: int | None = None


@dataclass(frozen=True)
class BondSpec:
    """One ``[[rods]]`` or ``[[cables]]`` entry: particle names, or a fixed point (m), the
    length (m; None: the distance in the file) and, for cables, the restitution."""

    a: str
    b: str | None
    point: tuple[float, float, float] | None
    length: float | None
    restitution: float = 0.0
    id: int | None = None


def contact_settings(checker: _Checker, data: dict[str, Any]) -> ContactSettings | None:
    """The ``[contacts]`` table, or None when the file has none."""
    table = checker.optional_table(data, "contacts", "top level")
    if table is None:
        return None
    where = "[contacts]"
    checker.keys(table, CONTACT_KEYS, where)
    restitution = checker.number(table, "restitution", where, 0.0, FRACTION)
    friction = checker.number(table, "friction", where, 0.0, FRICTION)
    threshold = None
    if "restitution_threshold" in table:
        threshold = checker.number(table, "restitution_threshold", where, None, THRESHOLD)
    iterations = checker.integer(table, "iterations", where, 1, ITERATIONS)
    return ContactSettings(restitution, friction, threshold, iterations)


def planes(checker: _Checker, data: dict[str, Any]) -> tuple[PlaneSpec, ...]:
    """The ``[[planes]]`` entries."""
    out = []
    for i, entry in enumerate(checker.entries(data, "planes")):
        where = f"planes[{i}]"
        if not isinstance(entry, dict):
            raise SceneError(f"{checker.source}: {where}: must be a table")
        name = entry.get("name")
        if name is not None and not isinstance(name, str):
            raise checker.fail(where, "name", "must be a string")
        where = f"{where} ({name})" if name else where
        checker.keys(entry, PLANE_KEYS, where)
        normal = checker.vector(entry, "normal", where, None, DIRECTION)
        checker.check(where, "normal", direction, normal, "normal")
        out.append(
            PlaneSpec(
                name,
                normal,
                checker.number(entry, "offset", where, 0.0, OFFSET),
                checker.number(entry, "restitution", where, 0.0, FRACTION),
                checker.number(entry, "friction", where, 0.0, FRICTION),
                checker.entry_id(entry, where),
            )
        )
    return tuple(out)


def bonds(
    checker: _Checker, data: dict[str, Any], key: str, particles: tuple[ParticleSpec, ...]
) -> tuple[BondSpec, ...]:
    """The ``[[rods]]`` (``key`` = "rods") or ``[[cables]]`` entries, checked against the
    particles: known names, exactly one of b and point, a length > 0 (given, or the distance in
    the file), not both ends immovable."""
    by_name = {p.name: p for p in particles}
    kind = key[:-1]
    out = []
    for i, entry in enumerate(checker.entries(data, key)):
        where = f"{key}[{i}]"
        if not isinstance(entry, dict):
            raise SceneError(f"{checker.source}: {where}: must be a table")
        checker.keys(entry, CABLE_KEYS if key == "cables" else ROD_KEYS, where)
        a = end(checker, entry, "a", where, by_name)
        if ("b" in entry) == ("point" in entry):
            raise checker.fail(where, "b", "give exactly one of b and point")
        b = end(checker, entry, "b", where, by_name) if "b" in entry else None
        point = None
        if "point" in entry:
            point = checker.vector(entry, "point", where, None, POINT)
        if b == a:
            raise checker.fail(where, "b", joins_itself(repr(a)))
        other = by_name[b].position if b is not None else point
        assert other is not None
        if "length" in entry:
            length = checker.number(entry, "length", where, None, LENGTH)
        else:
            length = math.dist(by_name[a].position, other)
            if not length > 0.0:
                raise checker.fail(where, "length", f"missing, and the {kind}'s ends coincide")
        fixed = [math.isinf(by_name[a].mass), b is None or math.isinf(by_name[b].mass)]
        if all(fixed):
            raise checker.fail(where, "a", does_nothing(kind, b is None))
        restitution = 0.0
        if key == "cables":
            restitution = checker.number(entry, "restitution", where, 0.0, FRACTION)
        out.append(BondSpec(a, b, point, length, restitution, checker.entry_id(entry, where)))
    return tuple(out)


def end(
    checker: _Checker, entry: dict[str, Any], key: str, where: str, names: dict[str, Any]
) -> str:
    value = entry.get(key)
    if not isinstance(value, str):
        raise checker.fail(where, key, "missing or not a particle name")
    if value not in names:
        raise checker.fail(where, key, f"unknown particle {value!r}")
    return value
