"""The study's report: measured orders of convergence, the cheapest integrator for an error, and
the files ``study.csv`` (one row per run), ``study.md`` and ``study.png`` (error against force
evaluations, log-log; needs matplotlib, the ``study`` extra).

The measured order of convergence is the least-squares slope of log(error) against log(dt) over
the runs whose error lies in the asymptotic window :data:`~motes.study.sweep.WINDOW`.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Callable, Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from motes.ecs.errors import MotesError
from motes.ecs.registry import integrator_class
from motes.study.price import price_markdown
from motes.study.rows import CSV_COLUMNS, StudyRow, write_csv
from motes.study.sweep import WINDOW, StudyResult

if TYPE_CHECKING:
    from matplotlib.axes import Axes

TARGETS = (1e-3, 1e-5)
"""m: the errors for which the report names the cheapest integrator."""
MIN_FIT_POINTS = 3


@dataclass(frozen=True)
class OrderFit:
    """A measured order of convergence: the slope and how many runs it was fitted to."""

    convergence_order: float | None
    points: int
    note: str
    finest_pair: float | None = None
    """The slope between the two finest runs in the window alone: how close to asymptotic."""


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
    if fit.convergence_order is None or fit.convergence_order <= 0 or not points:
        return None
    finest = min(points, key=lambda r: r.dt)
    return finest.force_evaluations * (finest.error / target) ** (1.0 / fit.convergence_order)


# --- writing ------------------------------------------------------------------------------------


def order_cell(fit: OrderFit) -> str:
    """A table cell for a measured order."""
    if fit.convergence_order is None:
        return fit.note
    return f"{fit.convergence_order:.2f} ({fit.points} runs; finest pair {fit.finest_pair:.2f})"


def order_grid(result: StudyResult, cell: Callable[[OrderFit], str]) -> list[list[str]]:
    """Header, theory and one row per problem of measured orders, each written by ``cell``."""
    names = result.integrators
    theory = [str(getattr(integrator_class(n), "convergence_order", "?")) for n in names]
    grid = [["problem", *names], ["theory", *theory]]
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
    if fit.convergence_order is not None:
        return f"{fit.convergence_order:.2f}"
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
    """Markdown table of every run (the CSV's columns but the empty ``scene``)."""
    columns = CSV_COLUMNS[1:]
    lines = [table_row(columns), table_row(["---"] * len(columns))]
    for r in rows:
        cells = (
            f"{r.dt:.4g}", f"{r.error:.3e}", f"{r.seconds:.4f}", str(r.force_evaluations),
            f"{r.energy_drift:+.2e}", "yes" if r.blew_up else "no", f"{r.substeps:.3g}",
        )  # fmt: skip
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
        f"Written by `{mode}` in {result.seconds:.0f} s on {workers(result.workers)}. Error: the "
        "largest distance (m) between the simulated and the exact positions at the end of the "
        "run (Kepler: the relative position of the two bodies). Cost: force evaluations (every "
        "force-stage evaluation, the integrators' intermediate stages included) and wall time.",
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


def workers(count: int) -> str:
    """``this process`` or ``N worker processes``."""
    return "this process (no cluster)" if count <= 1 else f"{count} worker processes"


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
        "",
        "dopri5 sizes its substeps to its tolerance (1e-6 here) within each step, so its error "
        "follows the tolerance more than the dt swept: its slope is no order of the method, and "
        "at coarse dt it takes several substeps a step (the CSV's `substeps`).",
    ]


def plot(result: StudyResult, path: Path) -> None:
    """Error against force evaluations, log-log: a subplot per problem, a line per integrator."""
    try:
        import matplotlib
    except ImportError:
        raise MotesError(
            "motes study: the figure needs matplotlib: pip install 'motes[study]'"
        ) from None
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
    return write_study_files(result.rows, markdown(result), lambda path: plot(result, path), out)


def write_study_files(
    rows: Iterable[StudyRow], text: str, draw: Callable[[Path], None], out: Path
) -> list[Path]:
    """``rows`` to study.csv, ``text`` to study.md and ``draw(path)`` to study.png in ``out``
    (made if missing), for the five problems' study and a scene's alike; the three paths."""
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "study.csv", out / "study.md", out / "study.png"]
    write_csv(rows, paths[0])
    paths[1].write_text(text)
    draw(paths[2])
    return paths
