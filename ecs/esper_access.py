"""The one place motes reads a private part of esper, behind a function with a fallback.

A world checks before each step whether esper's entities or components changed. esper hands
back the same cached list from ``get_component`` until any structural change, so comparing that
list's identity with the one of the last rebuild answers it; but reading it needs the world to
be esper's current one, and switching worlds twice costs half of a small world's step. esper
3.9 keeps an inactive world's state in a tuple of ``esper._context_map`` (index 4 the query
cache, index 8 its dirty flag); :func:`cached_query` reads it there and says when it cannot.
``tests/unit/test_esper_access.py`` fails loudly if esper's layout changes.
"""

from __future__ import annotations

from typing import Any

import esper

UNKNOWN = object()
"""Returned by :func:`cached_query` when esper's private layout is not the one expected."""


def cached_query(world_name: str, component_type: type) -> Any:
    """The list esper caches for ``get_component(component_type)`` in the inactive world
    ``world_name``; None if that query is not cached or the cache is dirty; :data:`UNKNOWN` if
    esper's private layout is not the expected one (then switch worlds and ask esper)."""
    saved = getattr(esper, "_context_map", {}).get(world_name)
    if saved is None or len(saved) != 11 or not isinstance(saved[4], dict):
        return UNKNOWN
    if saved[8]:
        return None
    return saved[4].get(component_type)
