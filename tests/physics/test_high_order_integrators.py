"""The fourth-order symplectic integrators, Forest-Ruth and PEFRL: order, error constant, energy
over 10,000 periods, time reversibility, force reuse, and the stability limits of all three new
integrators (dopri5's single-substep limit included) against their amplification matrices.

Each test states the physics it checks and why its tolerance separates right from wrong.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from motes.components import Anchor, Drag, Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.registry import integrator_class
from motes.study.problems import build_kepler, exact_kepler, kepler_period, relative_position

NO_GRAVITY = (0.0, 0.0, 0.0)
SYMPLECTIC_4 = ["forest-ruth", "pefrl"]

# The methods as their papers give them, restated here (not imported) so that the modules are
# checked against the papers: fractions of dt, in order.
THETA = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
XI, LAMBDA, CHI = 0.1786178958448091, -0.2123418310626054, -0.06626458266981849
PAPER_SEQUENCES = {
    "forest-ruth": [
        ("kick", THETA / 2),
        ("drift", THETA),
        ("kick", (1 - THETA) / 2),
        ("drift", 1 - 2 * THETA),
        ("kick", (1 - THETA) / 2),
        ("drift", THETA),
        ("kick", THETA / 2),
    ],
    "pefrl": [
        ("drift", XI),
        ("kick", (1 - 2 * LAMBDA) / 2),
        ("drift", CHI),
        ("kick", LAMBDA),
        ("drift", 1 - 2 * (CHI + XI)),
        ("kick", LAMBDA),
        ("drift", CHI),
        ("kick", (1 - 2 * LAMBDA) / 2),
        ("drift", XI),
    ],
}


def oscillator(integrator: str, x0: float = 1.0, v0: float = 0.0) -> World:
    """x'' = -x: 1 kg on a 1 N/m zero-rest-length anchor at the origin, no gravity."""
    world = World(gravity=NO_GRAVITY, integrator=integrator)
    world.spawn(Position(x0, 0, 0), Velocity(v0, 0, 0), Mass(1.0), Anchor((0, 0, 0), 1.0, 0.0))
    return world


def paper_matrix(integrator: str, z: float) -> np.ndarray:
    """One step's matrix on x'' = -x with dt = z, composed from the paper's drifts and kicks."""
    matrix = np.eye(2)
    for kind, c in PAPER_SEQUENCES[integrator]:
        part = [[1.0, c * z], [0.0, 1.0]] if kind == "drift" else [[1.0, 0.0], [-c * z, 1.0]]
        matrix = np.array(part) @ matrix
    return matrix


def measured_matrix(integrator: str, z: float, tolerance: float | None = None) -> np.ndarray:
    """One step's matrix on x'' = -x with dt = z, measured: its columns are the states after
    one step from (x, v) = (1, 0) and from (0, 1). ``tolerance`` is set on the integrator."""
    columns = []
    for x0, v0 in ((1.0, 0.0), (0.0, 1.0)):
        world = oscillator(integrator, x0, v0)
        if tolerance is not None:
            world.view.active_integrator().tolerance = tolerance
        world.step(z)
        columns.append([world.positions[0, 0], world.velocities[0, 0]])
    return np.array(columns).T


def fitted_order(dts: list[float], errors: list[float]) -> float:
    """Least-squares slope of log(error) against log(dt)."""
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


# --- order and error constant --------------------------------------------------------------------


def oscillator_errors(integrator: str, steps_per_period: list[int]) -> list[float]:
    """Phase-space distance from (cos t, -sin t) after 10 periods, for each step count."""
    errors = []
    for n in steps_per_period:
        world = oscillator(integrator)
        world.run(10 * n, 2 * math.pi / n)
        t = 20 * math.pi
        dx, dv = world.positions[0, 0] - math.cos(t), world.velocities[0, 0] + math.sin(t)
        errors.append(math.hypot(dx, dv))
    return errors


def kepler_errors(integrator: str, steps: list[int], eccentricity: float = 0.5) -> list[float]:
    """Distance of the relative position from Kepler's answer after half an orbit."""
    half = 0.5 * kepler_period()
    errors = []
    for n in steps:
        world = build_kepler(integrator, eccentricity)
        world.run(n, half / n)
        errors.append(float(np.linalg.norm(relative_position(world) - exact_kepler(half, 0.5))))
    return errors


OSCILLATOR_STEPS = [16, 32, 64, 128]  # per period: omega dt = 0.39 down to 0.049
KEPLER_STEPS = [128, 256, 512, 1024]  # per half orbit of e = 0.5


@pytest.mark.parametrize("integrator", SYMPLECTIC_4)
def test_order_four_on_the_oscillator_and_the_eccentric_kepler_orbit(integrator):
    # The phase-space distance (not x alone: at a turning point x is blind to the phase error
    # to first order) after 10 periods, and the position after half an e = 0.5 orbit from
    # pericentre. Every error is above 1e-10, a thousand times the rounding of these runs
    # (~1e-13), and the slope of a third- or fifth-order method would miss 4 by about 1.
    dts = [2 * math.pi / n for n in OSCILLATOR_STEPS]
    errors = oscillator_errors(integrator, OSCILLATOR_STEPS)
    assert min(errors) > 1e-10, errors
    assert fitted_order(dts, errors) == pytest.approx(4.0, abs=0.2), errors
    dts = [0.5 * kepler_period() / n for n in KEPLER_STEPS]
    errors = kepler_errors(integrator, KEPLER_STEPS)
    assert min(errors) > 1e-10, errors
    assert fitted_order(dts, errors) == pytest.approx(4.0, abs=0.2), errors
    assert integrator_class(integrator).convergence_order == 4


def test_pefrl_error_constant_is_far_below_forest_ruths():
    # Omelyan et al. give PEFRL about two orders of magnitude less error than Forest-Ruth at the
    # same dt. On the oscillator the phase error per step is set by the z^6 term of the trace,
    # c6 - (-1/360) with z = omega dt: 0.1323 for Forest-Ruth against 1.21e-4 for PEFRL, a ratio
    # of 1094, which the runs reproduce (~1100); on the eccentric orbit it is ~40. 10x is the
    # bound asked for; an error in one of PEFRL's coefficients makes it a method of order 2 or
    # 1, whose error at these steps is larger than Forest-Ruth's.
    fr = np.array(oscillator_errors("forest-ruth", OSCILLATOR_STEPS))
    pefrl = np.array(oscillator_errors("pefrl", OSCILLATOR_STEPS))
    assert np.all(fr > 500 * pefrl), fr / pefrl
    fr = np.array(kepler_errors("forest-ruth", KEPLER_STEPS))
    pefrl = np.array(kepler_errors("pefrl", KEPLER_STEPS))
    assert np.all(fr > 10 * pefrl), fr / pefrl


# --- energy over 10,000 periods ------------------------------------------------------------------


def energy_bound(integrator: str, z: float) -> float:
    """The largest |E/E0 - 1| on the oscillator from (x, v) = (1, 0), for omega dt = z.

    A symmetric symplectic step has a matrix [[a, b], [c, a]] with det 1; it keeps the quadratic
    -c x^2 + b v^2 exactly, so the orbit is the ellipse through (1, 0), on which
    E/E0 = x^2 + v^2 = r + (1 - r) x^2 with r = -c/b: it ranges between 1 and r.
    """
    (a, b), (c, d) = paper_matrix(integrator, z)
    assert a == pytest.approx(d, abs=1e-15)  # symmetric: a palindrome of drifts and kicks
    return abs(-c / b - 1.0)


@pytest.mark.parametrize("integrator", SYMPLECTIC_4)
def test_energy_stays_bounded_with_no_trend_over_ten_thousand_periods(integrator):
    # 16 steps a period (omega dt = 0.39): the bound is 2.0e-3 (Forest-Ruth) and 7.0e-5 (PEFRL).
    # Rounding adds a random walk of ~sqrt(160,000) eps = 1e-13 to the invariant. Over 10,000
    # periods the sampled phases cover the ellipse, so the maximum comes within 1 % of the
    # bound. The mean over 100 periods (1,600 samples of an oscillation of ~8 steps) departs
    # from the orbit's mean by ~1e-3 of the bound, so first and last agree to 1 % of it; RK4 at
    # this dt would lose 1e-5 of the energy a step (the whole energy over the run).
    n, periods, window = 16, 10_000, 100
    z = 2 * math.pi / n
    bound = energy_bound(integrator, z)
    world = oscillator(integrator)
    e0 = world.view.kinetic_energy() + world.view.potential_energy()

    def relative_errors(steps: int) -> np.ndarray:
        out = np.empty(steps)
        for i in range(steps):
            world.step(z)
            out[i] = (world.view.kinetic_energy() + world.view.potential_energy()) / e0 - 1.0
        return out

    first = relative_errors(window * n)
    world.run((periods - 2 * window) * n, z)
    last = relative_errors(window * n)
    both = np.concatenate([first, last])
    assert np.abs(both).max() <= bound * (1 + 1e-6) + 1e-12
    assert np.abs(both).max() >= 0.99 * bound
    assert abs(last.mean() - first.mean()) < 0.01 * bound
    assert world.frame == periods * n


# --- time reversibility --------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", [*SYMPLECTIC_4, "rk4"])
def test_flipping_the_velocities_retraces_the_orbit_back_to_the_start(integrator):
    # Three quarters of an e = 0.5 orbit forward (150 steps of T/200), velocities flipped, 150
    # steps more, flipped back. A symmetric method's step inverts exactly up to rounding: ~300
    # steps of eps (2e-16) each, amplified by the orbit's shear, measured 8e-15 m and 2e-14
    # m/s at most; 1e-12 (relative to a = 1 m and the pericentre speed, 1.94 m/s) leaves 50x.
    # A method that is not symmetric (RK4, the control here, or a splitting whose kicks are
    # out of order) returns with its accumulated local error, 3.6e-8 m for RK4.
    world = build_kepler(integrator, 0.5)
    start_p, start_v = world.positions.copy(), world.velocities.copy()
    dt = kepler_period() / 200
    world.run(150, dt)
    assert np.abs(world.positions - start_p).max() > 0.1  # it went somewhere and came back
    world.velocities = -world.velocities
    world.run(150, dt)
    world.velocities = -world.velocities
    p_error = np.abs(world.positions - start_p).max()
    v_error = np.abs(world.velocities - start_v).max()
    if integrator == "rk4":
        assert p_error > 1e-8
    else:
        assert p_error < 1e-12 and v_error < 1e-12 * 1.94


# --- force evaluations and their reuse -----------------------------------------------------------


def spring_pair(integrator: str, drag: bool = False) -> World:
    world = World(integrator=integrator)
    a = world.spawn(Position(0, 0, 0), Velocity(0, 0, 1), Mass(1.0))
    b = world.spawn(Position(1.2, 0, 0), Mass(2.0), *((Drag(0.1, 0.0),) if drag else ()))
    world.connect(a, b, stiffness=40.0, rest_length=1.0)
    return world


def nudge(world: World) -> None:
    """Move the second particle 5 cm along x, as a user would (through its component)."""
    world.component(int(world.entity_ids[1]), Position).value[0] += 0.05


def test_forest_ruth_reuses_its_end_forces_with_identical_results(monkeypatch):
    from motes.systems.integrators.forest_ruth import ForestRuth

    reused = spring_pair("forest-ruth")
    reused.run(200, 0.01)
    assert reused.view.evaluator.evaluations == 3 * 200 + 1  # three a step, plus the first start
    monkeypatch.setattr(ForestRuth, "forces_at_start", lambda self, columns, forces: False)
    fresh = spring_pair("forest-ruth")
    fresh.run(200, 0.01)
    assert fresh.view.evaluator.evaluations == 4 * 200
    assert np.array_equal(reused.positions, fresh.positions)
    assert np.array_equal(reused.velocities, fresh.velocities)


def test_forest_ruth_reevaluates_after_a_write_or_with_velocity_dependent_forces():
    world = spring_pair("forest-ruth")
    world.run(10, 0.01)
    nudge(world)  # the end forces are stale now
    before = world.view.evaluator.evaluations
    world.step(0.01)
    assert world.view.evaluator.evaluations == before + 4
    moved = spring_pair("forest-ruth")
    moved.run(10, 0.01)
    nudge(moved)
    moved.step(0.01)
    assert np.array_equal(world.positions, moved.positions)
    dragged = spring_pair("forest-ruth", drag=True)
    dragged.run(50, 0.01)
    assert dragged.view.evaluator.evaluations == 4 * 50


def test_pefrl_evaluates_four_times_a_step_and_skips_the_force_stage():
    # No PEFRL stage is at the step's start or end, so it needs no start forces: the world
    # skips the force stage, and the Force accumulators hold the last stage's forces.
    world = spring_pair("pefrl")
    world.run(100, 0.01)
    assert world.view.evaluator.evaluations == 4 * 100
    assert world.view.active_integrator().needs_start_forces is False


@pytest.mark.parametrize("integrator", [*SYMPLECTIC_4, "dopri5"])
def test_the_same_run_twice_gives_the_same_bits(integrator):
    runs = []
    for _ in range(2):
        world = build_kepler(integrator, 0.9)
        world.run(100, kepler_period() / 50)
        runs.append((world.positions.copy(), world.velocities.copy()))
    assert np.array_equal(runs[0][0], runs[1][0]) and np.array_equal(runs[0][1], runs[1][1])


# --- stability limits ----------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", SYMPLECTIC_4)
def test_stability_limit_is_where_the_measured_trace_leaves_minus_two_to_two(integrator):
    # The measured one-step matrix M has det 1 (symplectic) to rounding; its eigenvalues are on
    # the unit circle while |tr M| < 2 and one is real beyond 1 in modulus once |tr M| > 2. The
    # registered limit must be that crossing: |tr| - 2 changes sign between 1e-9 below and
    # above it (there |tr| - 2 is ~1e-8 or ~1e-9, to a rounding of ~1e-15 in the trace), and
    # no z below it is unstable (a grid of 200).
    limit = integrator_class(integrator).stable_omega_dt
    for z in np.linspace(0.01, limit * (1 - 1e-9), 200):
        m = measured_matrix(integrator, float(z))
        assert abs(np.linalg.det(m) - 1.0) < 1e-13
        assert abs(np.trace(m)) < 2.0
    assert abs(np.trace(measured_matrix(integrator, limit * (1 + 1e-9)))) > 2.0
    # And it matches the paper's coefficients composed here.
    assert np.allclose(paper_matrix(integrator, limit), measured_matrix(integrator, limit))


@pytest.mark.parametrize("integrator", SYMPLECTIC_4)
def test_just_below_the_limit_stays_on_its_ellipse_and_just_above_grows(integrator):
    # At 0.99 of the limit the orbit is the invariant ellipse -c x^2 + b v^2 = -c of M =
    # [[a, b], [c, a]] through (1, 0): its radius sqrt(x^2 + v^2) ranges between 1 and
    # sqrt(-c/b) (5.9 for Forest-Ruth, 0.30 for PEFRL so near the limit), which the amplitude
    # never leaves (1e-9 for rounding) and comes within 1 % of. At 1.01 of the limit the
    # spectral radius rho is 1.35 (Forest-Ruth) or 1.11 (PEFRL): within 3,000 steps the
    # amplitude passes 1e6, growing by rho per step at the end (the dominant eigenvector has
    # taken over).
    limit = integrator_class(integrator).stable_omega_dt
    z = 0.99 * limit
    (_, b), (c, _) = measured_matrix(integrator, z)
    far = math.sqrt(-c / b)
    world = oscillator(integrator)
    amplitude = []
    for _ in range(3000):
        world.step(z)
        amplitude.append(math.hypot(world.positions[0, 0], world.velocities[0, 0]))
    amplitude = np.array(amplitude)
    assert amplitude.max() <= max(1.0, far) * (1 + 1e-9)
    assert amplitude.min() >= min(1.0, far) * (1 - 1e-9)
    assert np.abs(amplitude - far).min() < 0.01 * abs(far - 1.0)  # the ellipse is traced
    amplitude = list(amplitude)
    z = 1.01 * limit
    rho = np.abs(np.linalg.eigvals(measured_matrix(integrator, z))).max()
    assert rho > 1.05
    world = oscillator(integrator)
    amplitude = []
    for _ in range(3000):
        world.step(z)
        amplitude.append(math.hypot(world.positions[0, 0], world.velocities[0, 0]))
        if amplitude[-1] > 1e6:
            break
    assert amplitude[-1] > 1e6
    assert amplitude[-1] / amplitude[-2] == pytest.approx(rho, rel=1e-3)


def dopri5_stability_function(z: complex) -> complex:
    """R(z) = 1 + z b^T (I - z A)^-1 1, from the module's tableau: what one DP5 step multiplies
    an eigen-component of y' = lambda y by, with z = lambda h."""
    from motes.systems.integrators.dopri5 import A, B

    stages = np.linalg.solve(np.eye(7) - z * A, np.ones(7))
    return 1.0 + z * (B @ stages)


def test_dopri5_tableau_has_the_stability_function_of_order_five():
    # b^T A^(k-1) 1 = 1/k! for k <= 5 is the order-5 condition for linear problems; 1/600 for
    # k = 6 is Dormand and Prince's, and the 7th stage (b_7 = 0) adds no z^7 term. A mistyped
    # tableau entry breaks one of these.
    from motes.systems.integrators.dopri5 import A, B, E

    power = np.ones(7)
    for k in range(1, 8):
        expected = 1 / math.factorial(k) if k <= 5 else (1 / 600 if k == 6 else 0.0)
        assert B @ power == pytest.approx(expected, rel=1e-12, abs=1e-15), k
        power = A @ power
    assert np.allclose(A.sum(axis=1), [0, 1 / 5, 3 / 10, 4 / 5, 8 / 9, 1, 1], atol=1e-15)
    assert abs(E.sum()) < 1e-16  # b and b* both sum to 1: the estimate vanishes on y' = 0


def test_dopri5_single_substep_limit_is_where_the_stability_function_reaches_one():
    # |R(iy)|^2 - 1 = y^6 (u^3 - 25 u^2 + 225 u - 200) / 360000, u = y^2: the registered limit
    # solves the cubic, and |R| crosses 1 there, measured on the integrator with an infinite
    # tolerance (one DP5 step a frame). The oscillator's matrix R(hJ) is normal (J is skew), so
    # its spectral radius is |R(i omega h)|; 1e-6 either side of the limit moves |R| by 5e-10,
    # far above the rounding (1e-16) of the measured matrix.
    limit = integrator_class("dopri5").stable_omega_dt
    u = limit * limit
    assert u**3 - 25 * u**2 + 225 * u - 200 == pytest.approx(0.0, abs=1e-12)
    assert abs(dopri5_stability_function(1j * limit)) == pytest.approx(1.0, abs=1e-15)
    for z, stable in ((limit * (1 - 1e-6), True), (limit * (1 + 1e-6), False)):
        rho = np.abs(np.linalg.eigvals(measured_matrix("dopri5", z, tolerance=math.inf))).max()
        assert (rho < 1.0) == stable, (z, rho)
        assert rho == pytest.approx(abs(dopri5_stability_function(1j * z)), abs=1e-14)
    for z in np.linspace(0.01, limit * (1 - 1e-6), 100):
        assert abs(dopri5_stability_function(1j * z)) < 1.0
    assert integrator_class("dopri5").adaptive and not integrator_class("pefrl").adaptive


def test_dopri5_fixed_step_decays_below_its_limit_and_grows_above_it():
    # With one DP5 step a frame the amplitude sqrt(x^2 + v^2) is multiplied by exactly |R| a
    # step (the matrix is normal): at 0.99 and 1.01 of the limit |R| = 1 -+ 5e-6, so 5,000
    # steps shrink or grow it by ~2.5 %, equal to |R|^5000 to rounding (1e-10 over the run).
    limit = integrator_class("dopri5").stable_omega_dt
    for factor in (0.99, 1.01):
        z = factor * limit
        world = oscillator("dopri5")
        world.view.active_integrator().tolerance = math.inf
        world.run(5000, z)
        amplitude = math.hypot(world.positions[0, 0], world.velocities[0, 0])
        expected = abs(dopri5_stability_function(1j * z)) ** 5000
        assert amplitude == pytest.approx(expected, rel=1e-10)
        assert (amplitude < 0.985) if factor < 1 else (amplitude > 1.015)
        assert world.view.active_integrator().mean_substeps == 1.0
