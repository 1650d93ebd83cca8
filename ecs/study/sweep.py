"""The study's runs: every registered integrator on every reference problem, over a dt sweep.

Each problem of :mod:`motes.ecs.study.problems` runs with every integrator over a sweep of
timesteps, halving dt from the problem's coarsest step. A run's error is the largest distance (m)
between its observable and the analytic answer (or a converged reference); its cost is the number
of force evaluations (``World.force_evaluations``, the integrators' extra stages included) and its
wall time. :mod:`motes.ecs.study.report` analyses and writes the result.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field

import numpy as np

from motes.ecs.errors import BlowUpError
from motes.ecs.registry import integrators
from motes.ecs.study.price import EnergyDrift, StepCost, price
from motes.ecs.study.problems import Problem, problems

CSV_COLUMNS = ("problem", "integrator", "dt", "error", "seconds", "force_evaluations")
WINDOW = (1e-10, 1e-2)
"""m: errors in this range are above rounding and in the asymptotic regime."""
STUDY_ORDER = ("explicit-euler", "semi-implicit-euler", "velocity-verlet", "rk4", "implicit-euler")
"""How the report lists the built-in integrators (by accuracy); others follow by name."""
REFERENCE_TOLERANCE = 1e-12
"""m: a fine-step reference is converged when halving its step changes it by less than this."""
REFERENCE_FIRST_STEPS = 4096
REFERENCE_MAX_STEPS = 2**18

Progress = Callable[[str], None]


@dataclass(frozen=True)
class StudyRow:
    """One run: ``dt`` s, ``error`` m, ``seconds`` of wall time, force-stage evaluations."""

    problem: str
    integrator: str
    dt: float
    error: float
    seconds: float
    force_evaluations: int


@dataclass(frozen=True)
class Sweep:
    """When a timestep sweep stops: after at least ``min_runs`` runs, once an error falls below
    ``stop_below`` (m, rounding is near), or before a run would take more than ``max_steps`` steps.
    """

    min_runs: int
    stop_below: float
    max_steps: int


QUICK_SWEEP = Sweep(min_runs=4, stop_below=WINDOW[0], max_steps=2**14)
FULL_SWEEP = Sweep(min_runs=4, stop_below=WINDOW[0], max_steps=2**18)


@dataclass(frozen=True)
class StudyResult:
    """The rows of a study with what the report needs to describe them."""

    quick: bool
    rows: list[StudyRow]
    problems: list[Problem]
    integrators: list[str]
    notes: dict[str, str]
    """Per problem: how its reference was made (fine-step references only)."""
    seconds: float
    drifts: list[EnergyDrift] = field(default_factory=list)
    """Energy change per period on the oscillator (see :mod:`motes.ecs.study.price`)."""
    costs: list[StepCost] = field(default_factory=list)
    """Wall time per step on the cloth (see :mod:`motes.ecs.study.price`)."""


# --- running ------------------------------------------------------------------------------------


def integrator_names() -> list[str]:
    """Registered integrators: the built-in ones in order of accuracy, then any others by name."""
    registered = integrators()
    known = [name for name in STUDY_ORDER if name in registered]
    return known + sorted(set(registered) - set(known))


def timed_run(problem: Problem, integrator: str, steps: int) -> tuple[np.ndarray, float, int]:
    """Run ``problem`` for ``steps`` steps: (observable m, wall seconds, force evaluations).

    The world is built before the clock starts. A run that blows up observes NaN.
    """
    world = problem.build(integrator)
    world.active_integrator()  # builds the columns and the model outside the timing
    start = time.perf_counter()
    try:
        world.run(steps, problem.duration / steps)
        observed = problem.observe(world)
    except BlowUpError:
        observed = np.full_like(problem.observe(world), np.nan)
    return observed, time.perf_counter() - start, world.force_evaluations


def warm_up(problem: Problem, integrator: str) -> None:
    """Take two untimed steps so compiled kernels are loaded before any run is timed."""
    timed_run(problem, integrator, 2)


def reference(problem: Problem) -> tuple[np.ndarray, str]:
    """The answer at ``problem.duration``: analytic, or RK4 halved until converged (and a note)."""
    if problem.exact is not None:
        return problem.exact(problem.duration), ""
    steps = REFERENCE_FIRST_STEPS
    previous = timed_run(problem, "rk4", steps)[0]
    while True:
        steps *= 2
        current = timed_run(problem, "rk4", steps)[0]
        change = run_error(current, previous)
        if change < REFERENCE_TOLERANCE or steps >= REFERENCE_MAX_STEPS:
            verdict = "" if change < REFERENCE_TOLERANCE else " (NOT converged)"
            note = f"RK4 with {steps} steps (dt = {problem.duration / steps:.3g} s); halving dt "
            return current, note + f"from {steps // 2} steps changes it by {change:.1e} m{verdict}"
        previous = current


def run_error(observed: np.ndarray, expected: np.ndarray) -> float:
    """Largest distance between observed and expected positions, m (inf after a blow-up)."""
    error = float(np.max(np.linalg.norm(observed - expected, axis=1)))
    return error if math.isfinite(error) else math.inf


def sweep_done(errors: list[float], steps: int, sweep: Sweep) -> bool:
    """Whether the sweep stops after ``errors`` with the next run taking ``steps`` steps."""
    if steps > sweep.max_steps:
        return True
    return len(errors) >= sweep.min_runs and errors[-1] < sweep.stop_below


def sweep_integrator(
    problem: Problem, integrator: str, expected: np.ndarray, sweep: Sweep
) -> list[StudyRow]:
    """Runs of ``integrator`` on ``problem``, halving dt from the coarsest step."""
    warm_up(problem, integrator)
    rows: list[StudyRow] = []
    steps = problem.first_steps
    while not sweep_done([r.error for r in rows], steps, sweep):
        observed, seconds, evaluations = timed_run(problem, integrator, steps)
        error = run_error(observed, expected)
        dt = problem.duration / steps
        rows.append(StudyRow(problem.name, integrator, dt, error, seconds, evaluations))
        steps *= 2
    return rows


def study(quick: bool, progress: Progress | None = None) -> StudyResult:
    """Run every problem with every registered integrator; ``progress`` gets one line each."""
    start = time.perf_counter()
    sweep = QUICK_SWEEP if quick else FULL_SWEEP
    names = integrator_names()
    rows: list[StudyRow] = []
    notes: dict[str, str] = {}
    chosen = problems(quick)
    for problem in chosen:
        expected, note = reference(problem)
        if note:
            notes[problem.name] = note
        for integrator in names:
            runs = sweep_integrator(problem, integrator, expected, sweep)
            rows.extend(runs)
            if progress is not None:
                progress(f"{problem.name} {integrator}: {len(runs)} runs, {total_seconds(runs)}")
    drifts, costs = price(names, quick)
    if progress is not None:
        progress("energy drift per period and time per step: done")
    seconds = time.perf_counter() - start
    return StudyResult(quick, rows, chosen, names, notes, seconds, drifts, costs)


def total_seconds(rows: Iterable[StudyRow]) -> str:
    """The wall time of ``rows``, formatted."""
    return f"{sum(r.seconds for r in rows):.2f} s"
