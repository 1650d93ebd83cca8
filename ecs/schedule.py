"""The stages of a frame and the schedule that orders systems into them.

A step is a fixed sequence of named stages; each stage must be complete before the next starts:

1. ``clear``     zero the force accumulators
2. ``force``     every active force model adds its force, at the current state
3. ``integrate`` the integrator advances the state by dt (then post-step systems such as damping)
4. ``constrain`` contacts and hard constraints project the new state (after damping), so what
                 is recorded satisfies them
5. ``record``    observers (the Rerun recorder) look at the new state

Systems declare their stage and an ``order`` within it. The schedule sorts by (stage, order, name)
and never by registration order, so registering the same systems in any order gives the same
floating-point summation order and therefore the same result, bit for bit.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from enum import IntEnum
from typing import Protocol


class Stage(IntEnum):
    """The stages of a frame, in the order they run."""

    CLEAR = 0
    FORCE = 1
    INTEGRATE = 2
    CONSTRAIN = 3
    RECORD = 4

    @property
    def label(self) -> str:
        """Lower-case stage name: ``clear``, ``force``, ``integrate``, ``constrain``, ``record``."""
        return self.name.lower()


class System(Protocol):
    """Anything the schedule can order: a name, a stage and an order within the stage."""

    @property
    def name(self) -> str: ...

    @property
    def stage(self) -> Stage: ...

    @property
    def order(self) -> int: ...


class Schedule:
    """Systems sorted by (stage, order, name); names are unique."""

    def __init__(self, systems: Iterable[System] = ()) -> None:
        self._systems: list[System] = []
        for system in systems:
            self.add(system)

    def add(self, system: System) -> None:
        """Insert ``system`` at its place; raise ``ValueError`` if its name is taken."""
        if any(s.name == system.name for s in self._systems):
            raise ValueError(f"a system named {system.name!r} is already scheduled")
        self._systems.append(system)
        self._systems.sort(key=lambda s: (int(s.stage), s.order, s.name))

    def remove(self, name: str) -> System:
        """Take the system called ``name`` out of the schedule and return it."""
        for index, system in enumerate(self._systems):
            if system.name == name:
                return self._systems.pop(index)
        raise KeyError(name)

    def stage(self, stage: Stage) -> list[System]:
        """The systems of one stage, in run order."""
        return [s for s in self._systems if s.stage == stage]

    def __iter__(self) -> Iterator[System]:
        return iter(self._systems)

    def __len__(self) -> int:
        return len(self._systems)

    def describe(self) -> list[str]:
        """One line per system: ``stage: name``, in run order."""
        return [f"{s.stage.label}: {s.name}" for s in self._systems]
