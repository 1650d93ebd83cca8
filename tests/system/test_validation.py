"""One validation layer: the components' fields check every value, wherever it comes from.

- A world composed through the API with random valid values (drawn from the fields' own bounds,
  edges included) writes a scene whose world writes the same values again, bit for bit, and a
  world of random moderate values steps bit for bit as its copy does after N steps.
- Every value the scene format refuses, the API refuses for the same reason: the scene's message
  is ``file: entry: key: reason`` and the component's ``FieldError.reason`` is that reason.
"""

from __future__ import annotations

import math
import struct
import tomllib
from collections.abc import Callable
from typing import Any

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from motes.components import (
    Anchor,
    Buoyancy,
    Cable,
    ContactSettings,
    Damping,
    Drag,
    Emitter,
    Mass,
    Payload,
    Plane,
    Position,
    Radius,
    Rod,
    Spring,
    Velocity,
)
from motes.components import settings as world_settings
from motes.components.contacts import FRICTION, LENGTH, OFFSET, POINT, THRESHOLD
from motes.components.fields import Field, FieldError
from motes.ecs import World
from motes.ecs.errors import BlowUpError, SceneError
from motes.scene.schema import parse_scene

SETTINGS = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
    derandomize=True,  # the same examples on every run: CI failures reproduce
    database=None,
)


def allowed(field: Field) -> st.SearchStrategy[Any]:
    """Values ``field`` allows, its bounds' edges included."""
    low, high = field.bounds
    if field.dtype is np.bool_:
        return st.booleans()
    if field.dtype is np.int64:
        return st.integers(int(low), int(high))
    number = st.floats(low, high, allow_nan=False, allow_infinity=field.allow_inf)
    if field.ordered:
        return st.tuples(number, number).map(sorted)
    return st.tuples(*[number] * field.shape[0]) if field.shape else number


def moderate(low: float, high: float) -> st.SearchStrategy[float]:
    return st.floats(low, high, allow_nan=False, allow_infinity=False)


FRACTIONS = moderate(0.0, 1.0)
DIRECTIONS = st.tuples(*[moderate(-1e150, 1e150)] * 3).filter(any)  # (its square is finite)


# --- the round trip ------------------------------------------------------------------------------


@st.composite
def extreme_worlds(draw: st.DrawFn) -> World:
    """A world of every kind of entity the scene format holds, each value anywhere its field
    allows."""
    contacts = ContactSettings(
        draw(FRACTIONS), draw(allowed(FRICTION)), draw(st.none() | allowed(THRESHOLD)),
        draw(st.integers(1, 5)),
    )  # fmt: skip
    world = World(contacts=contacts)
    n = draw(st.integers(2, 5))
    masses = [1.0] + [draw(allowed(Mass.FIELDS["kg"])) for _ in range(n - 1)]  # (a rod's end)
    ids = world.spawn_particles(
        np.array([draw(allowed(Position.FIELD)) for _ in range(n)]),
        np.array([draw(allowed(Velocity.FIELD)) for _ in range(n)]),
        np.array(masses),
        dampings=draw(allowed(Damping.FIELDS["keep_per_second"])),
        drags=(draw(allowed(Drag.FIELDS["k1"])), draw(allowed(Drag.FIELDS["k2"]))),
        radii=np.array([draw(allowed(Radius.FIELDS["metres"])) for _ in range(n)]),
    )
    for kind in (Anchor, Buoyancy):
        values = {name: draw(allowed(f)) for name, f in kind.FIELDS.items()}
        world.add_component(int(ids[1]), kind(**values))
    spring = {name: draw(allowed(Spring.FIELDS[name])) for name in ("stiffness", "rest_length")}
    world.connect(int(ids[0]), int(ids[1]), **spring, bungee=draw(st.booleans()))
    world.plane(draw(DIRECTIONS), draw(allowed(OFFSET)), draw(FRACTIONS), draw(allowed(FRICTION)))
    world.rod(int(ids[0]), point=draw(allowed(POINT)), length=draw(allowed(LENGTH)))
    world.cable(int(ids[0]), int(ids[1]), length=draw(allowed(LENGTH)), restitution=draw(FRACTIONS))
    emitter = {name: draw(allowed(f)) for name, f in Emitter.FIELDS.items() if name != "direction"}
    payload = {name: draw(allowed(f)) for name, f in Payload.FIELDS.items()}
    world.spawn(Emitter(**emitter, direction=draw(DIRECTIONS), payload=Payload(**payload)))
    return world


@SETTINGS
@given(extreme_worlds())
def test_every_value_the_api_takes_a_scene_writes_and_reads_back_exactly(world):
    text = world.to_scene()
    again = World.from_scene_text(text).to_scene()
    assert exact(tomllib.loads(again)) == exact(tomllib.loads(text))


def exact(data: dict[str, Any]) -> str:
    """Scene data as comparable text, every float by its bits; a damping of 1 (keep all: what a
    particle without one does) dropped, as a scene's world does not make it."""
    for entry in data.get("particles", []):
        if entry.get("damping") == 1.0:
            del entry["damping"]
    return repr(_bits(data))


def _bits(value: Any) -> Any:
    if isinstance(value, float):
        return ("float", struct.pack("<d", value).hex())
    if isinstance(value, dict):
        return {k: _bits(v) for k, v in value.items()}
    if isinstance(value, list):
        return [_bits(v) for v in value]
    return value


@st.composite
def moderate_worlds(draw: st.DrawFn) -> World:
    """A small world of springs, anchors, drag, damping, planes, rods and cables that stays
    finite for a few steps."""
    world = World(gravity=(0.0, 0.0, draw(moderate(-20.0, 0.0))), contacts=ContactSettings(
        draw(FRACTIONS), draw(moderate(0.0, 2.0)), None, draw(st.integers(1, 4))))  # fmt: skip
    n = draw(st.integers(2, 6))
    coordinate = moderate(-1.0, 1.0)
    ids = world.spawn_particles(
        np.array([[draw(coordinate) for _ in range(3)] for _ in range(n)]),
        np.array([[draw(coordinate) for _ in range(3)] for _ in range(n)]),
        np.array([draw(st.sampled_from([math.inf, 0.5, 1.0]) | moderate(0.1, 5.0))
                  for _ in range(n)]),
        dampings=draw(moderate(0.5, 1.0)),
        drags=(draw(moderate(0.0, 0.1)), draw(moderate(0.0, 0.1))),
        radii=np.array([draw(moderate(0.0, 0.2)) for _ in range(n)]),
    )  # fmt: skip
    world.add_component(int(ids[-1]), Anchor((0.0, 0.0, 1.0), draw(moderate(0.0, 50.0))))
    world.connect(int(ids[0]), int(ids[1]), draw(moderate(0.0, 50.0)))
    world.plane((0.0, 0.0, 1.0), -2.0, draw(FRACTIONS), draw(moderate(0.0, 1.0)))
    free = [int(e) for e, m in zip(ids, world.view.columns.mass, strict=True) if m < math.inf]
    if free:
        world.rod(free[0], point=(0.0, 0.0, 2.0))
    return world


def same_bits(a: World, b: World) -> bool:
    return (
        a.positions.tobytes() == b.positions.tobytes()
        and a.velocities.tobytes() == b.velocities.tobytes()
    )


@SETTINGS
@given(moderate_worlds(), st.integers(1, 20))
def test_a_world_composed_in_code_and_its_scene_step_to_the_same_bits(world, steps):
    copy = World.from_scene_text(world.to_scene(dt=0.01))
    assert same_bits(world, copy)
    outcomes = []
    for w in (world, copy):
        try:
            w.run(steps, 0.01)
            outcomes.append(None)
        except BlowUpError as error:  # the same blow-up, if any: same frame, same particle
            outcomes.append(str(error))
    assert outcomes[0] == outcomes[1]
    assert same_bits(world, copy)


# --- the same reason -----------------------------------------------------------------------------

BASE = {
    "particles": [
        {"name": "a", "position": [0.0, 0.0, 0.0], "mass": 1.0},
        {"name": "b", "position": [1.0, 0.0, 0.0], "mass": 1.0},
    ]
}
EMITTER = {"name": "jet", "position": [0.0, 0.0, 0.0], "rate": 1.0, "speed": [1.0, 2.0],
           "spread": 0.1, "lifetime": 1.0, "mass": 0.1}  # fmt: skip
PAYLOAD = {"count": 2, "speed": [1.0, 2.0], "lifetime": 1.0, "mass": 0.1}
EMIT = {k: v for k, v in EMITTER.items() if k != "name"}


def particle(**changes: Any) -> dict[str, Any]:
    return {**BASE, "particles": [{**BASE["particles"][0], **changes}, BASE["particles"][1]]}


def with_table(key: str, entry: dict[str, Any]) -> dict[str, Any]:
    return {**BASE, key: [entry]}


Case = tuple[Callable[[Any], dict[str, Any]], Callable[[Any], Any], str]
SCALAR_CASES: dict[str, Case] = {
    # key: (the scene holding value v, the API call with v, the scene key's entry prefix)
    "mass": (lambda v: particle(mass=v), Mass, "particles[0] (a): mass"),
    "damping": (lambda v: particle(damping=v), Damping, "particles[0] (a): damping"),
    "radius": (lambda v: particle(radius=v), Radius, "particles[0] (a): radius"),
    "anchor stiffness": (lambda v: particle(anchor={"point": [0.0, 0.0, 1.0], "stiffness": v}),
                         lambda v: Anchor((0.0, 0.0, 1.0), v), "particles[0] (a) anchor: stiffness"),
    "anchor rest_length": (
        lambda v: particle(anchor={"point": [0, 0, 1], "stiffness": 1.0, "rest_length": v}),
        lambda v: Anchor((0.0, 0.0, 1.0), 1.0, v), "particles[0] (a) anchor: rest_length"),
    "buoyancy volume": (lambda v: particle(buoyancy={"volume": v, "max_depth": 0.1}),
                        lambda v: Buoyancy(v, 0.1), "particles[0] (a) buoyancy: volume"),
    "buoyancy max_depth": (lambda v: particle(buoyancy={"volume": 1.0, "max_depth": v}),
                           lambda v: Buoyancy(1.0, v), "particles[0] (a) buoyancy: max_depth"),
    "buoyancy liquid_height": (
        lambda v: particle(buoyancy={"volume": 1.0, "max_depth": 0.1, "liquid_height": v}),
        lambda v: Buoyancy(1.0, 0.1, v), "particles[0] (a) buoyancy: liquid_height"),
    "drag k1": (lambda v: particle(drag={"k1": v}), lambda v: Drag(k1=v), "particles[0] (a) drag: k1"),
    "drag k2": (lambda v: particle(drag={"k2": v}), lambda v: Drag(k2=v), "particles[0] (a) drag: k2"),
    "spring stiffness": (
        lambda v: {**BASE, "springs": [{"a": "a", "b": "b", "stiffness": v, "rest_length": 1.0}]},
        lambda v: connect(v, 1.0),
        "springs[0]: stiffness"),
    "spring rest_length": (
        lambda v: {**BASE, "springs": [{"a": "a", "b": "b", "stiffness": 1.0, "rest_length": v}]},
        lambda v: connect(1.0, v), "springs[0]: rest_length"),
    "plane offset": (lambda v: with_table("planes", {"normal": [0, 0, 1], "offset": v}),
                     lambda v: Plane((0.0, 0.0, 1.0), v), "planes[0]: offset"),
    "plane restitution": (lambda v: with_table("planes", {"normal": [0, 0, 1], "restitution": v}),
                          lambda v: Plane((0.0, 0.0, 1.0), restitution=v),
                          "planes[0]: restitution"),
    "plane friction": (lambda v: with_table("planes", {"normal": [0, 0, 1], "friction": v}),
                       lambda v: Plane((0.0, 0.0, 1.0), friction=v), "planes[0]: friction"),
    "rod length": (lambda v: with_table("rods", {"a": "a", "b": "b", "length": v}),
                   lambda v: Rod(1, 2, length=v), "rods[0]: length"),
    "cable restitution": (
        lambda v: with_table("cables", {"a": "a", "b": "b", "restitution": v}),
        lambda v: Cable(1, 2, length=1.0, restitution=v), "cables[0]: restitution"),
    "contacts restitution": (lambda v: {**BASE, "contacts": {"restitution": v}},
                             lambda v: ContactSettings(restitution=v), "[contacts]: restitution"),
    "contacts friction": (lambda v: {**BASE, "contacts": {"friction": v}},
                          lambda v: ContactSettings(friction=v), "[contacts]: friction"),
    "contacts restitution_threshold": (
        lambda v: {**BASE, "contacts": {"restitution_threshold": v}},
        lambda v: ContactSettings(restitution_threshold=v), "[contacts]: restitution_threshold"),
    "emitter rate": (lambda v: {**BASE, "emitters": [{**EMITTER, "rate": v}]},
                     lambda v: Emitter(**{**EMIT, "rate": v}), "emitters[0] (jet): rate"),
    "emitter spread": (lambda v: {**BASE, "emitters": [{**EMITTER, "spread": v}]},
                       lambda v: Emitter(**{**EMIT, "spread": v}), "emitters[0] (jet): spread"),
    "emitter lifetime": (lambda v: {**BASE, "emitters": [{**EMITTER, "lifetime": v}]},
                         lambda v: Emitter(**{**EMIT, "lifetime": v}),
                         "emitters[0] (jet): lifetime"),
    "emitter mass": (lambda v: {**BASE, "emitters": [{**EMITTER, "mass": v}]},
                     lambda v: Emitter(**{**EMIT, "mass": v}), "emitters[0] (jet): mass"),
    "payload mass": (
        lambda v: {**BASE, "emitters": [{**EMITTER, "payload": {**PAYLOAD, "mass": v}}]},
        lambda v: Payload(**{**PAYLOAD, "mass": v}), "emitters[0] (jet) payload: mass"),
    "payload lifetime": (
        lambda v: {**BASE, "emitters": [{**EMITTER, "payload": {**PAYLOAD, "lifetime": v}}]},
        lambda v: Payload(**{**PAYLOAD, "lifetime": v}), "emitters[0] (jet) payload: lifetime"),
    # The world's own settings: World(...) and its setters check them as the scene does.
    "world G": (lambda v: {**BASE, "pairwise_gravity": {"G": v}},
                lambda v: World(gravitational_constant=v), "[pairwise_gravity]: G"),
    "world softening": (lambda v: {**BASE, "pairwise_gravity": {"softening": v}},
                        lambda v: setattr(World(), "softening", v), "[pairwise_gravity]: softening"),
}  # fmt: skip
INTEGER_CASES: dict[str, Case] = {
    "contacts iterations": (lambda v: {**BASE, "contacts": {"iterations": v}},
                            lambda v: ContactSettings(iterations=v), "[contacts]: iterations"),
    "emitter seed": (lambda v: {**BASE, "emitters": [{**EMITTER, "seed": v}]},
                     lambda v: Emitter(**{**EMIT, "seed": v}), "emitters[0] (jet): seed"),
    "payload count": (
        lambda v: {**BASE, "emitters": [{**EMITTER, "payload": {**PAYLOAD, "count": v}}]},
        lambda v: Payload(**{**PAYLOAD, "count": v}), "emitters[0] (jet) payload: count"),
}  # fmt: skip
VECTOR_CASES: dict[str, Case] = {
    "position": (lambda v: particle(position=v), Position, "particles[0] (a): position"),
    "velocity": (lambda v: particle(velocity=v), Velocity, "particles[0] (a): velocity"),
    "anchor point": (lambda v: particle(anchor={"point": v, "stiffness": 1.0}),
                     lambda v: Anchor(v, 1.0), "particles[0] (a) anchor: point"),
    "plane normal": (lambda v: with_table("planes", {"normal": v}), Plane, "planes[0]: normal"),
    "rod point": (lambda v: with_table("rods", {"a": "a", "point": v, "length": 1.0}),
                  lambda v: Rod(1, point=v, length=1.0), "rods[0]: point"),
    "emitter position": (lambda v: {**BASE, "emitters": [{**EMITTER, "position": v}]},
                         lambda v: Emitter(**{**EMIT, "position": v}),
                         "emitters[0] (jet): position"),
    "emitter direction": (lambda v: {**BASE, "emitters": [{**EMITTER, "direction": v}]},
                          lambda v: Emitter(**EMIT, direction=v), "emitters[0] (jet): direction"),
    "world gravity": (lambda v: {**BASE, "world": {"gravity": v}}, lambda v: World(gravity=v),
                      "[world]: gravity"),
}  # fmt: skip
PAIR_CASES: dict[str, Case] = {
    "emitter speed": (lambda v: {**BASE, "emitters": [{**EMITTER, "speed": v}]},
                      lambda v: Emitter(**{**EMIT, "speed": v}), "emitters[0] (jet): speed"),
    "payload speed": (
        lambda v: {**BASE, "emitters": [{**EMITTER, "payload": {**PAYLOAD, "speed": v}}]},
        lambda v: Payload(**{**PAYLOAD, "speed": v}), "emitters[0] (jet) payload: speed"),
}  # fmt: skip


def connect(stiffness: Any, rest_length: Any) -> int:
    """A spring between two particles of a world of their own."""
    world = World()
    a, b = world.spawn_particle((0, 0, 0)), world.spawn_particle((1, 0, 0))
    return world.connect(a, b, stiffness, rest_length)


# Any number TOML can hold: floats of every magnitude and sign, nan, inf, the edges of the
# fields' bounds, and integers of any size.
EDGES = [0.0, -0.0, 1.0, math.pi, 3.2, 5e-324, 5.5e-309, 5.6e-309, 1e-310, 3.4e38, 3.5e38,
         1.6e116, 1.7e116, 1e300, math.inf, -math.inf, math.nan]  # fmt: skip
NUMBERS = (
    st.floats(allow_nan=True, allow_infinity=True)
    | st.sampled_from(EDGES + [-e for e in EDGES])
    | st.integers(-(2**70), 2**70)
    | st.integers(10**300, 10**400)
)
INTEGERS = st.integers(-(2**65), 2**65) | st.sampled_from([0, 1, -1, 2**63 - 1, 2**63, -(2**63)])


def scene_reason(data: dict[str, Any], prefix: str) -> str | None:
    """Why the scene of ``data`` is refused (the message after ``s.toml: prefix: ``, which it
    must start with), None if it is accepted."""
    head = f"s.toml: {prefix}: "
    try:
        parse_scene(tomli_w.dumps(data), "s.toml")
    except SceneError as error:
        assert str(error).startswith(head), (str(error), head)
        return str(error)[len(head) :]
    return None


def api_reason(call: Callable[[Any], Any], value: Any) -> str | None:
    """Why the API refuses ``value``, None if it takes it."""
    try:
        call(value)
    except FieldError as error:
        return error.reason
    return None


def check_same_reason(case: Case, value: Any) -> None:
    scene, call, prefix = case
    expected = scene_reason(scene(value), prefix)
    assert api_reason(call, value) == expected, (prefix, value, expected)


@SETTINGS
@given(st.sampled_from(sorted(SCALAR_CASES)), NUMBERS)
def test_a_number_the_scene_refuses_the_api_refuses_for_the_same_reason(key, value):
    check_same_reason(SCALAR_CASES[key], value)


@SETTINGS
@given(st.sampled_from(sorted(INTEGER_CASES)), INTEGERS)
def test_an_integer_the_scene_refuses_the_api_refuses_for_the_same_reason(key, value):
    check_same_reason(INTEGER_CASES[key], value)


@SETTINGS
@given(st.sampled_from(sorted(VECTOR_CASES)), st.lists(NUMBERS, min_size=3, max_size=3))
def test_a_vector_the_scene_refuses_the_api_refuses_for_the_same_reason(key, value):
    check_same_reason(VECTOR_CASES[key], value)


@SETTINGS
@given(st.sampled_from(sorted(PAIR_CASES)), st.lists(NUMBERS, min_size=2, max_size=2))
def test_a_speed_range_the_scene_refuses_the_api_refuses_for_the_same_reason(key, value):
    check_same_reason(PAIR_CASES[key], value)


@pytest.mark.parametrize("key", sorted(SCALAR_CASES))
def test_the_edge_values_of_every_number_agree(key):
    """The edges hypothesis might not draw, each case in turn: subnormal masses, float32's
    limit, the largest buoy, pi, integers beyond float64."""
    for value in [*EDGES, *[-e for e in EDGES], 10**400, -(10**400), 2**70]:
        check_same_reason(SCALAR_CASES[key], value)


def test_bulk_calls_refuse_what_single_calls_refuse_with_the_same_reason():
    """spawn_particles, add_many and connect_many check through the same fields, and name the
    keyword and the index of the first bad entity."""
    world = World()
    good = np.zeros((3, 3))
    cases = [
        (lambda: world.spawn_particles(good, masses=[1.0, 1e-310, 1.0]), "masses[1]", Mass, 1e-310),
        (lambda: world.spawn_particles(good, dampings=[1.0, 1.0, 0.0]), "dampings[2]", Damping, 0.0),
        (lambda: world.spawn_particles(good, radii=[-1.0, 0.0, 0.0]), "radii[0]", Radius, -1.0),
        (lambda: world.spawn_particles([[0, 0, 0], [0, 0, 4e38]]), "positions[1]", Position,
         (0, 0, 4e38)),
    ]  # fmt: skip
    for call, what, kind, value in cases:
        with pytest.raises(FieldError) as bulk:
            call()
        with pytest.raises(FieldError) as single:
            kind(value)
        assert (bulk.value.what, bulk.value.reason) == (what, single.value.reason)
    ids = world.spawn_particles(good)
    with pytest.raises(FieldError, match=r"^Anchor\.point\[2\]: must be within \+-3\.4e\+38 each"):
        world.add_many(ids, Anchor, {"point": [[0, 0, 0], [0, 0, 0], [1e39, 0, 0]], "stiffness": 1})
    with pytest.raises(FieldError, match=r"^Spring\.stiffness\[1\]: must be >= 0, got -1\.0$"):
        world.connect_many(ids[:2], ids[1:], [1.0, -1.0])
    assert world.particle_count() == 3  # nothing half-made


def test_the_world_settings_are_checked_where_the_scene_checks_them():
    """World(...) and its setters refuse what a scene's [world] and [pairwise_gravity] refuse
    (once accepted: a negative G, a NaN softening, an infinite gravity), naming the keyword, and
    leave the world as it was."""
    for call, message in [
        (lambda: World(gravitational_constant=-1), "gravitational_constant: must be >= 0, got -1.0"),
        (lambda: World(softening=math.nan), "softening: must be finite, got nan"),
        (lambda: World(gravity=(0.0, 0.0, -math.inf)), "gravity: must be finite, got [0.0, 0.0, -inf]"),
    ]:  # fmt: skip
        with pytest.raises(FieldError) as error:
            call()
        assert str(error.value) == message
    world = World(gravitational_constant=2.0, softening=0.5)
    for name, bad in [
        ("gravitational_constant", -1e-300),
        ("softening", -1.0),
        ("gravity", [0, 0, math.nan]),
    ]:
        with pytest.raises(FieldError):
            setattr(world, name, bad)
    assert (world.gravitational_constant, world.softening) == (2.0, 0.5)
    assert world.gravity.tolist() == [0.0, 0.0, -9.807]


@SETTINGS
@given(allowed(world_settings.GRAVITY), allowed(world_settings.GRAVITATIONAL_CONSTANT),
       allowed(world_settings.SOFTENING))  # fmt: skip
def test_every_world_setting_the_api_takes_a_scene_reads_back_exactly(gravity, g, softening):
    world = World(gravity=gravity, gravitational_constant=g, softening=softening)
    again = World.from_scene_text(world.to_scene())
    got = (*again.gravity.tolist(), again.gravitational_constant, again.softening)
    assert _bits(list(got)) == _bits([*map(float, gravity), float(g), float(softening)])
