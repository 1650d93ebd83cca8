"""A study's rows, one per run, in both forms (the five problems and a user's scene), and the
CSV file they make: ``scene, problem, integrator, dt, error, seconds, force_evaluations,
energy_drift, blew_up, substeps``.

``scene`` is the scene as the user named it (a file or a built-in name; empty for the five
problems), ``problem`` the problem's or the scene's name; ``dt`` s; ``error`` m (inf for a run
that blew up); ``seconds`` the run's wall time on the worker that ran it; ``force_evaluations``
the run's total; ``energy_drift`` (E_end - E_0) / |E_0| (E_end - E_0 in J when E_0 = 0; nan after
a blow-up); ``blew_up`` true or false; ``substeps`` 1, or dopri5's mean substeps per step. Only
``seconds`` depends on where and when the run went: every other column is the same bit for bit.
"""

from __future__ import annotations

import csv
from collections.abc import Iterable
from dataclasses import dataclass, fields
from pathlib import Path

from motes.ecs.registry import integrators

CSV_COLUMNS = (
    "scene", "problem", "integrator", "dt", "error", "seconds", "force_evaluations",
    "energy_drift", "blew_up", "substeps",
)  # fmt: skip
TIMING_COLUMNS = ("seconds",)
"""The columns that depend on the machine and the moment."""
STUDY_ORDER = (
    "explicit-euler", "semi-implicit-euler", "velocity-verlet", "rk4", "implicit-euler",
    "forest-ruth", "pefrl", "dopri5",
)  # fmt: skip
"""How reports list the built-in integrators; others follow by name."""


@dataclass(frozen=True)
class StudyRow:
    """One run (see the module for the units of each field)."""

    scene: str
    problem: str
    integrator: str
    dt: float
    error: float
    seconds: float
    force_evaluations: int
    energy_drift: float
    blew_up: bool
    substeps: float


def integrator_names() -> list[str]:
    """Registered integrators: the built-in ones in :data:`STUDY_ORDER`, then others by name."""
    registered = integrators()
    known = [name for name in STUDY_ORDER if name in registered]
    return known + sorted(set(registered) - set(known))


def csv_cells(row: StudyRow) -> list[str]:
    """One CSV line's cells: dt as repr (exact), error and drift to 7 digits, seconds to 1 us."""
    return [
        row.scene,
        row.problem,
        row.integrator,
        repr(row.dt),
        f"{row.error:.6e}",
        f"{row.seconds:.6f}",
        str(row.force_evaluations),
        f"{row.energy_drift:.6e}",
        "true" if row.blew_up else "false",
        f"{row.substeps:.6g}",
    ]


def write_csv(rows: Iterable[StudyRow], path: Path) -> None:
    """``path``: a header of :data:`CSV_COLUMNS` and one line per run."""
    assert tuple(f.name for f in fields(StudyRow)) == CSV_COLUMNS
    with path.open("w", newline="") as stream:
        writer = csv.writer(stream)
        writer.writerow(CSV_COLUMNS)
        writer.writerows(csv_cells(r) for r in rows)


def read_csv(path: Path) -> list[StudyRow]:
    """The rows of a CSV written by :func:`write_csv`."""
    with path.open(newline="") as stream:
        reader = csv.DictReader(stream)
        return [
            StudyRow(
                line["scene"],
                line["problem"],
                line["integrator"],
                float(line["dt"]),
                float(line["error"]),
                float(line["seconds"]),
                int(line["force_evaluations"]),
                float(line["energy_drift"]),
                line["blew_up"] == "true",
                float(line["substeps"]),
            )
            for line in reader
        ]
