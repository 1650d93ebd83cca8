"""dopri5, the adaptive Dormand-Prince 5(4): accuracy for its cost on an eccentric orbit against
fixed-step RK4, control by the tolerance, the frame dt kept, substeps landing on the frame end,
first-same-as-last accounting, restarts, and stability at any frame dt.

Each test states the physics it checks and why its tolerance separates right from wrong.
(Its single-substep stability limit is checked in test_high_order_integrators.py.)
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from motes.components import Anchor, Damping, Mass, Position, Velocity
from motes.ecs import World
from motes.ecs.stability import estimate
from motes.study.problems import build_kepler, exact_kepler, kepler_period, relative_position

ECCENTRICITY = 0.9  # pericentre 0.1 m at 4.9 m/s, apocentre 1.9 m at 0.26 m/s: 19x in distance
FRAMES = 64  # per orbit


def kepler_run(integrator: str, frames: int, tolerance: float | None = None) -> tuple[float, int]:
    """One whole e = 0.9 orbit from pericentre in ``frames`` frames: (error m, force evaluations).

    The error is the distance of the relative position from Kepler's answer.
    """
    world = build_kepler(integrator, ECCENTRICITY)
    if tolerance is not None:
        world.view.active_integrator().tolerance = tolerance
    period = kepler_period()
    world.run(frames, period / frames)
    error = float(np.linalg.norm(relative_position(world) - exact_kepler(period, ECCENTRICITY)))
    return error, world.view.evaluator.evaluations


def oscillator(x0: float = 1.0, tolerance: float | None = None) -> World:
    """x'' = -x: 1 kg on a 1 N/m zero-rest-length anchor, no gravity, integrated by dopri5."""
    world = World(gravity=(0.0, 0.0, 0.0), integrator="dopri5")
    world.spawn(Position(x0, 0, 0), Velocity(0, 0, 0), Mass(1.0), Anchor((0, 0, 0), 1.0, 0.0))
    if tolerance is not None:
        world.view.active_integrator().tolerance = tolerance
    return world


def test_reaches_a_micrometre_on_the_eccentric_orbit_for_a_fraction_of_rk4s_evaluations():
    # dopri5 at tolerance 1e-9 ends one e = 0.9 orbit within 1e-6 m of Kepler's answer (4e-7)
    # with 1,567 force evaluations: it takes small substeps only around pericentre. Fixed-step
    # RK4 must resolve the pericentre at every step: at ten times that cost (3,918 steps) it
    # still errs by 5e-5 m, and as its error falls as dt^4, reaching 1e-6 m takes (51)^(1/4) =
    # 2.7 times more again (about 10,200 steps, 41,000 evaluations). Without the controller (a
    # fixed DP5 step a frame) the orbit is lost at 64 frames an orbit (16 m off).
    error, evaluations = kepler_run("dopri5", FRAMES, tolerance=1e-9)
    assert error < 1e-6
    rk4_steps = math.ceil(10 * evaluations / 4)
    rk4_error, rk4_evaluations = kepler_run("rk4", rk4_steps)
    assert rk4_evaluations >= 10 * evaluations
    assert rk4_error > 10 * 1e-6
    fixed_error, _ = kepler_run("dopri5", FRAMES, tolerance=math.inf)
    assert fixed_error > 1e-3


def test_error_shrinks_with_the_tolerance_about_tenfold_a_decade():
    # The controller holds each substep's estimated error to the tolerance, and the estimate
    # (the embedded fourth-order solution's error, ~h^5) overstates that of the fifth-order
    # solution kept (~h^6), so the global error goes nearly as the tolerance itself: measured
    # 12x per decade. A controller driven by the wrong exponent, or an estimate of the wrong
    # order, moves it by 10^0.8 = 6.3 or less; 8x separates them.
    tolerances = [1e-6, 1e-7, 1e-8, 1e-9, 1e-10]
    runs = [kepler_run("dopri5", FRAMES, tolerance=t) for t in tolerances]
    errors = np.array([e for e, _ in runs])
    evaluations = np.array([n for _, n in runs])
    assert np.all(errors[:-1] > 8.0 * errors[1:]), errors
    assert np.all(np.diff(evaluations) > 0), evaluations  # more accuracy costs more substeps


def test_frame_dt_is_kept_and_substeps_land_exactly_on_the_frame_end():
    # Frames of 1 s on x'' = -x are above one substep's limit (0.997): every frame takes
    # about 40 substeps. If their sum missed the frame end by 1e-8 s, the state would be ~1e-8
    # off (cos t, -sin t), which the tolerance of 1e-11 (errors measured at 5e-11 over these
    # 20 s) would show against the bound of 1e-9.
    world = oscillator(tolerance=1e-11)
    dt, time = 1.0, 0.0
    integrator = world.view.active_integrator()
    for _ in range(20):
        world.step(dt)
        time += dt
        assert world.time == time and world.view.last_dt == dt
        assert integrator.substeps > 1
        t = world.time
        assert abs(world.positions[0, 0] - math.cos(t)) < 1e-9
        assert abs(world.velocities[0, 0] + math.sin(t)) < 1e-9
    assert integrator.converged


def test_substep_counts_and_force_evaluations_are_accounted_for():
    # First same as last: a substep costs 6 evaluations (the 7th stage is the next substep's
    # first), a rejected one 6 too; the force stage adds one on the first frame only, since the
    # last stage of a frame is reused as the next frame's start (the state is unchanged between).
    world = build_kepler("dopri5", ECCENTRICITY)
    integrator = world.view.active_integrator()
    integrator.tolerance = 1e-8
    dt = kepler_period() / FRAMES
    counted, per_step = 1, []
    for _ in range(FRAMES):
        world.step(dt)
        counted += 6 * (integrator.substeps + integrator.rejected)
        per_step.append(integrator.substeps)
    assert world.view.evaluator.evaluations == counted
    assert integrator.steps == FRAMES
    assert integrator.substeps_total == sum(per_step)
    assert integrator.mean_substeps == sum(per_step) / FRAMES
    assert min(per_step) == 1 and max(per_step) > 5  # one near apocentre, many at pericentre


def test_end_forces_are_reused_only_while_the_state_is_unchanged(monkeypatch):
    from motes.systems.integrators.dopri5 import DormandPrince5

    dt = kepler_period() / FRAMES

    def run(damped: bool = False) -> tuple[World, int]:
        """20 frames: (world, the evaluations of its substeps alone)."""
        world = build_kepler("dopri5", ECCENTRICITY)
        if damped:
            world.add_component(int(world.entity_ids[1]), Damping(0.9))
        integrator, substep_evaluations = world.view.active_integrator(), 0
        for _ in range(20):
            world.step(dt)
            substep_evaluations += 6 * (integrator.substeps + integrator.rejected)
        return world, substep_evaluations

    reused, substep_evaluations = run()
    assert reused.view.evaluator.evaluations == 1 + substep_evaluations
    monkeypatch.setattr(DormandPrince5, "forces_at_start", lambda self, columns, forces: False)
    fresh, _ = run()
    assert fresh.view.evaluator.evaluations == reused.view.evaluator.evaluations + 19
    assert np.array_equal(reused.positions, fresh.positions)
    assert np.array_equal(reused.velocities, fresh.velocities)
    monkeypatch.undo()
    # Damping scales the velocities after the step: the last stage no longer matches the
    # state, so every frame's force stage runs.
    damped, substep_evaluations = run(damped=True)
    assert damped.view.evaluator.evaluations == 20 + substep_evaluations


def test_a_restart_from_a_saved_state_equals_the_unbroken_run_bit_for_bit():
    # Nothing carries from one frame step to the next but the state: each starts its substeps
    # from the whole dt again. So a fresh world given the positions and velocities of frame 40
    # (the same frame dt, tolerance and models) reproduces frames 41 to 80, through the next
    # pericentre (frame 64), exactly, though the unbroken run reused its end-of-frame forces
    # where the fresh one evaluates them.
    dt, tolerance = kepler_period() / FRAMES, 1e-8
    unbroken = build_kepler("dopri5", ECCENTRICITY)
    unbroken.view.active_integrator().tolerance = tolerance
    unbroken.run(40, dt)
    saved = unbroken.positions.copy(), unbroken.velocities.copy()
    unbroken.run(40, dt)
    restarted = build_kepler("dopri5", ECCENTRICITY)
    restarted.view.active_integrator().tolerance = tolerance
    restarted.positions, restarted.velocities = saved
    restarted.run(40, dt)
    assert np.array_equal(restarted.positions, unbroken.positions)
    assert np.array_equal(restarted.velocities, unbroken.velocities)
    assert restarted.view.active_integrator().substeps_total > 80  # it did substep


def test_stays_bounded_at_ten_times_the_single_substep_limit():
    # At omega dt = 10 per frame (10x one substep's limit) the substeps shrink to the tolerance
    # (40 a frame) and the amplitude sqrt(x^2 + v^2) stays 1 to within the accumulated error:
    # 4,000 substeps each held to 1e-6 could lose at most ~4e-3, measured 2.7e-4 (the estimate
    # overstates the kept solution's error). A fixed DP5 step there has |R(10 i)| = 1465 and
    # overflows float32 within 13 frames.
    world = oscillator()
    amplitudes = []
    for _ in range(100):
        world.step(10.0)
        amplitudes.append(math.hypot(world.positions[0, 0], world.velocities[0, 0]))
    assert np.abs(np.array(amplitudes) - 1.0).max() < 1e-3
    assert world.view.active_integrator().mean_substeps > 10
    prediction = estimate(world.view, 10.0)
    assert prediction.stable and math.isinf(prediction.dt_max)
    assert "adaptive" in prediction.sentence()


def test_smallest_substep_bounds_the_work_of_a_frame():
    # A tolerance no substep can meet (1e-18, below rounding) must not loop forever: the
    # substeps shrink to dt / max_substeps and are then taken anyway, and the step says so.
    world = oscillator(tolerance=1e-18)
    integrator = world.view.active_integrator()
    integrator.max_substeps = 40
    world.step(1.0)
    assert not integrator.converged
    assert 40 <= integrator.substeps <= 41 and integrator.rejected < 20
    assert abs(world.positions[0, 0] - math.cos(1.0)) < 1e-9
    integrator.tolerance = 0.0
    with pytest.raises(ValueError, match="tolerance"):
        world.step(1.0)


def test_immovable_particles_do_not_move():
    # Inverse mass 0: every stage's velocity change is 0 * force, so the velocity is exactly
    # kept and a particle at rest stays exactly put, while its spring partner swings.
    world = World(integrator="dopri5")
    post = world.spawn(Position(0.0, 0.0, 1.0), Mass(math.inf))
    bob = world.spawn(Position(0.5, 0.0, 1.0), Mass(1.0))
    world.connect(post, bob, stiffness=200.0, rest_length=0.4)
    world.run(200, 0.01)
    assert world.positions[0].tolist() == [0.0, 0.0, 1.0]
    assert world.velocities[0].tolist() == [0.0, 0.0, 0.0]
    assert world.positions[1, 2] < 0.9


def test_a_blow_up_is_not_blamed_on_the_frame_dt():
    # The guard's usual advice (dt against one step's limit) would be wrong for an adaptive
    # method: at omega dt = 10 dopri5 is stable (above), so the message must not say otherwise.
    from motes.systems.guard import likely_cause

    cause = likely_cause(oscillator().view, 10.0)
    assert "sizes its substeps" in cause and "stable below" not in cause
