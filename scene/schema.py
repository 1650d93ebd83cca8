"""Scene files: TOML in, a validated :class:`Scene` out (:mod:`motes.scene.build` builds the
world).

Validation happens before anything runs or is written. Every error is a :class:`SceneError` whose
one-line message names the file, the entry and the field, e.g.
``scene.toml: particles[2] (bob): mass: must be > 0 or inf, got -1.0``. Names and values are
quoted with control characters escaped and long values cut short, so a message stays one line.

This module checks the TOML's types and structure (tables, keys, names, ids); the values are
checked by the components' fields (:mod:`motes.components.fields`), whose reason the message
repeats after the file, entry and key: a value the scene refuses, the API refuses for the same
reason. The world's settings of ``[world]`` and ``[pairwise_gravity]`` (gravity, G, the
softening) are checked by the fields the ``World`` checks them by
(:mod:`motes.components.settings`); the run's (dt, frames...) by fields of their own here.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np

from motes.components import (
    Anchor,
    Buoyancy,
    ContactSettings,
    Damping,
    Drag,
    Emitter,
    Mass,
    Payload,
    Position,
    Radius,
    Spring,
    Velocity,
)
from motes.components import settings as world_settings
from motes.components.base import Parameters
from motes.components.contacts import joins_itself
from motes.components.emit import SPEED
from motes.components.fields import DIRECTION, Field, FieldError, direction, quote
from motes.components.particle import check_gravitating
from motes.ecs.errors import SceneError, printable
from motes.ecs.registry import integrators
from motes.ecs.world import DEFAULT_GRAVITY, DEFAULT_INTEGRATOR, GRAVITATIONAL_CONSTANT
from motes.scene import contacts as contact_tables
from motes.scene.contacts import BondSpec, PlaneSpec

WORLD_KEYS = {
    "dt", "frames", "integrator", "gravity", "record_every", "tolerance", "keyframe_every",
    "record_layers",
}  # fmt: skip
RECORD_LAYERS = ("points", "springs", "energy", "state")
"""What ``record_layers`` may name (the recorder's layers; ``state`` is always recorded)."""
PAIRWISE_KEYS = {"G", "softening"}
PARTICLE_KEYS = {
    "name", "position", "velocity", "mass", "damping", "gravitating", "anchor", "buoyancy", "drag",
    "radius", "id",
}  # fmt: skip
SPRING_KEYS = {"a", "b", "stiffness", "rest_length", "bungee", "id"}
EMITTER_KEYS = {
    "name", "position", "direction", "rate", "speed", "spread", "lifetime", "mass", "drag", "seed",
    "payload", "id",
}  # fmt: skip
PAYLOAD_KEYS = {"count", "speed", "lifetime", "mass"}
MAX_ID = 2**24
"""The largest entity id a scene may give (a world holds a table entry per id up to it)."""
ID = Field(np.int64, minimum=1, maximum=MAX_ID)
"""An entry's entity id (a world's id table is dense: 10 bytes per id ever made)."""
TOP_KEYS = {
    "world", "pairwise_gravity", "particles", "springs", "emitters", "contacts", "planes", "rods",
    "cables",
}  # fmt: skip


# The run's settings: dt (s), frame counts, the adaptive tolerance (m). (Gravity, G and the
# softening are the world's: motes.components.settings.)
DT = Field(np.float64, unit="s", positive=True)
FRAMES = Field(np.int64, minimum=0)
EVERY = Field(np.int64, minimum=1)
TOLERANCE = Field(np.float64, unit="m", positive=True, allow_inf=True)


@dataclass(frozen=True)
class Settings:
    """The ``[world]`` table: dt (s), frames, integrator name, gravity (m/s^2), record_every,
    tolerance (an adaptive integrator's per-step tolerance, m; None: its default),
    keyframe_every (the exact state on every k-th recorded frame) and record_layers (the
    layers a recording holds)."""

    dt: float = 0.01
    frames: int = 1000
    integrator: str = DEFAULT_INTEGRATOR
    gravity: tuple[float, float, float] = DEFAULT_GRAVITY
    record_every: int = 1
    tolerance: float | None = None
    keyframe_every: int = 10
    record_layers: tuple[str, ...] = RECORD_LAYERS


@dataclass(frozen=True)
class ParticleSpec:
    """One ``[[particles]]`` entry; optional tables are dicts of their validated fields."""

    name: str
    position: tuple[float, float, float]
    mass: float
    velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    damping: float = 1.0
    gravitating: bool = False
    anchor: dict[str, Any] | None = None
    buoyancy: dict[str, Any] | None = None
    drag: dict[str, float] | None = None
    radius: float = 0.0
    id: int | None = None


@dataclass(frozen=True)
class SpringSpec:
    """One ``[[springs]]`` entry: particle names, stiffness N/m, rest length m, bungee."""

    a: str
    b: str
    stiffness: float
    rest_length: float
    bungee: bool = False
    id: int | None = None


@dataclass(frozen=True)
class PayloadSpec:
    """An emitter's ``payload`` table: children per burst, speed range m/s, lifetime s, mass kg."""

    count: int
    speed: tuple[float, float]
    lifetime: float
    mass: float


@dataclass(frozen=True)
class EmitterSpec:
    """One ``[[emitters]]`` entry (see :class:`motes.components.Emitter` for the meaning)."""

    name: str
    position: tuple[float, float, float]
    rate: float
    speed: tuple[float, float]
    spread: float
    lifetime: float
    mass: float
    direction: tuple[float, float, float] = (0.0, 0.0, 1.0)
    drag: dict[str, float] | None = None
    seed: int = 0
    payload: PayloadSpec | None = None
    id: int | None = None


@dataclass(frozen=True)
class Scene:
    """A validated scene: where it came from, its text, settings and entities in file order."""

    source: str
    text: str
    settings: Settings
    particles: tuple[ParticleSpec, ...]
    springs: tuple[SpringSpec, ...] = ()
    emitters: tuple[EmitterSpec, ...] = ()
    gravitational_constant: float = GRAVITATIONAL_CONSTANT
    softening: float = 0.0
    name: str = field(default="scene")
    contacts: ContactSettings | None = None
    planes: tuple[PlaneSpec, ...] = ()
    rods: tuple[BondSpec, ...] = ()
    cables: tuple[BondSpec, ...] = ()

    def with_settings(self, **changes: Any) -> Scene:
        """A copy whose settings have ``changes`` (validated like the file's)."""
        merged = {**self.settings.__dict__, **{k: v for k, v in changes.items() if v is not None}}
        checker = _Checker(self.source)
        return replace(self, settings=checker.settings(merged, "command line"))

    def particle_names(self) -> list[str]:
        return [p.name for p in self.particles]

    @property
    def ids(self) -> bool:
        """Whether the entries carry the entity ids to give them (``to_scene`` of a world whose
        ids are not in scene order); then every entry carries one."""
        entries: tuple[ParticleSpec | SpringSpec | EmitterSpec | PlaneSpec | BondSpec, ...] = (
            *self.particles, *self.springs, *self.emitters, *self.planes, *self.rods, *self.cables,
        )  # fmt: skip
        return any(e.id is not None for e in entries)

    @property
    def changes(self) -> bool:
        """Whether the scene's world changes (it has emitters): its recordings carry ids."""
        return bool(self.emitters)


def load_scene(path: str | Path) -> Scene:
    """Read and validate the scene file at ``path``."""
    path = Path(path)
    source = str(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise SceneError(f"{source}: no such scene file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise SceneError(f"{source}: cannot read: {error}") from None
    return parse_scene(text, source, name=path.stem)


def parse_scene(text: str, source: str = "<scene>", name: str = "scene") -> Scene:
    """Parse and validate TOML ``text``; ``source`` names it in error messages."""
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as error:
        raise SceneError(f"{printable(source)}: malformed TOML: {error}") from None
    except RecursionError:
        raise SceneError(f"{printable(source)}: malformed TOML: nested too deeply") from None
    except ValueError as error:  # an integer of more than 4300 digits
        raise SceneError(f"{printable(source)}: malformed TOML: {error}") from None
    return _Checker(source).scene(data, text, name)


def show(value: Any) -> str:
    """A scene value quoted for a one-line message: ``repr``, cut short; huge integers by size
    (:func:`~motes.components.fields.quote`), control characters escaped."""
    return printable(quote(value))


class _Checker:
    """Validates scene data, raising one-line :class:`SceneError` messages."""

    def __init__(self, source: str) -> None:
        self.source = source

    def fail(self, entry: str, key: str, problem: str) -> SceneError:
        return SceneError(printable(f"{self.source}: {entry}: {key}: {problem}"))

    def scene(self, data: dict[str, Any], text: str, name: str) -> Scene:
        self.keys(data, TOP_KEYS, "top level")
        settings = self.settings(self.table(data, "world", "top level"), "[world]")
        pairwise = self.table(data, "pairwise_gravity", "top level")
        self.keys(pairwise, PAIRWISE_KEYS, "[pairwise_gravity]")
        where, rules = "[pairwise_gravity]", world_settings
        G = self.number(pairwise, "G", where, GRAVITATIONAL_CONSTANT, rules.GRAVITATIONAL_CONSTANT)  # noqa: N806
        eps = self.number(pairwise, "softening", where, 0.0, rules.SOFTENING)
        particles = tuple(
            self.particle(entry, f"particles[{i}]")
            for i, entry in enumerate(self.entries(data, "particles"))
        )
        names: dict[str, int] = {}
        for i, particle in enumerate(particles):
            if particle.name in names:
                where = f"particles[{i}] ({particle.name})"
                raise self.fail(where, "name", f"duplicate of particles[{names[particle.name]}]")
            names[particle.name] = i
        springs = tuple(
            self.spring(entry, f"springs[{i}]", names)
            for i, entry in enumerate(self.entries(data, "springs"))
        )
        emitters: list[EmitterSpec] = []
        for i, entry in enumerate(self.entries(data, "emitters")):
            emitter = self.emitter(entry, f"emitters[{i}]")
            taken = {**{n: f"particles[{k}]" for n, k in names.items()},
                     **{e.name: f"emitters[{k}]" for k, e in enumerate(emitters)}}  # fmt: skip
            if emitter.name in taken:
                where = f"emitters[{i}] ({emitter.name})"
                raise self.fail(where, "name", f"duplicate of {taken[emitter.name]}")
            emitters.append(emitter)
        planes = contact_tables.planes(self, data)
        rods = contact_tables.bonds(self, data, "rods", particles)
        cables = contact_tables.bonds(self, data, "cables", particles)
        self.entity_ids(particles, springs, emitters, planes, rods, cables)
        return Scene(
            self.source, text, settings, particles, springs, tuple(emitters), G, eps, name,
            contact_tables.contact_settings(self, data), planes, rods, cables,
        )  # fmt: skip

    def entity_ids(self, *groups: Any) -> None:
        """``id`` keys: on every entry or on none, each an integer >= 1 given once."""
        kinds = ("particles", "springs", "emitters", "planes", "rods", "cables")
        entries = [(f"{kind}[{i}]", e) for kind, g in zip(kinds, groups, strict=True)
                   for i, e in enumerate(g)]  # fmt: skip
        given = [(where, e.id) for where, e in entries if e.id is not None]
        if not given:
            return
        if len(given) != len(entries):
            where = next(w for w, e in entries if e.id is None)
            raise self.fail(where, "id", "missing: ids are given on every entry or on none")
        seen: dict[int, str] = {}
        for where, entity in given:
            if entity in seen:
                raise self.fail(where, "id", f"{entity} is also the id of {seen[entity]}")
            seen[entity] = where
        particle_ids = [p.id for p in groups[0]]
        for i in range(1, len(particle_ids)):  # rows follow ids: file order must too
            if particle_ids[i] <= particle_ids[i - 1]:
                raise self.fail(f"particles[{i}]", "id", "particle ids must increase in file order")

    def entry_id(self, entry: dict[str, Any], where: str) -> int | None:
        if "id" not in entry:
            return None
        return self.integer(entry, "id", where, 1, ID)

    def settings(self, table: dict[str, Any], entry: str) -> Settings:
        self.keys(table, WORLD_KEYS, entry)
        defaults = Settings()
        dt = self.number(table, "dt", entry, defaults.dt, DT)
        frames = self.integer(table, "frames", entry, defaults.frames, FRAMES)
        every = self.integer(table, "record_every", entry, defaults.record_every, EVERY)
        integrator = table.get("integrator", defaults.integrator)
        if not isinstance(integrator, str) or integrator not in integrators():
            known = ", ".join(sorted(integrators()))
            raise self.fail(
                entry, "integrator", f"unknown integrator {show(integrator)} (known: {known})"
            )
        gravity = self.vector(table, "gravity", entry, defaults.gravity, world_settings.GRAVITY)
        keyframe_every = self.integer(
            table, "keyframe_every", entry, defaults.keyframe_every, EVERY
        )
        return Settings(
            dt, frames, integrator, gravity, every, self.tolerance(table, entry),
            keyframe_every, self.layers(table, entry),
        )  # fmt: skip

    def layers(self, table: dict[str, Any], entry: str) -> tuple[str, ...]:
        """``record_layers``: a list of :data:`RECORD_LAYERS` names, in that order once each."""
        value = table.get("record_layers", list(RECORD_LAYERS))
        if isinstance(value, tuple):
            value = list(value)
        if not isinstance(value, list) or not all(isinstance(v, str) for v in value):
            raise self.fail(entry, "record_layers", f"must be a list of layer names, got {value!r}")
        unknown = [v for v in value if v not in RECORD_LAYERS]
        if unknown:
            known = ", ".join(RECORD_LAYERS)
            raise self.fail(
                entry, "record_layers", f"unknown layer {unknown[0]!r} (known: {known})"
            )
        return tuple(layer for layer in RECORD_LAYERS if layer in value)

    def tolerance(self, table: dict[str, Any], entry: str) -> float | None:
        """``tolerance``: > 0 (inf allowed: one fixed step), only with an adaptive integrator."""
        if table.get("tolerance") is None:
            return None
        value = self.number(table, "tolerance", entry, None, TOLERANCE)
        integrator = table.get("integrator", Settings().integrator)
        if not integrators()[integrator].adaptive:
            raise self.fail(
                entry, "tolerance", f"valid only with dopri5 (an adaptive integrator), "
                f"not with {integrator}",
            )  # fmt: skip
        return value

    def particle(self, entry: Any, where: str) -> ParticleSpec:
        if not isinstance(entry, dict):
            raise self.fail(where, "(entry)", f"must be a table, got {show(entry)}")
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise self.fail(where, "name", "missing or not a non-empty string")
        where = f"{where} ({show(name)[1:-1]})"
        self.keys(entry, PARTICLE_KEYS, where)
        if "mass" not in entry:
            raise self.fail(where, "mass", "missing (kg, > 0 or inf)")
        mass = self.number(entry, "mass", where, None, Mass.FIELDS["kg"])
        gravitating = self.boolean(entry, "gravitating", where, False)
        flags = np.array([mass]), np.array([gravitating])
        self.check(where, "gravitating", check_gravitating, *flags, "gravitating")
        return ParticleSpec(
            name=name,
            position=self.vector(entry, "position", where, None, Position.FIELD),
            mass=mass,
            velocity=self.vector(entry, "velocity", where, (0.0, 0.0, 0.0), Velocity.FIELD),
            damping=self.number(entry, "damping", where, 1.0, Damping.FIELDS["keep_per_second"]),
            gravitating=gravitating,
            anchor=self.fields(entry, "anchor", where, Anchor),
            buoyancy=self.fields(entry, "buoyancy", where, Buoyancy),
            drag=self.fields(entry, "drag", where, Drag),
            radius=self.number(entry, "radius", where, 0.0, Radius.FIELDS["metres"]),
            id=self.entry_id(entry, where),
        )

    def fields(
        self, entry: dict[str, Any], key: str, where: str, kind: type[Parameters]
    ) -> dict[str, Any] | None:
        """Table ``key`` of ``entry``, the fields of component ``kind`` (the table's keys are
        its field names); None if absent."""
        table = self.optional_table(entry, key, where)
        if table is None:
            return None
        where = f"{where} {key}"
        self.keys(table, set(kind.FIELDS), where)
        values: dict[str, Any] = {}
        for name, rule in kind.FIELDS.items():
            if rule.dtype is np.bool_:
                values[name] = self.boolean(table, name, where, rule.default)
            elif rule.shape:
                values[name] = self.vector(table, name, where, rule.default, rule)
            else:
                values[name] = self.number(table, name, where, rule.default, rule)
        return values

    def spring(self, entry: Any, where: str, names: dict[str, int]) -> SpringSpec:
        if not isinstance(entry, dict):
            raise self.fail(where, "(entry)", f"must be a table, got {show(entry)}")
        self.keys(entry, SPRING_KEYS, where)
        ends = []
        for key in ("a", "b"):
            value = entry.get(key)
            if not isinstance(value, str):
                raise self.fail(where, key, "missing or not a particle name")
            if value not in names:
                raise self.fail(where, key, f"unknown particle {show(value)}")
            ends.append(value)
        if ends[0] == ends[1]:
            raise self.fail(where, "b", joins_itself(show(ends[0])))
        return SpringSpec(
            a=ends[0],
            b=ends[1],
            stiffness=self.number(entry, "stiffness", where, None, Spring.FIELDS["stiffness"]),
            rest_length=self.number(
                entry, "rest_length", where, None, Spring.FIELDS["rest_length"]
            ),
            bungee=self.boolean(entry, "bungee", where, False),
            id=self.entry_id(entry, where),
        )

    def emitter(self, entry: Any, where: str) -> EmitterSpec:
        if not isinstance(entry, dict):
            raise SceneError(f"{self.source}: {where}: must be a table")
        name = entry.get("name")
        if not isinstance(name, str) or not name:
            raise self.fail(where, "name", "missing or not a non-empty string")
        where = f"{where} ({name})"
        self.keys(entry, EMITTER_KEYS, where)
        aim = self.vector(entry, "direction", where, (0.0, 0.0, 1.0), DIRECTION)
        self.check(where, "direction", direction, aim, "direction")
        rule = Emitter.FIELDS
        payload = self.optional_table(entry, "payload", where)
        return EmitterSpec(
            name=name,
            position=self.vector(entry, "position", where, None, rule["position"]),
            rate=self.number(entry, "rate", where, None, rule["rate"]),
            speed=self.speed_range(entry, where),
            spread=self.number(entry, "spread", where, None, rule["spread"]),
            lifetime=self.number(entry, "lifetime", where, None, rule["lifetime"]),
            mass=self.number(entry, "mass", where, None, rule["mass"]),
            direction=aim,
            drag=self.fields(entry, "drag", where, Drag),
            seed=self.integer(entry, "seed", where, 0, rule["seed"]),
            payload=None if payload is None else self.payload(payload, f"{where} payload"),
            id=self.entry_id(entry, where),
        )

    def payload(self, table: dict[str, Any], where: str) -> PayloadSpec:
        self.keys(table, PAYLOAD_KEYS, where)
        if "count" not in table:
            raise self.fail(where, "count", "missing (an integer >= 1)")
        rule = Payload.FIELDS
        return PayloadSpec(
            count=self.integer(table, "count", where, 1, rule["count"]),
            speed=self.speed_range(table, where),
            lifetime=self.number(table, "lifetime", where, None, rule["lifetime"]),
            mass=self.number(table, "mass", where, None, rule["mass"]),
        )

    def speed_range(self, table: dict[str, Any], where: str) -> tuple[float, float]:
        """``speed = [min, max]`` m/s (or one number, min = max), both >= 0, min <= max."""
        if "speed" not in table:
            raise self.fail(where, "speed", "missing ([min, max] m/s)")
        value = table["speed"]
        pair = value if isinstance(value, list) else [value]
        ok = len(pair) in (1, 2) and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in pair
        )
        if not ok:
            raise self.fail(where, "speed", f"must be [min, max] in m/s, got {show(value)}")
        low, high = self.check(where, "speed", SPEED.one, [pair[0], pair[-1]], "speed").tolist()
        return low, high

    # --- field checks ---------------------------------------------------------------------------

    def keys(self, table: dict[str, Any], allowed: set[str], where: str) -> None:
        for key in table:
            if key not in allowed:
                shown = show(key)[1:-1]
                raise self.fail(
                    where, shown, f"unknown key (allowed: {', '.join(sorted(allowed))})"
                )

    def table(self, data: dict[str, Any], key: str, where: str) -> dict[str, Any]:
        value = data.get(key, {})
        if not isinstance(value, dict):
            raise self.fail(where, key, f"must be a table, got {show(value)}")
        return value

    def optional_table(self, data: dict[str, Any], key: str, where: str) -> dict[str, Any] | None:
        if key not in data:
            return None
        value = data[key]
        if not isinstance(value, dict):
            raise self.fail(where, key, f"must be a table, got {show(value)}")
        return value

    def entries(self, data: dict[str, Any], key: str) -> list[Any]:
        value = data.get(key, [])
        if not isinstance(value, list):
            raise self.fail("top level", key, "must be an array of tables ([[" + key + "]])")
        return value

    def check(self, where: str, key: str, rule: Any, *args: Any) -> Any:
        """``rule(*args)`` (a component's check), its ``FieldError`` told as ``where``'s ``key``."""
        try:
            return rule(*args)
        except FieldError as error:
            raise self.fail(where, key, error.reason) from None

    def number(
        self, table: dict[str, Any], key: str, where: str, default: float | None, rule: Field
    ) -> float:
        """A number (a TOML integer or float), checked by ``rule``; ``default`` if absent."""
        if key not in table:
            if default is None:
                raise self.fail(where, key, "missing")
            return float(default)
        raw = table[key]
        if isinstance(raw, bool) or not isinstance(raw, int | float):
            raise self.fail(where, key, f"must be a number, got {show(raw)}")
        return float(self.check(where, key, rule.one, raw, key))

    def integer(
        self, table: dict[str, Any], key: str, where: str, default: int, rule: Field
    ) -> int:
        """A TOML integer, checked by ``rule``; ``default`` if absent."""
        value = table.get(key, default)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.fail(where, key, f"must be an integer, got {show(value)}")
        self.check(where, key, rule.one, value, key)
        return value

    def boolean(self, table: dict[str, Any], key: str, where: str, default: bool) -> bool:
        value = table.get(key, default)
        if not isinstance(value, bool):
            raise self.fail(where, key, f"must be true or false, got {show(value)}")
        return value

    def vector(
        self,
        table: dict[str, Any],
        key: str,
        where: str,
        default: tuple[float, ...] | None,
        rule: Field,
    ) -> tuple[float, float, float]:
        """3 numbers, checked by ``rule``; ``default`` if absent."""
        if key not in table:
            if default is None:
                raise self.fail(where, key, "missing (3 numbers)")
            return tuple(float(x) for x in default)  # type: ignore[return-value]
        value = table[key]
        ok = isinstance(value, list | tuple) and len(value) == 3
        ok = ok and all(isinstance(x, int | float) and not isinstance(x, bool) for x in value)
        if not ok:
            raise self.fail(where, key, f"must be 3 numbers, got {show(value)}")
        x, y, z = self.check(where, key, rule.one, list(value), key).tolist()
        return (x, y, z)
