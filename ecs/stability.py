"""Predict the largest stable dt of a world before running it.

For a linearised system x'' = -A x with A = M^-1/2 (-df/dx) M^-1/2, each integrator is stable
while omega_max dt stays below its limit (2 for symplectic Euler and Verlet, 2 sqrt 2 for RK4; see
``Integrator.stable_omega_dt``). omega_max^2 is bounded from above by Gershgorin's theorem: the
largest row sum of |A|, which every stiff force model reports per particle. So the predicted
``dt_max = limit / omega_max`` is conservative: never above the true limit for springs near their
rest length; for one anchored spring it is exact, for lattices (cloth) about 0.7 of it. Models an
implicit integrator treats implicitly (those with a differential) do not limit its dt; those it
treats explicitly do (implicit Euler steps pairwise gravity and drag by semi-implicit Euler, so
omega dt < 2 and rate dt < 2 for drag's decay rate, taken at the current speeds). An adaptive
integrator (dopri5) is stable at any dt: it sizes its substeps to a tolerance; the estimate
says how many a step stability alone would ask for, up to omega_max dt / limit, and gives the
explicit limit of one substep, for information.

Drag is the other limit of an explicit integrator: it makes the velocity decay, v' = -lambda v
with lambda = k1 / m for linear drag, and an explicit step is stable only while lambda dt stays
below the integrator's ``stable_decay_dt`` (2 for the Euler methods, which step the velocity from
the force at the step's start: k1 dt / m < 2). Quadratic drag's lambda = (k1 + 2 k2 |v|) / m
grows with the speed: the estimate takes the initial speeds, and states the speed up to which the
step stays stable. ``dt_max`` is the smaller of the two limits.
Not modelled: explicit damping (which shifts the limit slightly), compressed springs far from
their rest length, close encounters under unsoftened gravity (no finite bound exists), and speeds
reached later under quadratic drag (see the note the estimate gives).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from motes.ecs.contracts import WorldView


def json_number(value: float) -> float | None:
    """A float as strict JSON holds it: None for inf and NaN (JSON has neither)."""
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class Estimate:
    """The prediction for one world and dt. ``parts``: omega (rad/s) per stiff model (for an
    implicit integrator's explicit parts, drag's decay rate in 1/s); ``decays``: the decay rate
    lambda (1/s) per damping model, ``decay_max`` their largest sum; ``notes``: what the
    prediction cannot cover (speeds reached later under quadratic drag). ``adaptive``: the
    integrator sizes its own substeps; ``substep_dt_max``: then the explicit limit of one
    substep (s), for information; else None."""

    integrator: str
    dt: float
    dt_max: float
    omega_max: float
    limiting: str
    parts: dict[str, float] = field(default_factory=dict)
    adaptive: bool = False
    substep_dt_max: float | None = None
    decay_max: float = 0.0
    decays: dict[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def stable(self) -> bool:
        """The one verdict: text, JSON and exit status all come from it."""
        return bool(self.dt <= self.dt_max)

    def as_dict(self) -> dict[str, object]:
        """Strict-JSON-ready (plain Python types, None for non-finite numbers): integrator, dt,
        dt_max, stable, omega_max, decay_max, limiting, parts, decays, notes, adaptive,
        substep_dt_max."""
        return {
            "integrator": self.integrator,
            "dt": json_number(self.dt),
            "dt_max": json_number(self.dt_max),
            "stable": self.stable,
            "omega_max": json_number(self.omega_max),
            "decay_max": json_number(self.decay_max),
            "limiting": self.limiting,
            "parts": {name: json_number(value) for name, value in self.parts.items()},
            "decays": {name: json_number(value) for name, value in self.decays.items()},
            "notes": list(self.notes),
            "adaptive": self.adaptive,
            "substep_dt_max": None
            if self.substep_dt_max is None
            else json_number(self.substep_dt_max),
        }

    def sentence(self) -> str:
        """One human line: what limits dt, the prediction, the verdict."""
        if self.stable and not math.isfinite(self.dt_max):
            line = f"dt = {self.dt:g} s: stable with {self.integrator} ({self.limiting})"
            if self.substep_dt_max is not None:
                line += f"; one substep's explicit limit is {self.substep_dt_max:.4g} s"
            return line
        verdict = "stable" if self.stable else "UNSTABLE: expect a blow-up"
        return (
            f"dt = {self.dt:g} s, predicted dt_max = {self.dt_max:.4g} s for {self.integrator} "
            f"({self.bound()}, {self.limiting}): {verdict}"
        )

    def bound(self) -> str:
        """The rate that sets dt_max: ``omega_max <= W rad/s`` or ``lambda_max = L 1/s``."""
        if self.limiting.startswith("drag"):
            return f"lambda_max = {self.decay_max:.4g} 1/s"
        return f"omega_max <= {self.omega_max:.4g} rad/s"

    def warning(self) -> str:
        """What ``motes run`` warns when dt is above the limit (without ``warning: SOURCE: ``)."""
        if self.dt_max == 0.0:
            advice = f"{self.integrator} is unstable on any undamped spring at any dt"
        else:
            advice = f"dt <= {self.dt_max:.4g} s would be stable"
        return (
            f"dt = {self.dt:g} s exceeds the predicted stability limit {self.dt_max:.4g} s of "
            f"{self.integrator} ({self.limiting}, {self.bound()}): "
            f"expect the run to blow up; {advice}"
        )


def gershgorin(world: WorldView, explicit_only: bool) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Per-particle Gershgorin sums of omega^2 ((rad/s)^2, (N,)) over the stiff models, and each
    model's own rows; ``explicit_only`` leaves out the models that have a differential."""
    inverse_mass = world.columns.inverse_mass
    total = np.zeros(inverse_mass.shape[0])
    contributions: dict[str, np.ndarray] = {}
    for model in world.force_models():
        if explicit_only and model.has_differential:
            continue
        rows = model.gershgorin_rows(inverse_mass)
        if rows is not None and rows.size:
            total += rows
            contributions[model.name] = rows
    return total, contributions


def estimate(world: WorldView, dt: float, velocity: np.ndarray | None = None) -> Estimate:
    """The stability prediction for stepping ``world`` by ``dt`` s with its integrator, with
    drag linearised at ``velocity`` (m/s, (N, 3); default: the world's)."""
    if velocity is None:
        velocity = world.columns.state.velocity
    integrator = world.active_integrator()
    with np.errstate(over="ignore", invalid="ignore"):  # huge stiffnesses give inf, handled
        if not math.isfinite(integrator.stable_omega_dt):
            return implicit_estimate(world, dt, velocity)
        spring = _oscillation_limit(world, dt)
        if integrator.adaptive:
            return spring
        return _with_decay_limit(world, dt, spring, velocity)


def _oscillation_limit(world: WorldView, dt: float) -> Estimate:
    """An explicit integrator's prediction from the stiff models alone (Gershgorin's bound on
    omega_max)."""
    integrator = world.active_integrator()
    total, contributions = gershgorin(world, explicit_only=False)
    parts = {name: float(np.sqrt(rows.max())) for name, rows in contributions.items()}
    name = integrator.name
    if not total.size or not total.max() > 0.0:
        what = "no stiff model limits it"
        return Estimate(name, dt, math.inf, 0.0, what, parts, adaptive=integrator.adaptive)
    row = int(np.argmax(total))
    omega_max = float(np.sqrt(total[row]))
    strongest = max(contributions, key=lambda name: contributions[name][row])
    limiting = f"{strongest} at {world.label(int(world.built_columns.entity_ids[row]))}"
    if integrator.adaptive:
        most = math.ceil(min(omega_max * abs(dt) / integrator.stable_omega_dt, 1e18))
        limiting = f"adaptive substeps; for stability {limiting} asks for up to {most} a step"
        one = integrator.stable_omega_dt / omega_max
        return Estimate(
            name, dt, math.inf, omega_max, limiting, parts, adaptive=True, substep_dt_max=one
        )
    dt_max = integrator.stable_omega_dt / omega_max
    return Estimate(name, dt, dt_max, omega_max, limiting, parts)


def implicit_estimate(world: WorldView, dt: float, velocity: np.ndarray) -> Estimate:
    """An implicit integrator's limit: that of the forces it treats explicitly (no differential),
    oscillating ones (omega dt < limit) and drag (decay rate at the current speeds, rate dt <
    limit), with the integrator's ``explicit_omega_dt`` as the limit."""
    integrator = world.active_integrator()
    limit = integrator.explicit_omega_dt
    total, contributions = gershgorin(world, explicit_only=True)
    parts = {name: float(np.sqrt(rows.max())) for name, rows in contributions.items()}
    inverse_mass = world.columns.inverse_mass
    rates: dict[str, np.ndarray] = {}
    for model in world.force_models():
        found = None if model.has_differential else model.decay_rates(velocity, inverse_mass)
        if found is not None and found.size and found.max() > 0.0:
            rates[model.name] = found
            parts[model.name] = float(found.max())
    omega_max = float(np.sqrt(total.max())) if total.size else 0.0
    rate_max = max((float(r.max()) for r in rates.values()), default=0.0)
    if not (math.isfinite(limit) and max(omega_max, rate_max) > 0.0):
        what = "no part it treats explicitly has a predicted limit"
        return Estimate(integrator.name, dt, math.inf, omega_max, what, parts)
    note = ""
    if omega_max >= rate_max:
        row = int(np.argmax(total))
        what = max(contributions, key=lambda name: contributions[name][row])
    else:
        what = max(rates, key=lambda name: rates[name].max())
        row = int(np.argmax(rates[what]))
        note = f" (decay rate {rate_max:.4g} 1/s at the current speed)"
    label = world.label(int(world.built_columns.entity_ids[row]))
    limiting = f"{what} at {label}, treated explicitly{note}"
    dt_max = limit / max(omega_max, rate_max)
    return Estimate(integrator.name, dt, dt_max, omega_max, limiting, parts, decay_max=rate_max)


def _with_decay_limit(
    world: WorldView, dt: float, spring: Estimate, velocity: np.ndarray
) -> Estimate:
    """``spring`` with the damping models' decay limit, the smaller of the two deciding."""
    integrator = world.active_integrator()
    inverse_mass = world.columns.inverse_mass
    total = np.zeros(inverse_mass.shape[0])
    decays: dict[str, float] = {}
    notes: list[str] = []
    for model in world.force_models():
        rows = model.decay_rates(velocity, inverse_mass)
        if rows is None or not rows.size:
            continue
        total += rows
        decays[model.name] = float(rows.max())
        speed = getattr(model, "stable_speed", None)
        fastest = speed(inverse_mass, dt, integrator.stable_decay_dt) if speed else math.inf
        if 0.0 < fastest < math.inf:
            notes.append(f"quadratic drag is stable at this dt up to {fastest:.4g} m/s")
    if not total.size or not total.max() > 0.0:
        return spring
    row = int(np.argmax(total))
    decay_max = float(total[row])
    dt_decay = integrator.stable_decay_dt / decay_max
    dt_max, limiting = spring.dt_max, spring.limiting
    if dt_decay < dt_max:
        label = world.label(int(world.built_columns.entity_ids[row]))
        dt_max, limiting = dt_decay, f"drag at {label}"
    return Estimate(
        integrator.name, dt, dt_max, spring.omega_max, limiting, spring.parts,
        decay_max=decay_max, decays=decays, notes=tuple(notes),
    )  # fmt: skip
