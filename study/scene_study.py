"""``motes study SCENE``: every integrator on the user's own scene over a sweep of dt.

The runs are compared at frame times that all of them step through: multiples of the common
frame spacing of the swept dt (the coarsest dt when each dt divides it), thinned to about every
1/60 s of simulated time (every such frame when they are coarser). Each run's error is the
largest distance over all particles and compared frames from a reference: RK4 at a dt at least
:data:`REFERENCE_FACTOR` times finer than the finest swept dt, checked by halving its dt once
more. The check passes when halving moves it by less than 1/:data:`CONVERGENCE_RATIO` of the
smallest error it judges (errors below :data:`ROUNDING` m are rounding, not judged).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

from motes.ecs.errors import MotesError
from motes.ecs.stability import estimate
from motes.scene.build import build_world
from motes.scene.schema import Scene
from motes.study.pool import Call, Chain, Pool, Progress, Shared, drive
from motes.study.rows import StudyRow, integrator_names
from motes.study.scene_runs import (
    Method,
    Plan,
    change,
    configured,
    judged_run,
    reference_positions,
    refuse_emitters,
)

POWERS = tuple(range(2, -7, -1))
"""Default sweep: the scene's dt times 2^k for these k, coarsest first."""
HORIZON_CAP = 2.0
"""s: the default horizon is the scene's whole run, at most this."""
COMPARE_EVERY = 1 / 60
"""s of simulated time between compared frames (or every common frame, when coarser)."""
REFERENCE_FACTOR = 16
CONVERGENCE_RATIO = 100.0
ROUNDING = 1e-10
"""m: errors below this are rounding; the reference's check does not judge them."""
MAX_SPACING = 1024
"""The largest multiple of the coarsest dt searched for a frame time every dt steps through."""


@dataclass(frozen=True)
class SceneSweep:
    """What to run: ``scene`` (``label``: as the user named it), the methods, the dts (s, coarsest
    first), the compared frames (every ``spacing`` s, ``frames`` of them) and the reference's
    dt."""

    scene: Scene
    label: str
    methods: tuple[Method, ...]
    dts: tuple[float, ...]
    spacing: float
    frames: int
    reference_steps: int
    """Reference steps per compared frame."""

    @property
    def horizon(self) -> float:
        """The simulated time compared, s (the horizon asked for, down to a compared frame)."""
        return self.spacing * self.frames

    def plan(self, dt: float) -> Plan:
        return Plan(dt, round(self.spacing / dt), self.frames)

    @property
    def reference(self) -> Plan:
        return Plan(self.spacing / self.reference_steps, self.reference_steps, self.frames)


@dataclass(frozen=True)
class ReferenceCheck:
    """The reference (RK4 at ``dt`` s) and how far halving its dt moved it, ``change`` m."""

    dt: float
    change: float
    smallest_error: float | None
    """The smallest error (m, above :data:`ROUNDING`) it judged; None if there was none."""

    @property
    def converged(self) -> bool:
        limit = ROUNDING if self.smallest_error is None else self.smallest_error
        return self.change < limit / CONVERGENCE_RATIO

    def sentence(self) -> str:
        """One line: the reference, its check and the verdict."""
        head = f"RK4 at dt = {self.dt:.4g} s; halving its dt moves it by {self.change:.2e} m"
        if self.smallest_error is None:
            judged = f"no error above {ROUNDING:g} m to judge"
            return f"{head}; {judged}" + ("" if self.converged else ": NOT converged")
        ratio = self.change / self.smallest_error
        verdict = "converged" if self.converged else "did NOT converge"
        return (
            f"{head}, {ratio:.2g} of the smallest error it judges ({self.smallest_error:.2e} m; "
            f"must be under 1/{CONVERGENCE_RATIO:g}): {verdict}"
        )


@dataclass(frozen=True)
class SceneStudyResult:
    """The rows of a scene study, its reference check, each integrator's predicted dt_max (s,
    inf: none) from ``motes check``, and the wall time of the whole study, s."""

    sweep: SceneSweep
    rows: list[StudyRow]
    reference: ReferenceCheck
    dt_max: dict[str, float]
    seconds: float
    workers: int = 1
    notes: list[str] = field(default_factory=list)


def methods_for(scene: Scene, names: list[str] | None) -> tuple[Method, ...]:
    """The methods: ``names`` (checked) or every registered integrator; dopri5 at the scene's
    tolerance when the scene sets one."""
    known = integrator_names()
    chosen = known if names is None else names
    for name in chosen:
        if name not in known:
            raise MotesError(f"--integrators: unknown integrator {name!r} (known: "
                             f"{', '.join(known)})")  # fmt: skip
    tolerance = scene.settings.tolerance
    return tuple(Method(n, tolerance if n == scene.settings.integrator else None) for n in chosen)


def scene_run_time(scene: Scene) -> float:
    """The scene's whole run, s."""
    return scene.settings.dt * scene.settings.frames


def horizon_for(scene: Scene, horizon: float | None) -> float:
    """``horizon`` (s, checked: > 0 and within the scene's run) or the default."""
    run = scene_run_time(scene)
    if horizon is None:
        return min(run, HORIZON_CAP)
    if not horizon > 0 or not math.isfinite(horizon):
        raise MotesError(f"--horizon: must be > 0 s, got {horizon}")
    if horizon > run * (1 + 1e-12):
        raise MotesError(f"--horizon: {horizon:g} s is beyond the scene's run ({run:g} s)")
    return horizon


def divides(whole: float, part: float) -> bool:
    """Whether ``part`` s goes into ``whole`` s a whole number of times, to rounding."""
    count = round(whole / part)
    return count >= 1 and abs(count * part - whole) <= 1e-9 * whole


def common_spacing(dts: tuple[float, ...]) -> float:
    """The compared-frame spacing: every dt steps through it, about every 1/60 s."""
    coarsest = max(dts)
    for multiple in range(1, MAX_SPACING + 1):
        spacing = coarsest * multiple
        if all(divides(spacing, dt) for dt in dts):
            break
    else:
        shown = ", ".join(f"{dt:g}" for dt in dts)
        raise MotesError(f"--dts: {shown} s share no frame time: each dt must divide a common one")
    return spacing * max(1, math.floor(COMPARE_EVERY / spacing + 1e-9))


def plan_sweep(
    scene: Scene,
    label: str,
    integrators: list[str] | None = None,
    dts: list[float] | None = None,
    horizon: float | None = None,
) -> SceneSweep:
    """Check the options against ``scene`` and lay out the sweep (see the module)."""
    refuse_emitters(scene)
    if dts is None:
        dts = [scene.settings.dt * 2.0**k for k in POWERS]
    if not dts or any(not (dt > 0 and math.isfinite(dt)) for dt in dts):
        raise MotesError(f"--dts: every dt must be > 0 s, got {dts}")
    ordered = tuple(sorted(set(dts), reverse=True))
    spacing = common_spacing(ordered)
    length = horizon_for(scene, horizon)
    frames = math.floor(length / spacing + 1e-9)
    if frames < 1:
        raise MotesError(f"--horizon: {length:g} s is shorter than one compared frame "
                         f"({spacing:g} s)")  # fmt: skip
    finest = ordered[-1] / REFERENCE_FACTOR
    steps = math.ceil(spacing / finest - 1e-9)
    methods = methods_for(scene, integrators)
    return SceneSweep(scene, label, methods, ordered, spacing, frames, steps)


def predicted_limits(scene: Scene, methods: tuple[Method, ...]) -> dict[str, float]:
    """``motes check``'s dt_max (s, inf: no limit) of each integrator on ``scene``."""
    limits = {}
    for method in methods:
        world, _ = build_world(configured(scene, method, scene.settings.dt))
        limits[method.integrator] = estimate(world.view, scene.settings.dt).dt_max
    return limits


def study_scene(
    sweep: SceneSweep, pool: Pool, progress: Progress | None = None
) -> SceneStudyResult:
    """Run the sweep on ``pool``: one task per run, the reference and its check as two more."""
    started = time.perf_counter()
    shared = Shared(pool)
    scene = sweep.scene
    reference = shared.task("reference", Call(reference_positions, (scene, sweep.reference)))
    finer = shared.task("check", Call(reference_positions, (scene, sweep.reference.finer(2))))

    def run(method: Method, dt: float) -> Chain:
        error, stats = yield Call(judged_run, (scene, method, sweep.plan(dt), reference))
        return StudyRow(
            sweep.label, scene.name, method.integrator, dt, error, stats.seconds,
            stats.force_evaluations, stats.energy_drift, stats.blew_up, stats.substeps,
        )  # fmt: skip

    def check() -> Chain:
        return (yield Call(change, (reference, finer)))

    chains = [run(m, dt) for m in sweep.methods for dt in sweep.dts]
    *rows, moved = drive(pool, [*chains, check()], progress, shared)
    judged = [r.error for r in rows if math.isfinite(r.error) and r.error >= ROUNDING]
    smallest = min(judged) if judged else None
    verdict = ReferenceCheck(sweep.reference.dt, moved, smallest)
    limits = predicted_limits(scene, sweep.methods)
    seconds = time.perf_counter() - started
    return SceneStudyResult(sweep, rows, verdict, limits, seconds, getattr(pool, "workers", 1))
