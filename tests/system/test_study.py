"""``motes study``: the quick study's files, and the orders it measures against theory."""

from __future__ import annotations

import csv
import math

import numpy as np
import pytest

from motes.cli.main import build_parser
from motes.ecs.registry import integrators
from motes.study.problems import (
    KEPLER_ECCENTRICITY,
    chain_problem,
    eccentric_anomaly,
    exact_kepler,
    kepler_period,
    oscillator_problem,
)
from motes.study.report import measured_order
from motes.study.rows import StudyRow, read_csv

pytestmark = pytest.mark.slow  # the quick study takes seconds; most tests here share it

THEORY = {name: cls.convergence_order for name, cls in integrators().items()}
# An adaptive integrator's error follows its tolerance, not the frame dt the sweep halves: the
# slope of error against dt is no order of the method, so it is not checked against one.
FIXED_STEP = [name for name, cls in integrators().items() if not cls.adaptive]
PROBLEMS = {
    "oscillator", "projectile", "kepler-circular", "kepler-eccentric", "chain", "bounce",
    "rod-pendulum",
}  # fmt: skip
ORDER_CHECKED = ("oscillator", "kepler-circular", "chain")
COLUMNS = [
    "scene", "problem", "integrator", "dt", "error", "seconds", "force_evaluations",
    "energy_drift", "blew_up", "substeps",
]  # fmt: skip
WINDOW = (1e-10, 1e-2)


@pytest.fixture(scope="module")
def quick_study(quick_study_run):
    """``motes study --quick --workers 1 --out DIR``: (output dir, stdout, csv header, rows)."""
    out, stdout = quick_study_run
    with (out / "study.csv").open(newline="") as stream:
        header = next(csv.reader(stream))
    return out, stdout, header, read_csv(out / "study.csv")


def runs(rows: list[StudyRow], problem: str, integrator: str) -> list[StudyRow]:
    return [r for r in rows if r.problem == problem and r.integrator == integrator]


def test_default_out_dir_is_studies_not_the_study_package_folder():
    args = build_parser().parse_args(["study"])
    assert (args.out, args.quick) == ("studies", False)


def test_every_registered_integrator_has_a_theoretical_order():
    assert all(isinstance(order, int) and order >= 1 for order in THEORY.values()), THEORY


def test_csv_has_the_columns_and_every_problem_and_integrator(quick_study):
    _, _, header, rows = quick_study
    assert header == COLUMNS
    assert {(r.problem, r.integrator) for r in rows} == {
        (p, i) for p in PROBLEMS for i in integrators()
    }


def test_costs_are_counted_force_evaluations(quick_study):
    # dt halves from run to run, so the force evaluations double, and the evaluations per step
    # reveal the integrator: RK4 evaluates 4 times per step, the Eulers once, and Verlet once
    # plus the first step's start (it reuses its end-of-step forces as the next start).
    _, _, _, rows = quick_study
    per_step = {"rk4": 4, "explicit-euler": 1, "semi-implicit-euler": 1}
    duration = oscillator_problem(quick=True).duration
    for r in rows:
        assert r.seconds > 0
        if r.integrator in per_step and r.problem == "oscillator":
            steps = round(duration / r.dt)
            assert r.force_evaluations == per_step[r.integrator] * steps, r
        if r.integrator == "velocity-verlet" and r.problem == "oscillator":
            assert r.force_evaluations == round(duration / r.dt) + 1, r


@pytest.mark.parametrize("problem", ORDER_CHECKED)
def test_measured_orders_match_theory(quick_study, problem):
    _, _, _, rows = quick_study
    for integrator in FIXED_STEP:
        fit = measured_order(runs(rows, problem, integrator))
        assert fit.convergence_order is not None, (integrator, fit.note)
        assert abs(fit.convergence_order - THEORY[integrator]) < 0.2, (integrator, fit)


@pytest.mark.parametrize("problem", ORDER_CHECKED)
def test_every_integrator_reaches_the_asymptotic_window(quick_study, problem):
    _, _, _, rows = quick_study
    for integrator in integrators():
        errors = [r.error for r in runs(rows, problem, integrator)]
        assert sum(WINDOW[0] <= e <= WINDOW[1] for e in errors) >= 3, (integrator, errors)


def test_projectile_is_exact_for_verlet_and_rk4_and_says_so(quick_study):
    out, stdout, _, rows = quick_study
    for integrator in ("velocity-verlet", "rk4"):
        assert max(r.error for r in runs(rows, "projectile", integrator)) < 1e-12
        assert measured_order(runs(rows, "projectile", integrator)).convergence_order is None
    assert "order not measurable" in (out / "study.md").read_text()
    assert "exact" in stdout


def test_markdown_and_png_are_written(quick_study):
    out, stdout, _, _ = quick_study
    text = (out / "study.md").read_text()
    assert "| problem |" in text and "cheapest" in text and "1e-5" in text
    assert (out / "study.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert (out / "study.png").stat().st_size > 10_000
    assert str(out / "study.csv") in stdout


def row(dt: float, error: float) -> StudyRow:
    return StudyRow("", "p", "i", dt, error, 1e-3, 1, 0.0, False, 1.0)


def test_measured_order_is_the_least_squares_slope_in_the_window():
    # Off-law errors outside [1e-10, 1e-2] (pre-asymptotic, rounding) must not bend the fit.
    errors = [1.0, 0.5, 3e-3, 3e-3 / 8, 3e-3 / 64, 3e-3 / 512, 1e-11, 3e-11]
    rows = [row(0.1 / 2**k, e) for k, e in enumerate(errors)]
    fit = measured_order(rows)
    assert (fit.convergence_order, fit.points) == (pytest.approx(3.0, abs=1e-9), 4)
    rounding = [row(0.1 / 2**k, 1e-15) for k in range(4)]
    assert measured_order(rounding).convergence_order is None
    assert "not measurable" in measured_order(rounding).note


def test_kepler_solution_solves_keplers_equation_and_closes_the_orbit():
    e = KEPLER_ECCENTRICITY
    for mean_anomaly in np.linspace(-math.pi, math.pi, 13):
        anomaly = eccentric_anomaly(mean_anomaly, e)
        assert anomaly - e * math.sin(anomaly) == pytest.approx(mean_anomaly, abs=1e-14)
    pericentre = exact_kepler(0.0, e)
    assert np.allclose(exact_kepler(kepler_period(), e), pericentre, atol=1e-12)
    assert np.allclose(exact_kepler(0.5 * kepler_period(), e), [[-(1 + e), 0.0, 0.0]])


def test_chain_has_ten_particles_with_one_fixed():
    world = chain_problem(quick=True).build("rk4")
    assert world.particle_count() == 10
    assert np.isinf(world.view.columns.mass).sum() == 1


@pytest.mark.parametrize(
    ("integrator", "factor"),
    [("implicit-euler", lambda z: 1 / (1 + z * z)), ("explicit-euler", lambda z: 1 + z * z)],
)
def test_energy_drift_per_period_matches_the_per_step_factor(integrator, factor):
    # On x'' = -x both Eulers multiply the energy by an exact factor every step, so the drift of
    # the period-averaged energy per period is factor ** (steps per period) - 1.
    from motes.study.price import energy_drift

    for z in (0.1, 0.5):
        steps = round(2 * math.pi / z)
        drift = energy_drift(integrator, z, periods=4)
        assert drift.per_period == pytest.approx(factor(z) ** steps - 1, rel=1e-9)


def test_symplectic_and_rk4_drift_little_and_the_price_section_is_written(quick_study):
    from motes.study.price import energy_drift

    for integrator in ("semi-implicit-euler", "velocity-verlet"):
        assert abs(energy_drift(integrator, 0.1, periods=4).per_period) < 1e-4
    rk4 = energy_drift("rk4", 0.1, periods=4).per_period
    assert -1e-5 < rk4 < 0  # a slow, steady loss
    text = (quick_study[0] / "study.md").read_text()
    assert "## The price beyond the order" in text and "relative to semi-implicit-euler" in text
