"""One run of a user's scene for the study and the tuner: an integrator and a dt, sampled at the
frames that every run of the sweep shares, so that runs at different dt can be compared.

A run builds the scene's world with the integrator (and, for dopri5, the tolerance) and the dt
of the run, takes ``steps`` steps between compared frames and keeps every particle's position
at each (float64 (frames, N, 3), m). Its error is the largest distance over all particles and
compared frames from a reference run's positions; blowing up is a result (error inf), not a
failure. These functions run as tasks (see :mod:`motes.study.pool`): they take plain data
and return plain data.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from motes.ecs.errors import BlowUpError, MotesError
from motes.ecs.world import World
from motes.scene.build import build_world
from motes.scene.schema import Scene
from motes.study.pool import one_run

REFERENCE_INTEGRATOR = "rk4"
TIMING_FLOOR = 0.05
"""s: runs shorter than this are repeated, so that the wall time of short runs is not noise."""
REPEATS = 5


@dataclass(frozen=True)
class Method:
    """An integrator by name; ``tolerance`` (m) for an adaptive one (None: its default)."""

    integrator: str
    tolerance: float | None = None

    @property
    def label(self) -> str:
        """How reports name it: ``dopri5 (tolerance 1e-06)`` or the integrator's name."""
        if self.tolerance is None:
            return self.integrator
        return f"{self.integrator} (tolerance {self.tolerance:g})"


@dataclass(frozen=True)
class Plan:
    """Steps of ``dt`` s: ``steps`` between two compared frames, ``frames`` compared frames after
    the start (the start itself is the same for every run and is not compared)."""

    dt: float
    steps: int
    frames: int

    @property
    def horizon(self) -> float:
        """Simulated time covered, s."""
        return self.dt * self.steps * self.frames

    def finer(self, factor: int) -> Plan:
        """The same frames with ``factor`` times as many steps of 1 / ``factor`` the dt."""
        return Plan(self.dt / factor, self.steps * factor, self.frames)


@dataclass(frozen=True)
class RunStats:
    """What a run cost and did: wall seconds of stepping (on the worker that ran it), force
    evaluations, relative energy drift, whether it blew up, dopri5's mean substeps (else 1)."""

    seconds: float
    force_evaluations: int
    energy_drift: float
    blew_up: bool
    substeps: float


def refuse_emitters(scene: Any) -> None:
    """Stop a study or a tuning of a scene that spawns particles while it runs: changing dt would
    change what is spawned, so no two runs would be of the same world.

    A scene with ``[[emitters]]`` is refused with one line.
    """
    if getattr(scene, "emitters", None):
        raise MotesError(
            f"{scene.source}: [[emitters]]: a scene that spawns particles cannot be studied or "
            "tuned (changing dt changes what is spawned)"
        )


def configured(scene: Scene, method: Method, dt: float) -> Scene:
    """``scene`` run with ``method`` at ``dt`` s (the names are the study's, already checked)."""
    settings = replace(scene.settings, integrator=method.integrator, dt=dt)
    settings = replace(settings, tolerance=method.tolerance)
    return replace(scene, settings=settings)


def energy(world: World) -> float:
    """Kinetic plus potential energy, J."""
    return world.view.kinetic_energy() + world.view.potential_energy()


def drift(start: float, end: float) -> float:
    """(E_end - E_0) / |E_0|, or E_end - E_0 (J) when E_0 = 0."""
    return (end - start) / abs(start) if start != 0.0 else end - start


def simulate(scene: Scene, method: Method, plan: Plan) -> tuple[np.ndarray, RunStats]:
    """Run ``scene`` with ``method`` by ``plan``: positions at the compared frames (m, NaN from
    a blow-up on) and the run's statistics. Only the stepping is timed; a run shorter than
    :data:`TIMING_FLOOR` s is repeated (up to :data:`REPEATS` times) and timed by its fastest."""
    with one_run() as worker:
        setup = configured(scene, method, plan.dt)
        build_world(setup)[0].run(2, plan.dt)  # loads the kernels before the clock starts
        positions, stats = run_once(setup, plan, worker)
        times = [stats.seconds]
        while sum(times) < TIMING_FLOOR and len(times) < REPEATS:
            times.append(run_once(setup, plan, worker)[1].seconds)
    return positions, replace(stats, seconds=min(times))


def run_once(setup: Scene, plan: Plan, worker: bool) -> tuple[np.ndarray, RunStats]:
    """One timed run of the configured scene ``setup``."""
    world, _ = build_world(setup)
    integrator = world.view.active_integrator()
    governor = world.view.evaluator.governor
    if worker and governor is not None:
        governor.pin(False)  # one thread a run on a worker: the cores belong to the workers
    positions = np.full((plan.frames, world.particle_count(), 3), np.nan)
    start_energy, blew_up = energy(world), False
    started = time.perf_counter()
    try:
        for frame in range(plan.frames):
            world.run(plan.steps, plan.dt)
            positions[frame] = world.positions
    except BlowUpError:
        blew_up = True
    seconds = time.perf_counter() - started
    end_energy = math.nan if blew_up else energy(world)
    substeps = float(getattr(integrator, "mean_substeps", 1.0)) if integrator.adaptive else 1.0
    stats = RunStats(
        seconds,
        world.view.evaluator.evaluations,
        drift(start_energy, end_energy),
        blew_up,
        substeps,
    )
    return positions, stats


def distance(positions: np.ndarray, reference: np.ndarray) -> float:
    """Largest distance (m) over particles and compared frames; inf if any is not finite."""
    if positions.size == 0:
        return 0.0
    largest = float(np.max(np.linalg.norm(positions - reference, axis=2)))
    return largest if math.isfinite(largest) else math.inf


def reference_positions(scene: Scene, plan: Plan) -> np.ndarray:
    """Task: the reference run's positions, RK4 by ``plan``."""
    return simulate(scene, Method(REFERENCE_INTEGRATOR), plan)[0]


def change(coarse: np.ndarray, fine: np.ndarray) -> float:
    """Task: how far (m) halving the reference's dt moves it: its convergence check."""
    return distance(coarse, fine)


def judged_run(
    scene: Scene, method: Method, plan: Plan, reference: np.ndarray
) -> tuple[float, RunStats]:
    """Task: one run and its error (m) against ``reference``."""
    positions, stats = simulate(scene, method, plan)
    return distance(positions, reference), stats
