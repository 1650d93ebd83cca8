"""The five-problem study's runs: every registered integrator on every reference problem, over a
dt sweep, as tasks on a pool (see :mod:`motes.study.pool`).

Each problem of :mod:`motes.study.problems` runs with every integrator over a sweep of
timesteps, halving dt from the problem's coarsest step; each (problem, integrator) sweep is a
chain that decides from each run's error whether to halve again, so the runs of all sweeps go
to the workers at once. A run's error is the largest distance (m) between its observable and
the analytic answer (or a converged reference); its cost is the number of force evaluations
(``world.view.evaluator.evaluations``, the integrators' extra stages included) and its wall time.
:mod:`motes.study.report` analyses and writes the result.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace

import numpy as np

from motes.ecs.errors import BlowUpError
from motes.study.pool import Call, Chain, InProcess, Pool, Progress, Shared, drive, one_run
from motes.study.price import EnergyDrift, StepCost, price
from motes.study.problems import Problem, problems
from motes.study.rows import CSV_COLUMNS, StudyRow, integrator_names
from motes.study.scene_runs import drift, energy

__all__ = ["CSV_COLUMNS", "WINDOW", "StudyResult", "StudyRow", "integrator_names", "study"]

WINDOW = (1e-10, 1e-2)
"""m: errors in this range are above rounding and in the asymptotic regime."""
REFERENCE_TOLERANCE = 1e-12
"""m: a fine-step reference is converged when halving its step changes it by less than this."""
REFERENCE_FIRST_STEPS = 4096
REFERENCE_MAX_STEPS = 2**18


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
    """Energy change per period on the oscillator (see :mod:`motes.study.price`)."""
    costs: list[StepCost] = field(default_factory=list)
    """Wall time per step on the cloth (see :mod:`motes.study.price`)."""
    workers: int = 1


# --- tasks ---------------------------------------------------------------------------------------


def problem_named(name: str, quick: bool) -> Problem:
    """The reference problem ``name`` (problems hold functions: tasks name them instead)."""
    return next(p for p in problems(quick) if p.name == name)


@dataclass(frozen=True)
class ProblemRun:
    """A run's error (m), wall seconds, force evaluations, energy drift, blow-up and substeps."""

    error: float
    seconds: float
    force_evaluations: int
    energy_drift: float
    blew_up: bool
    substeps: float


def timed_run(problem: Problem, integrator: str, steps: int) -> tuple[np.ndarray, ProblemRun]:
    """Run ``problem`` for ``steps`` steps: the observable (m, NaN after a blow-up) and the run's
    cost (its error still unknown: NaN). The world is built before the clock starts."""
    world = problem.build(integrator)
    stepper = world.view.active_integrator()  # builds the columns and the model outside the timing
    start_energy, blew_up = energy(world), False
    start = time.perf_counter()
    try:
        world.run(steps, problem.duration / steps)
        observed = problem.observe(world)
    except BlowUpError:
        observed, blew_up = np.full_like(problem.observe(world), np.nan), True
    seconds = time.perf_counter() - start
    end_energy = math.nan if blew_up else energy(world)
    substeps = float(getattr(stepper, "mean_substeps", 1.0)) if stepper.adaptive else 1.0
    evaluations = world.view.evaluator.evaluations
    run = ProblemRun(
        math.nan, seconds, evaluations, drift(start_energy, end_energy), blew_up, substeps
    )
    return observed, run


def problem_run(
    name: str, quick: bool, integrator: str, steps: int, expected: np.ndarray | None
) -> ProblemRun:
    """Task: one run of problem ``name`` and its error (m) against ``expected`` (None: exact)."""
    problem = problem_named(name, quick)
    if expected is None:
        assert problem.exact is not None
        expected = problem.exact(problem.duration)
    with one_run():
        timed_run(problem, integrator, 2)  # loads the kernels before any run is timed
        observed, run = timed_run(problem, integrator, steps)
    return replace(run, error=run_error(observed, expected))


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


def problem_reference(name: str, quick: bool) -> tuple[np.ndarray | None, str]:
    """Task: problem ``name``'s converged fine-step reference and its note (None: exact)."""
    problem = problem_named(name, quick)
    if problem.exact is not None:
        return None, ""
    with one_run():
        return reference(problem)


def price_task(names: list[str], quick: bool) -> tuple[list[EnergyDrift], list[StepCost]]:
    """Task: the energy drift and time-per-step tables (timed together, in one process)."""
    with one_run():
        return price(names, quick)


def run_error(observed: np.ndarray, expected: np.ndarray) -> float:
    """Largest distance between observed and expected positions, m (inf after a blow-up)."""
    error = float(np.max(np.linalg.norm(observed - expected, axis=1)))
    return error if math.isfinite(error) else math.inf


# --- chains --------------------------------------------------------------------------------------


def sweep_done(errors: list[float], steps: int, sweep: Sweep) -> bool:
    """Whether the sweep stops after ``errors`` with the next run taking ``steps`` steps."""
    if steps > sweep.max_steps:
        return True
    return len(errors) >= sweep.min_runs and errors[-1] < sweep.stop_below


def sweep_chain(
    problem: Problem, integrator: str, quick: bool, expected: object, sweep: Sweep
) -> Chain:
    """The runs of ``integrator`` on ``problem``, halving dt from the coarsest step, as a chain;
    ``expected``: the reference task. Returns the rows."""
    reference_value, _ = yield expected
    rows: list[StudyRow] = []
    steps = problem.first_steps
    while not sweep_done([r.error for r in rows], steps, sweep):
        call = Call(problem_run, (problem.name, quick, integrator, steps, reference_value))
        run: ProblemRun = yield call
        dt = problem.duration / steps
        rows.append(StudyRow(
            "", problem.name, integrator, dt, run.error, run.seconds, run.force_evaluations,
            run.energy_drift, run.blew_up, run.substeps,
        ))  # fmt: skip
        steps *= 2
    return rows


def study(quick: bool, pool: Pool | None = None, progress: Progress | None = None) -> StudyResult:
    """Run every problem with every registered integrator on ``pool`` (default: in process)."""
    start = time.perf_counter()
    pool = pool if pool is not None else InProcess()
    sweep = QUICK_SWEEP if quick else FULL_SWEEP
    names = integrator_names()
    chosen = problems(quick)
    shared = Shared(pool)
    references = {
        p.name: shared.task(p.name, Call(problem_reference, (p.name, quick))) for p in chosen
    }

    def price_chain() -> Chain:
        return (yield Call(price_task, (names, quick)))

    chains = [sweep_chain(p, n, quick, references[p.name], sweep) for p in chosen for n in names]
    notes_chains = [note_chain(references[p.name]) for p in chosen]
    *sweeps, (drifts, costs) = drive(
        pool, [*chains, *notes_chains, price_chain()], progress, shared
    )
    rows = [row for runs in sweeps[: len(chains)] for row in runs]
    notes = {p.name: note for p, note in zip(chosen, sweeps[len(chains) :], strict=True) if note}
    seconds = time.perf_counter() - start
    workers = getattr(pool, "workers", 1)
    return StudyResult(quick, rows, chosen, names, notes, seconds, drifts, costs, workers)


def note_chain(reference_task: object) -> Chain:
    """A chain that waits for a reference task and returns its note."""
    _, note = yield reference_task
    return note
