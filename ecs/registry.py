"""Names to classes: the systems a world builds by itself, and the integrators chosen by name.

The core registers nothing itself. Packages that provide systems declare an entry point in the
group ``motes.systems`` (motes' own: ``builtin = "motes.systems"``); the first lookup loads every
such entry point once, and importing each registers its classes with :func:`register_system` and
:func:`register_integrator`. A third-party package adds a force model or an integrator the same
way, or calls the two functions directly.
"""

from __future__ import annotations

from importlib.metadata import entry_points
from typing import Any, TypeVar

from motes.ecs.contracts import Integrator

ENTRY_POINT_GROUP = "motes.systems"
FRONT_END_GROUP = "motes.front_ends"
"""Entry points that register what :class:`~motes.ecs.world.World` hands to the front-ends
(``record``, ``to_scene``, ``from_scene``): the core names them, a front-end provides them."""

AutoSystem = Any
"""A class with ``name``, ``stage``, ``order``, a ``wanted(view)`` classmethod and an
``__init__(view)`` (``view``: the world's :class:`~motes.ecs.contracts.WorldView`): a force
model, a post-step system, a clear or record stage system."""

_SYSTEMS: dict[str, AutoSystem] = {}
_INTEGRATORS: dict[str, type[Integrator]] = {}
_loaded = False
_FRONT_ENDS: dict[str, Any] = {}
_front_ends_loaded = False

S = TypeVar("S")
I = TypeVar("I", bound=type[Integrator])  # noqa: E741


def register_system(cls: S) -> S:
    """Class decorator: every world schedules ``cls`` when ``cls.wanted(view)`` is true."""
    _SYSTEMS[cls.name] = cls  # type: ignore[attr-defined]
    return cls


def register_integrator(cls: I) -> I:
    """Class decorator: make an integrator selectable by ``cls.name``."""
    _INTEGRATORS[cls.name] = cls
    return cls


def load_plugins() -> None:
    """Import every ``motes.systems`` entry point, once per process, in entry-point name order."""
    global _loaded
    if _loaded:
        return
    _loaded = True
    for point in sorted(entry_points(group=ENTRY_POINT_GROUP), key=lambda p: p.name):
        point.load()


def register_front_end(name: str, function: Any) -> None:
    """Provide the front-end function a world method delegates to (``record``, ...)."""
    _FRONT_ENDS[name] = function


def front_end(name: str) -> Any:
    """The function registered as ``name`` by a ``motes.front_ends`` entry point (loaded once,
    on first use); ``LookupError`` if none provides it."""
    global _front_ends_loaded
    if not _front_ends_loaded:
        _front_ends_loaded = True
        for point in sorted(entry_points(group=FRONT_END_GROUP), key=lambda p: p.name):
            point.load()
    try:
        return _FRONT_ENDS[name]
    except KeyError:
        raise LookupError(
            f"no front-end provides {name!r} (is motes installed? its front-ends register "
            f"through the {FRONT_END_GROUP!r} entry point)"
        ) from None


def systems() -> dict[str, AutoSystem]:
    """The registered automatic systems, by name."""
    load_plugins()
    return _SYSTEMS


def integrators() -> dict[str, type[Integrator]]:
    """The registered integrators, by name."""
    load_plugins()
    return _INTEGRATORS


def integrator_class(name: str) -> type[Integrator]:
    """The integrator registered as ``name``; ``ValueError`` listing the known ones otherwise."""
    known = integrators()
    try:
        return known[name]
    except KeyError:
        if not known:
            raise ValueError(
                f"unknown integrator {name!r}: no integrator is registered (is motes installed? "
                f"its systems register through the {ENTRY_POINT_GROUP!r} entry point)"
            ) from None
        names = ", ".join(sorted(known))
        raise ValueError(f"unknown integrator {name!r} (known: {names})") from None
