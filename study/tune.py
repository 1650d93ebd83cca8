"""``motes tune``: the cheapest integrator and dt that keep a scene within an error tolerance.

Candidates. The scene's frame interval is its dt times ``record_every``; the tuner tries
dt = interval / n for n in :func:`substep_counts` (1, 2, 3, 4, 6, 8, 12, ... up to 1024 or
``max_substeps``), so that ``record_every = n`` keeps the recorded frame rate, with every
registered integrator (dopri5 at each tolerance of :data:`ADAPTIVE_TOLERANCES`), skipping the dt
that ``motes check`` predicts unstable. Errors are compared at every recorded frame time within
the horizon.

The search. For each method the candidates go from n = 1 up and stop at the first that meets the
target: a fixed-step method's cost, n times its evaluations a step, grows with n, so that one is
the method's cheapest. dopri5's cost is at least 6 n evaluations a frame and grows with n too,
except where its substeps are set by the tolerance rather than by n (then a larger n costs about
the same). Cheapest means the fewest force evaluations per simulated second; ties go to wall time.

The reference. A candidate with n substeps is judged against RK4 with L = the power of two at
least :data:`REFERENCE_FACTOR` n substeps a frame, whose check is RK4 with 2 L: the reference has
converged when the check moves it by less than the target / :data:`CONVERGENCE_RATIO`. Halving
the step of a method of order p >= 1 moves it by at least half its own error, so the reference
is within twice that move of the true motion: a candidate meets the target when its error plus
twice the move is within it (and, with ``energy``, when its energy drift is within that).
"""

from __future__ import annotations

import math
import time
from collections.abc import Hashable
from dataclasses import dataclass, replace

from motes.ecs.errors import MotesError
from motes.ecs.registry import integrator_class
from motes.ecs.stability import estimate
from motes.scene.build import build_world
from motes.scene.schema import Scene
from motes.study.pool import Call, Chain, Pool, Progress, Shared, drive
from motes.study.rows import integrator_names
from motes.study.scene_runs import (
    Method,
    Plan,
    RunStats,
    change,
    configured,
    judged_run,
    reference_positions,
    refuse_emitters,
)
from motes.study.scene_study import CONVERGENCE_RATIO, REFERENCE_FACTOR, horizon_for

MAX_SUBSTEPS = 1024
ADAPTIVE_TOLERANCES = tuple(10.0**-k for k in range(3, 13))
"""dopri5's tolerances tried: 1e-3 down to 1e-12 by decades."""
REFERENCE_BOUND = 2.0
"""The reference is within this many times its check's move of the true motion (order >= 1)."""


def substep_counts(most: int) -> list[int]:
    """1, 2, 3, 4, 6, 8, 12, 16, ...: the powers of two and three times them, up to ``most``."""
    counts = {2**k for k in range(11)} | {3 * 2**k for k in range(10)}
    return sorted(n for n in counts if n <= most)


def reference_level(substeps: int) -> int:
    """The reference's substeps a frame for a candidate with ``substeps``: a power of two, at
    least :data:`REFERENCE_FACTOR` times as many."""
    return 2 ** math.ceil(math.log2(REFERENCE_FACTOR * substeps))


@dataclass(frozen=True)
class TuneSetup:
    """What to search: the scene (``label`` as the user named it), the target error (m) and
    energy drift (relative, None: any), the frame ``interval`` (s) and the compared ``frames``."""

    scene: Scene
    label: str
    target: float
    energy: float | None
    interval: float
    frames: int
    substeps: tuple[int, ...]
    methods: tuple[Method, ...]

    @property
    def horizon(self) -> float:
        return self.interval * self.frames

    def plan(self, substeps: int) -> Plan:
        """``substeps`` steps of interval / substeps a frame."""
        return Plan(self.interval / substeps, substeps, self.frames)


@dataclass(frozen=True)
class Candidate:
    """One run of the search: ``substeps`` a frame, its error (m) against the reference with
    ``level`` substeps a frame, and that reference's check (the move, m; None: not checked)."""

    method: Method
    substeps: int
    error: float
    stats: RunStats
    level: int
    moved: float | None = None

    def cost(self) -> tuple[int, float]:
        """What "cheapest" sorts by: force evaluations, then wall time."""
        return self.stats.force_evaluations, self.stats.seconds


@dataclass(frozen=True)
class Search:
    """One method's search: its cheapest verified candidate, the first that met the target
    against a reference that did not converge, the closest run, and how many runs it took."""

    method: Method
    found: Candidate | None
    unverified: Candidate | None
    closest: Candidate | None
    runs: int


@dataclass(frozen=True)
class TuneResult:
    """Every method's search, the choice (None when there is none) and why not, the time, s."""

    setup: TuneSetup
    searches: list[Search]
    choice: Candidate | None
    failure: str | None
    seconds: float
    workers: int = 1


def methods_for(names: list[str] | None) -> tuple[Method, ...]:
    """Every registered integrator (or ``names``, checked); adaptive ones at each tolerance."""
    known = integrator_names()
    chosen = known if names is None else names
    methods: list[Method] = []
    for name in chosen:
        if name not in known:
            raise MotesError(f"--integrators: unknown integrator {name!r} (known: "
                             f"{', '.join(known)})")  # fmt: skip
        if integrator_class(name).adaptive:
            methods += [Method(name, tolerance) for tolerance in ADAPTIVE_TOLERANCES]
        else:
            methods.append(Method(name))
    return tuple(methods)


def plan_tune(
    scene: Scene,
    label: str,
    target: float,
    horizon: float | None = None,
    energy: float | None = None,
    max_substeps: int = MAX_SUBSTEPS,
    integrators: list[str] | None = None,
) -> TuneSetup:
    """Check the options against ``scene`` and lay out the search."""
    refuse_emitters(scene)
    if not (target > 0 and math.isfinite(target)):
        raise MotesError(f"--tolerance: must be > 0 m, got {target}")
    if energy is not None and not (energy > 0 and math.isfinite(energy)):
        raise MotesError(f"--energy: must be > 0, got {energy}")
    if max_substeps < 1:
        raise MotesError(f"--max-substeps: must be >= 1, got {max_substeps}")
    interval = scene.settings.dt * scene.settings.record_every
    length = horizon_for(scene, horizon)
    frames = math.floor(length / interval + 1e-9)
    if frames < 1:
        raise MotesError(f"--horizon: {length:g} s is shorter than one recorded frame "
                         f"({interval:g} s)")  # fmt: skip
    counts = tuple(substep_counts(max_substeps))
    return TuneSetup(
        scene, label, target, energy, interval, frames, counts, methods_for(integrators)
    )


class References:
    """The reference runs, one per level, and their checks, each submitted once for all chains."""

    def __init__(self, shared: Shared, setup: TuneSetup) -> None:
        self.shared, self.setup = shared, setup

    def positions(self, level: int) -> object:
        plan = self.setup.plan(level)
        key: Hashable = ("reference", level)
        return self.shared.task(key, Call(reference_positions, (self.setup.scene, plan)))

    def check(self, level: int) -> object:
        coarse, fine = self.positions(level), self.positions(2 * level)
        return self.shared.task(("check", level), Call(change, (coarse, fine)))


def stable_substeps(setup: TuneSetup, method: Method) -> list[int]:
    """The candidate substep counts that ``motes check`` predicts stable for ``method``."""
    world, _ = build_world(configured(setup.scene, method, setup.interval))
    return [n for n in setup.substeps if estimate(world.view, setup.interval / n).stable]


def within(setup: TuneSetup, candidate: Candidate, margin: float = 0.0) -> bool:
    """Whether ``candidate`` meets the target with ``margin`` m to spare (and the energy bound)."""
    if candidate.stats.blew_up or not candidate.error + margin <= setup.target:
        return False
    drift = candidate.stats.energy_drift
    return setup.energy is None or abs(drift) <= setup.energy


def search_chain(setup: TuneSetup, method: Method, references: References) -> Chain:
    """The search of one method (see the module), as a chain; returns its :class:`Search`."""
    closest: Candidate | None = None
    unverified: Candidate | None = None
    runs = 0
    for n in stable_substeps(setup, method):
        level = reference_level(n)
        call = Call(judged_run, (setup.scene, method, setup.plan(n), references.positions(level)))
        error, stats = yield call
        runs += 1
        candidate = Candidate(method, n, error, stats, level)
        if closest is None or error < closest.error:
            closest = candidate
        if not within(setup, candidate):
            continue
        candidate = replace(candidate, moved=(yield references.check(level)))
        assert candidate.moved is not None
        if not candidate.moved < setup.target / CONVERGENCE_RATIO:
            unverified = unverified or candidate
        elif within(setup, candidate, REFERENCE_BOUND * candidate.moved):
            return Search(method, candidate, unverified, closest, runs)
    return Search(method, None, unverified, closest, runs)


def choose(setup: TuneSetup, searches: list[Search]) -> tuple[Candidate | None, str | None]:
    """The cheapest verified candidate, or None and why (one line)."""
    found = [s.found for s in searches if s.found is not None]
    choice = min(found, key=Candidate.cost) if found else None
    doubtful = [
        s.unverified
        for s in searches
        if s.unverified is not None and (choice is None or s.unverified.cost() < choice.cost())
    ]
    if doubtful:
        first = min(doubtful, key=Candidate.cost)
        assert first.moved is not None
        return choice, (
            f"the reference did not converge: RK4 at dt = {setup.interval / first.level:.4g} s "
            f"moves by {first.moved:.2e} m when its dt is halved, and must move by less than "
            f"{setup.target / CONVERGENCE_RATIO:.2e} m to judge {first.method.label} at "
            f"dt = {setup.interval / first.substeps:.4g} s"
        )
    if choice is None:
        return None, nothing_meets(setup, searches)
    return choice, None


def nothing_meets(setup: TuneSetup, searches: list[Search]) -> str:
    """Why there is no choice: what came closest."""
    closest = [s.closest for s in searches if s.closest is not None]
    if not closest:
        return "nothing in the search meets the tolerance: no candidate dt is predicted stable"
    best = min(closest, key=lambda c: c.error)
    return (
        f"nothing in the search meets the tolerance of {setup.target:g} m: the closest is "
        f"{best.method.label} at dt = {setup.interval / best.substeps:.4g} s with an error of "
        f"{best.error:.3g} m"
    )


def tune(setup: TuneSetup, pool: Pool, progress: Progress | None = None) -> TuneResult:
    """Search every method on ``pool``; the cheapest verified candidate."""
    started = time.perf_counter()
    shared = Shared(pool)
    references = References(shared, setup)
    chains = [search_chain(setup, method, references) for method in setup.methods]
    searches: list[Search] = drive(pool, chains, progress, shared)
    choice, failure = choose(setup, searches)
    seconds = time.perf_counter() - started
    return TuneResult(setup, searches, choice, failure, seconds, getattr(pool, "workers", 1))
