"""``motes study``: error against cost for every registered integrator on reference problems.

Each problem of :mod:`ecs.study_problems` runs with every integrator over a sweep of timesteps,
halving dt from the problem's coarsest step. A run's error is the largest distance (m) between its
observable and the analytic answer (or a converged reference); its cost is the number of force
evaluations (``World.force_evaluations``, the integrators' extra stages included) and its wall time.
The measured order of convergence is the least-squares slope of log(error) against log(dt) over the
runs whose error lies in the asymptotic window [1e-10, 1e-2] m.

Writes ``study.csv`` (one row per run), ``study.md`` (orders, the cheapest integrator for a given
error, every run) and ``study.png`` (error against force evaluations, log-log).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import sys
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field, fields
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

import ecs  # noqa: F401  (registers the built-in integrators and force models)
from ecs.errors import BlowUpError
from ecs.registry import INTEGRATORS
from ecs.study_price import EnergyDrift, StepCost, price, price_markdown
from ecs.study_problems import Problem, problems

if TYPE_CHECKING:
    from matplotlib.axes import Axes

CSV_COLUMNS = ("problem", "integrator", "dt", "error", "seconds", "force_evaluations")
WINDOW = (1e-10, 1e-2)
"""m: errors in this range are above rounding and in the asymptotic regime."""
TARGETS = (1e-3, 1e-5)
"""m: the errors for which the report names the cheapest integrator."""
THEORY_ORDERS = {
    "explicit-euler": 1,
    "semi-implicit-euler": 1,
    "velocity-verlet": 2,
    "rk4": 4,
    "implicit-euler": 1,
}
MIN_FIT_POINTS = 3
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
    """Energy change per period on the oscillator (see :mod:`ecs.study_price`)."""
    costs: list[StepCost] = field(default_factory=list)
    """Wall time per step on the cloth (see :mod:`ecs.study_price`)."""


@dataclass(frozen=True)
class OrderFit:
    """A measured order of convergence: the slope and how many runs it was fitted to."""

    order: float | None
    points: int
    note: str
    finest_pair: float | None = None
    """The slope between the two finest runs in the window alone: how close to asymptotic."""


# --- running ------------------------------------------------------------------------------------


def integrator_names() -> list[str]:
    """Registered integrators: the known ones in order of accuracy, then any others by name."""
    known = [name for name in THEORY_ORDERS if name in INTEGRATORS]
    return known + sorted(set(INTEGRATORS) - set(known))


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


def run_study(quick: bool) -> list[StudyRow]:
    """The rows of the study (``quick``: fewer timesteps and shorter runs); writes no files."""
    return study(quick).rows


def total_seconds(rows: Iterable[StudyRow]) -> str:
    """The wall time of ``rows``, formatted."""
    return f"{sum(r.seconds for r in rows):.2f} s"


# --- analysis -----------------------------------------------------------------------------------


def select(rows: Iterable[StudyRow], problem: str, integrator: str) -> list[StudyRow]:
    """The runs of one integrator on one problem, coarsest first."""
    chosen = [r for r in rows if r.problem == problem and r.integrator == integrator]
    return sorted(chosen, key=lambda r: -r.dt)


def in_window(rows: Iterable[StudyRow]) -> list[StudyRow]:
    """The runs whose error lies in :data:`WINDOW`."""
    return [r for r in rows if WINDOW[0] <= r.error <= WINDOW[1]]


def measured_order(rows: list[StudyRow]) -> OrderFit:
    """Least-squares slope of log(error) against log(dt) over the runs in the window."""
    points = sorted(in_window(rows), key=lambda r: -r.dt)
    if len(points) >= MIN_FIT_POINTS:
        log_dt = np.log([r.dt for r in points])
        log_error = np.log([r.error for r in points])
        slope = float(np.polyfit(log_dt, log_error, 1)[0])
        finest = float((log_error[-1] - log_error[-2]) / (log_dt[-1] - log_dt[-2]))
        return OrderFit(slope, len(points), "", finest)
    finite = [r.error for r in rows if math.isfinite(r.error)]
    if finite and max(finite) < WINDOW[0]:
        note = f"exact to rounding (error <= {sci(max(finite))} m): order not measurable"
    else:
        note = f"only {len(points)} runs in [{sci(WINDOW[0])}, {sci(WINDOW[1])}] m"
    return OrderFit(None, len(points), note)


def cheapest_run(rows: Iterable[StudyRow], target: float) -> StudyRow | None:
    """The run with the fewest force evaluations whose error is at most ``target`` m."""
    good = [r for r in rows if r.error <= target]
    return min(good, key=lambda r: (r.force_evaluations, r.error)) if good else None


def extrapolated_cost(rows: list[StudyRow], fit: OrderFit, target: float) -> float | None:
    """Force evaluations to reach ``target`` m along the fitted order, from the finest run."""
    points = in_window(rows)
    if fit.order is None or fit.order <= 0 or not points:
        return None
    finest = min(points, key=lambda r: r.dt)
    return finest.force_evaluations * (finest.error / target) ** (1.0 / fit.order)


# --- writing ------------------------------------------------------------------------------------


def write_csv(rows: Iterable[StudyRow], path: Path) -> None:
    """One line per run with the columns of :data:`CSV_COLUMNS` (dt s, error m, seconds)."""
    assert tuple(f.name for f in fields(StudyRow)) == CSV_COLUMNS
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_COLUMNS)
        for r in rows:
            cells = (r.dt, f"{r.error:.6e}", f"{r.seconds:.6f}", r.force_evaluations)
            writer.writerow((r.problem, r.integrator, *(str(c) for c in cells)))


def order_cell(fit: OrderFit) -> str:
    """A table cell for a measured order."""
    if fit.order is None:
        return fit.note
    return f"{fit.order:.2f} ({fit.points} runs; finest pair {fit.finest_pair:.2f})"


def order_grid(result: StudyResult, cell: Callable[[OrderFit], str]) -> list[list[str]]:
    """Header, theory and one row per problem of measured orders, each written by ``cell``."""
    names = result.integrators
    grid = [["problem", *names], ["theory", *(str(THEORY_ORDERS.get(n, "?")) for n in names)]]
    for problem in result.problems:
        fits = [measured_order(select(result.rows, problem.name, n)) for n in names]
        grid.append([problem.name, *(cell(f) for f in fits)])
    return grid


def order_table(result: StudyResult) -> list[str]:
    """Markdown table: the measured order per problem and integrator, with theory's."""
    header, *body = order_grid(result, order_cell)
    return [table_row(header), table_row(["---"] * len(header)), *map(table_row, body)]


def short_order(fit: OrderFit) -> str:
    """A measured order in a few characters: the slope, ``exact`` (rounding level) or ``n/a``."""
    if fit.order is not None:
        return f"{fit.order:.2f}"
    return "exact" if fit.note.startswith("exact") else "n/a"


def summary(result: StudyResult) -> list[str]:
    """Plain-text lines: measured orders per problem, then the cheapest integrator per target."""
    grid = order_grid(result, short_order)
    widths = [max(len(row[i]) for row in grid) for i in range(len(grid[0]))]
    lines = [
        "  ".join(c.ljust(w) for c, w in zip(row, widths, strict=True)).rstrip() for row in grid
    ]
    lines.append("exact: error at rounding level, no order to measure")
    for target in TARGETS:
        picks = [f"{p.name} {winner_cell(winner(result, p.name, target))}" for p in result.problems]
        lines.append(f"cheapest to reach {sci(target)} m: " + "; ".join(picks))
    return lines


def sci(value: float) -> str:
    """A power of ten written short: 1e-2, not 1e-02."""
    mantissa, exponent = f"{value:.0e}".split("e")
    return f"{mantissa}e{int(exponent)}"


def table_row(cells: Iterable[str]) -> str:
    """One markdown table row."""
    return "| " + " | ".join(cells) + " |"


def cost_cell(rows: list[StudyRow], target: float) -> str:
    """Force evaluations of the cheapest run reaching ``target``, or what was reached instead."""
    run = cheapest_run(rows, target)
    if run is not None:
        return str(run.force_evaluations)
    largest = max(r.force_evaluations for r in rows)
    estimate = extrapolated_cost(rows, measured_order(rows), target)
    guess = f" (~{estimate:.1g} extrapolated)" if estimate is not None else ""
    return f"not reached by {largest}{guess}"


def winner(result: StudyResult, problem: str, target: float) -> StudyRow | None:
    """The run with the fewest force evaluations reaching ``target`` m, over all integrators."""
    runs = [r for r in result.rows if r.problem == problem]
    return cheapest_run(runs, target)


def winner_cell(run: StudyRow | None) -> str:
    """The cheapest integrator, its force evaluations and wall time."""
    if run is None:
        return "none in the sweep"
    return f"{run.integrator} ({run.force_evaluations} evaluations, {run.seconds * 1e3:.2g} ms)"


def cost_table(result: StudyResult, target: float) -> list[str]:
    """Markdown table: force evaluations to reach ``target`` m per problem and integrator."""
    names = result.integrators
    lines = [table_row(["problem", *names, "cheapest"]), table_row(["---"] * (len(names) + 2))]
    for problem in result.problems:
        cells = [cost_cell(select(result.rows, problem.name, n), target) for n in names]
        best = winner_cell(winner(result, problem.name, target))
        lines.append(table_row([problem.name, *cells, best]))
    return lines


def runs_table(rows: Iterable[StudyRow]) -> list[str]:
    """Markdown table of every run."""
    lines = [table_row(CSV_COLUMNS), table_row(["---"] * len(CSV_COLUMNS))]
    for r in rows:
        cells = (f"{r.dt:.4g}", f"{r.error:.3e}", f"{r.seconds:.4f}", str(r.force_evaluations))
        lines.append(table_row([r.problem, r.integrator, *cells]))
    return lines


def problem_lines(result: StudyResult) -> list[str]:
    """Markdown bullets: each problem, its duration and what its error is measured against."""
    lines = []
    for p in result.problems:
        note = result.notes.get(p.name)
        extra = f" Reference: {note}." if note else ""
        lines.append(f"- `{p.name}` ({p.duration:.4g} s): {p.description}.{extra}")
    return lines


def markdown(result: StudyResult) -> str:
    """The whole report, markdown."""
    mode = "motes study --quick" if result.quick else "motes study"
    low, high = WINDOW
    parts = [
        "# Integrator study: error against cost",
        "",
        f"Written by `{mode}` in {result.seconds:.0f} s. Error: the largest distance (m) between "
        "the simulated and the exact positions at the end of the run (Kepler: the relative "
        "position of the two bodies). Cost: force evaluations (every force-stage evaluation, "
        "the integrators' intermediate stages included) and wall time.",
        "",
        "## Problems",
        "",
        *problem_lines(result),
        "",
        "## Measured order of convergence",
        "",
        f"Least-squares slope of log(error) against log(dt) over the runs with error in "
        f"[{sci(low)}, {sci(high)}] m (dt halves from run to run).",
        "",
        *order_table(result),
        "",
        *order_notes(),
    ]
    for target in TARGETS:
        parts += ["", f"## Force evaluations to reach an error of {sci(target)} m", ""]
        parts += cost_table(result, target)
    parts += ["", *price_markdown(result.drifts, result.costs)]
    parts += ["", "## Every run", "", *runs_table(result.rows), ""]
    return "\n".join(parts)


def order_notes() -> list[str]:
    """What the order table does not say by itself."""
    return [
        "Velocity Verlet and RK4 integrate a constant force exactly, so on the projectile their "
        "error is rounding and no order can be measured. Runs that blew up have error inf. "
        "Kepler problems stop short of a whole orbit on purpose: at exactly one orbit from "
        "pericentre the O(dt) error of semi-implicit Euler cancels and it would show order 2.",
        "",
        "The fit covers the whole window, so a method whose error still carries a higher-order "
        "term at the coarse end fits a little off its order; the slope of the two finest runs "
        "shows the asymptote. RK4 on the oscillator is one: its O(dt^4) phase error comes with "
        "an O(dt^5) amplitude error.",
    ]


def plot(result: StudyResult, path: Path) -> None:
    """Error against force evaluations, log-log: a subplot per problem, a line per integrator."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    columns = 3
    count = len(result.problems)
    rows_of_plots = math.ceil(count / columns)
    figure, axes = pyplot.subplots(rows_of_plots, columns, figsize=(15, 4.5 * rows_of_plots))
    flat = list(np.ravel(axes))
    for axis, problem in zip(flat, result.problems, strict=False):
        plot_problem(axis, result, problem.name)
    for axis in flat[count:]:
        axis.set_axis_off()
    handles, labels = flat[0].get_legend_handles_labels()
    figure.legend(handles, labels, loc="lower right", bbox_to_anchor=(0.95, 0.15))
    figure.suptitle("motes integrators: error against cost")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)


def plot_problem(axis: Axes, result: StudyResult, problem: str) -> None:
    """One subplot: a line per integrator; errors of exactly 0 are drawn at 1e-17."""
    styles = itertools.cycle(zip("os^Dvx", ("-", "--", "-.", ":"), strict=False))
    for integrator, (marker, line) in zip(result.integrators, styles, strict=False):
        runs = [r for r in select(result.rows, problem, integrator) if math.isfinite(r.error)]
        cost = [r.force_evaluations for r in runs]
        error = [max(r.error, 1e-17) for r in runs]
        axis.loglog(cost, error, marker=marker, linestyle=line, markersize=4, label=integrator)
    axis.axhspan(*WINDOW, color="0.93", zorder=0)
    axis.text(0.98, 0.02, "shaded: order-fit window", transform=axis.transAxes, ha="right")
    axis.set_ylim(1e-17, 1e2)
    axis.set_title(problem)
    axis.set_xlabel("force evaluations")
    axis.set_ylabel("error (m)")
    axis.grid(True, which="major", alpha=0.3)


def write_outputs(result: StudyResult, out: Path) -> list[Path]:
    """Write study.csv, study.md and study.png into ``out`` (made if missing)."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "study.csv", out / "study.md", out / "study.png"]
    write_csv(result.rows, paths[0])
    paths[1].write_text(markdown(result))
    plot(result, paths[2])
    return paths


# --- command ------------------------------------------------------------------------------------


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options of ``motes study``: ``--quick`` and ``--out DIR`` (default ``study/``)."""
    parser.add_argument(
        "--quick", action="store_true", help="fewer timesteps and shorter runs (under a minute)"
    )
    parser.add_argument(
        "--out", default="study", help="directory for study.csv, .md and .png (default study/)"
    )


def study_command(args: argparse.Namespace) -> int:
    """Run the study, write its files, print where and the measured orders; returns 0."""
    result = study(args.quick, progress=lambda line: print(line, file=sys.stderr))
    paths = write_outputs(result, Path(args.out))
    print(f"wrote {', '.join(str(p) for p in paths)} ({result.seconds:.0f} s)")
    low, high = (sci(e) for e in WINDOW)
    print(f"measured order of convergence (slope of log error over errors in [{low}, {high}] m):")
    print("\n".join(summary(result)))
    return 0
