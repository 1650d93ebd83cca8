"""The report of ``motes study SCENE``: ``study.csv`` (see :mod:`motes.study.rows`),
``study.md`` (the reference and its check, the cheapest run per target error, every run per
simulated second) and ``study.png`` (error against wall time per simulated second, log-log, one
line per integrator; runs beyond ``motes check``'s dt_max ringed, blown-up runs as crosses on
the top edge). Needs matplotlib (the ``study`` extra) for the figure.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterable
from pathlib import Path

from motes.study.report import sci, table_row, workers, write_study_files
from motes.study.rows import StudyRow
from motes.study.scene_study import ROUNDING, SceneStudyResult

TARGETS = (1e-3, 1e-5)
"""m: the errors for which the report names the cheapest run."""
FLOOR = 1e-17
"""m: where the figure draws errors of exactly 0."""


def per_second(result: SceneStudyResult, row: StudyRow) -> tuple[float, float]:
    """(force evaluations, wall seconds) per simulated second of ``row``."""
    horizon = result.sweep.horizon
    return row.force_evaluations / horizon, row.seconds / horizon


def cheapest(rows: Iterable[StudyRow], target: float) -> StudyRow | None:
    """The run within ``target`` m with the fewest force evaluations; ties go to wall time."""
    good = [r for r in rows if r.error <= target]
    return min(good, key=lambda r: (r.force_evaluations, r.seconds)) if good else None


def beyond_limit(result: SceneStudyResult, row: StudyRow) -> bool:
    """Whether ``motes check`` predicts ``row``'s dt unstable."""
    return row.dt > result.dt_max.get(row.integrator, math.inf)


def limit_cell(dt_max: float) -> str:
    return "none" if not math.isfinite(dt_max) else f"{dt_max:.4g} s"


def header(result: SceneStudyResult) -> list[str]:
    """Title, what was run and the reference's check."""
    sweep = result.sweep
    scene = sweep.scene
    lines = [
        f"# Integrator study: scene `{scene.name}`",
        "",
        f"Written by `motes study {sweep.label}` in {result.seconds:.1f} s on "
        f"{workers(result.workers)}. The scene ({scene.source}, {scene.particles.__len__()} "
        f"particles) over {sweep.horizon:g} s of simulated time, compared every "
        f"{sweep.spacing:g} s ({sweep.frames} frames). Error: the largest distance (m) over all "
        "particles and compared frames from the reference. Cost per simulated second: force "
        "evaluations (every force-stage evaluation, the integrators' stages included) and wall "
        "time on the worker that ran the run.",
        "",
        f"Reference: {result.reference.sentence()}.",
    ]
    if not result.reference.converged:
        lines += ["", "**The reference did not converge**: errors near or below "
                  f"{100 * result.reference.change:.1e} m are not resolved."]  # fmt: skip
    for method in sweep.methods:
        if method.tolerance is not None:
            lines += [
                "",
                f"{method.integrator} runs at the scene's tolerance, {method.tolerance:g}.",
            ]
    return lines


def cheapest_table(result: SceneStudyResult) -> list[str]:
    """The cheapest run per target error."""
    lines = [
        "## Cheapest run per target error",
        "",
        "Fewest force evaluations per simulated second among the runs within the target (ties "
        "go to wall time).",
        "",
        table_row(["target", "integrator", "dt", "error", "evaluations per s", "wall s per s"]),
        table_row(["---"] * 6),
    ]
    for target in TARGETS:
        run = cheapest(result.rows, target)
        if run is None:
            lines.append(table_row([f"{sci(target)} m", "none in the sweep", "", "", "", ""]))
            continue
        evaluations, seconds = per_second(result, run)
        lines.append(table_row([
            f"{sci(target)} m", run.integrator, f"{run.dt:.4g}", f"{run.error:.2e}",
            f"{evaluations:.4g}", f"{seconds:.3g}",
        ]))  # fmt: skip
    return lines


def limits_table(result: SceneStudyResult) -> list[str]:
    """Each integrator's predicted dt_max and the smallest error it reached."""
    lines = [
        "## Stability and the best error of each integrator",
        "",
        table_row(["integrator", "motes check dt_max", "smallest error", "blew up at"]),
        table_row(["---"] * 4),
    ]
    for method in result.sweep.methods:
        runs = [r for r in result.rows if r.integrator == method.integrator]
        best = min(r.error for r in runs)
        blown = ", ".join(f"{r.dt:.4g}" for r in runs if r.blew_up) or "-"
        best_cell = f"{best:.2e} m" if best >= ROUNDING or best == 0 else f"{best:.1e} m (rounding)"
        limit = limit_cell(result.dt_max.get(method.integrator, math.inf))
        lines.append(table_row([method.label, limit, best_cell, blown]))
    return lines


def runs_table(result: SceneStudyResult) -> list[str]:
    """Every run, per simulated second."""
    columns = [
        "integrator", "dt", "error", "evaluations per s", "wall s per s", "energy drift",
        "blew up", "substeps", "beyond dt_max",
    ]  # fmt: skip
    lines = ["## Every run", "", table_row(columns), table_row(["---"] * len(columns))]
    for r in result.rows:
        evaluations, seconds = per_second(result, r)
        lines.append(table_row([
            r.integrator, f"{r.dt:.4g}", f"{r.error:.3e}", f"{evaluations:.4g}", f"{seconds:.3g}",
            f"{r.energy_drift:+.2e}", "yes" if r.blew_up else "no", f"{r.substeps:.3g}",
            "yes" if beyond_limit(result, r) else "",
        ]))  # fmt: skip
    return lines


def markdown(result: SceneStudyResult) -> str:
    """The whole report, markdown."""
    parts = [*header(result), "", *cheapest_table(result), "", *limits_table(result)]
    return "\n".join([*parts, "", *runs_table(result), ""])


def plot(result: SceneStudyResult, path: Path) -> None:
    """The figure: error against wall time per simulated second, one line per integrator."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot

    figure, axis = pyplot.subplots(figsize=(9, 6))
    styles = itertools.cycle(zip("os^Dvx<>", ("-", "--", "-.", ":"), strict=False))
    top = 1e2
    ringed = False
    for method, (marker, line) in zip(result.sweep.methods, styles, strict=False):
        runs = [r for r in result.rows if r.integrator == method.integrator]
        good = [r for r in runs if math.isfinite(r.error)]
        cost = [per_second(result, r)[1] for r in good]
        error = [max(r.error, FLOOR) for r in good]
        drawn = axis.loglog(cost, error, marker=marker, linestyle=line, markersize=4,
                            label=method.label)  # fmt: skip
        colour = drawn[0].get_color()
        beyond = [k for k, r in enumerate(good) if beyond_limit(result, r)]
        if beyond:
            ringed = True
            xs, ys = [cost[k] for k in beyond], [error[k] for k in beyond]
            axis.scatter(xs, ys, s=120, facecolors="none", edgecolors="red", zorder=3)
        blown = [per_second(result, r)[1] for r in runs if not math.isfinite(r.error)]
        if blown:
            axis.scatter(blown, [top] * len(blown), marker="x", color=colour, zorder=3)
    if ringed:
        axis.scatter([], [], s=120, facecolors="none", edgecolors="red",
                     label="dt above motes check's dt_max")  # fmt: skip
    axis.set_ylim(FLOOR, top * 3)
    axis.set_xlabel("wall time per simulated second (s)")
    axis.set_ylabel("error (m)")
    axis.set_title(f"{result.sweep.scene.name}: error against cost "
                   f"(crosses on top: blew up)")  # fmt: skip
    axis.grid(True, which="major", alpha=0.3)
    axis.legend(fontsize=8)
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    pyplot.close(figure)


def write_outputs(result: SceneStudyResult, out: Path) -> list[Path]:
    """Write study.csv, study.md and study.png into ``out`` (made if missing)."""
    return write_study_files(result.rows, markdown(result), lambda path: plot(result, path), out)


def summary(result: SceneStudyResult) -> list[str]:
    """Plain-text lines for the terminal: the reference and the cheapest run per target."""
    lines = [f"reference: {result.reference.sentence()}"]
    for target in TARGETS:
        run = cheapest(result.rows, target)
        if run is None:
            lines.append(f"cheapest to reach {sci(target)} m: none in the sweep")
            continue
        evaluations, seconds = per_second(result, run)
        lines.append(
            f"cheapest to reach {sci(target)} m: {run.integrator} at dt = {run.dt:.4g} s "
            f"(error {run.error:.2e} m, {evaluations:.4g} evaluations and {seconds:.3g} s of "
            "wall time per simulated second)"
        )
    return lines
