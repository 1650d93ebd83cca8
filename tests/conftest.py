"""Shared fixtures: esper keeps worlds in module globals, so every test starts from a clean slate."""

from __future__ import annotations

import esper
import pytest

import ecs  # noqa: F401  (registers the built-in systems)


@pytest.fixture(autouse=True)
def fresh_esper():
    """Reset esper's global state before and after each test."""
    _reset()
    yield
    _reset()


def _reset() -> None:
    esper.switch_world("default")
    esper.clear_database()
    for name in esper.list_worlds():
        if name != "default":
            esper.delete_world(name)


@pytest.fixture(autouse=True, scope="session")
def rerun_strict_mode():
    """Bad data given to Rerun raises in tests instead of only warning."""
    import rerun as rr

    rr.set_strict_mode(True)
    yield
