"""What each system of a world costs per step, measured on the world itself.

:meth:`motes.ecs.view.View.profile` runs a few steps with every system replaced, in the
world's own lists, by a stand-in that times the method the step calls (``accumulate``, ``step``,
``advance``, ``observe``) and passes everything else through; the clear stage is timed by a
stand-in for the force evaluator. The world is stepped for real: profile a copy when the run
that follows must not see those steps.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from motes.ecs.columns import State


@dataclass
class SystemCost:
    """One scheduled system: its stage, name, what it acts on and its cost per step (s)."""

    stage: str
    name: str
    description: str
    seconds: float = 0.0


class Timed:
    """Stands in for ``system``, timing calls of its method ``method`` into ``cost``."""

    def __init__(self, system: Any, method: str, cost: SystemCost) -> None:
        self._system = system
        self._cost = cost
        inner: Callable[..., Any] = getattr(system, method)

        def timed(*args: Any) -> Any:
            started = time.perf_counter()
            result = inner(*args)
            cost.seconds += time.perf_counter() - started
            return result

        setattr(self, method, timed)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._system, name)


class TimedEvaluator:
    """Stands in for a force evaluator, timing its clear stage into ``cost``; its force models
    are timed by their own :class:`Timed` stand-ins."""

    def __init__(self, evaluator: Any, models: list[Any], cost: SystemCost) -> None:
        self._evaluator = evaluator
        self._models = models
        self._cost = cost

    def __call__(self, state: State, out: np.ndarray) -> None:
        self._evaluator.evaluations += 1
        started = time.perf_counter()
        self._evaluator.clear(out)
        self._cost.seconds += time.perf_counter() - started
        for model in self._models:
            model.accumulate(state.position, state.velocity, out)

    def __getattr__(self, name: str) -> Any:
        return getattr(self._evaluator, name)
