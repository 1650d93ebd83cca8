"""The one private use of esper: if esper's layout changes, these fail loudly (see
``motes/ecs/esper_access.py``), and the world falls back to switching worlds."""

from __future__ import annotations

import esper

from motes.components import Mass, Position
from motes.ecs import World
from motes.ecs.esper_access import UNKNOWN, cached_query


def test_reads_the_query_cache_of_an_inactive_world():
    esper.switch_world("probe-a")
    esper.create_entity(Position(0, 0, 0), Mass(1.0))
    cached = esper.get_component(Position)  # fills esper's query cache
    esper.switch_world("default")
    found = cached_query("probe-a", Position)
    assert found is not UNKNOWN, "esper's private layout changed: update esper_access.py"
    assert found is cached
    esper.switch_world("probe-a")
    esper.create_entity(Position(1, 0, 0), Mass(1.0))  # a structural change dirties the cache
    esper.switch_world("default")
    assert cached_query("probe-a", Position) is None


def test_an_unknown_world_is_unknown_not_an_error():
    assert cached_query("no-such-world", Position) is UNKNOWN


def test_a_world_notices_changes_made_while_another_world_is_current():
    world = World()
    world.spawn(Position(0, 0, 0), Mass(1.0))
    world.step(0.01)
    other = World()
    other.spawn(Position(0, 0, 0), Mass(1.0))
    other.step(0.01)  # leaves esper's current world as it found it: world is inactive
    with world._esper():
        esper.create_entity(Position(5, 0, 0), Mass(1.0))  # behind the facade's back
    world.step(0.01)
    assert world.particle_count() == 2
