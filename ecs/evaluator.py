"""The force evaluator: the clear and force stages as a function of any state.

Integrators call it at the states they need (RK4's stages, Verlet's end of step); the world calls
it once a step at the current state. It counts its evaluations, folds the constant forces
(uniform gravity) into the clear stage, and decides whether a world's per-row passes may run in
row halves on two threads (see :mod:`motes.ecs.parallel`).
"""

from __future__ import annotations

from typing import Any

import numpy as np

from motes.ecs.columns import State
from motes.ecs.governor import ThreadGovernor
from motes.ecs.parallel import PARALLEL_MIN_PARTICLES, copy_parallel, threads_pay, zero_parallel


class Evaluator:
    """``evaluator(state, out)`` clears ``out`` (float64 (N, 3), N) and sums every active model
    at ``state``. ``evaluations`` counts calls, the force stage's own included."""

    def __init__(
        self,
        clear_systems: list[Any],
        models: list[Any],
        count: int,
        governor: ThreadGovernor | None = None,
        base: np.ndarray | None = None,
    ) -> None:
        self.clear_systems = clear_systems
        self.all_models = models
        # Models whose force never changes (uniform gravity: ``constant = True``) are summed by
        # the world into ``base`` (float64 (N, 3), N), row by row as rows change; the clear stage
        # then starts from it instead of zero: one pass over the accumulator instead of two, the
        # whole cost of a step for free particles. User systems of the force stage need only
        # ``accumulate``: the rest is optional.
        self.models = [m for m in models if not getattr(m, "constant", False)]
        self.base = base
        only_zeroing = all(getattr(s, "zeroes_forces", False) for s in clear_systems)
        self.start_from_base = self.base is not None and only_zeroing
        split = count >= PARALLEL_MIN_PARTICLES or any(
            getattr(m, "splits_rows", False) for m in models
        )
        self.splits_rows = split and threads_pay()
        """Whether the per-row passes of a step may run in halves on two threads (see
        :mod:`motes.ecs.parallel`); then ``governor`` chooses, window by window, whether they do. A
        world hands its governor on from one rebuild to the next, so what it learnt and a pin
        last."""
        self.governor = (governor or ThreadGovernor()) if self.splits_rows else None
        for model in models:
            if getattr(model, "splits_rows", False):
                model.governor = self.governor
        self.only_zeroing = only_zeroing
        self.evaluations = 0

    def __call__(self, state: State, out: np.ndarray) -> None:
        self.evaluations += 1
        self.clear(out)
        for model in self.models:
            model.accumulate(state.position, state.velocity, out)

    @property
    def threads(self) -> bool:
        """Whether this step runs the row halves on two threads; integrators read it to choose
        their update loop. Either way gives the same bits."""
        return self.governor is not None and self.governor.threads

    def clear(self, out: np.ndarray) -> None:
        """The clear stage: ``out`` = the constant forces (zero without any)."""
        threads = self.threads
        if self.start_from_base:
            assert self.base is not None
            if threads:
                copy_parallel(self.base, out)
            else:
                np.copyto(out, self.base)
            return
        if threads and self.only_zeroing:
            zero_parallel(out)
        else:
            for system in self.clear_systems:
                system.clear(out)
        if self.base is not None:
            out += self.base

    def add_differential(self, state: State, dx: np.ndarray, out: np.ndarray) -> None:
        """Add (df/dx) dx of every model that has a differential into ``out``."""
        for model in self.models:
            if getattr(model, "has_differential", False):
                model.add_differential(state.position, dx, out)

    @property
    def velocity_dependent(self) -> bool:
        """Whether some active model's force depends on velocity."""
        return any(getattr(m, "velocity_dependent", False) for m in self.all_models)
