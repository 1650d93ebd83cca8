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
Not modelled: explicit damping (which shifts the limit slightly), compressed springs far from
their rest length, and close encounters under unsoftened gravity (no finite bound exists).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from motes.ecs.contracts import WorldView


@dataclass(frozen=True)
class Estimate:
    """The prediction for one world and dt. ``parts``: omega (rad/s) per stiff model (for an
    implicit integrator's explicit parts, drag's decay rate in 1/s). ``substep_dt_max``: for an
    adaptive integrator, the explicit limit of one substep (s), for information; else None."""

    integrator: str
    dt: float
    dt_max: float
    omega_max: float
    limiting: str
    parts: dict[str, float] = field(default_factory=dict)
    adaptive: bool = False
    substep_dt_max: float | None = None

    @property
    def stable(self) -> bool:
        return self.dt <= self.dt_max

    def as_dict(self) -> dict[str, object]:
        """JSON-ready: integrator, dt, dt_max (None: no limit), stable, omega_max, limiting,
        parts, adaptive, substep_dt_max."""
        finite = math.isfinite(self.dt_max)
        return {
            "integrator": self.integrator,
            "dt": self.dt,
            "dt_max": self.dt_max if finite else None,
            "stable": self.stable,
            "omega_max": self.omega_max,
            "limiting": self.limiting,
            "parts": self.parts,
            "adaptive": self.adaptive,
            "substep_dt_max": self.substep_dt_max,
        }

    def sentence(self) -> str:
        """One human line: what limits dt, the prediction, the verdict."""
        if not math.isfinite(self.dt_max):
            line = f"dt = {self.dt:g} s: stable with {self.integrator} ({self.limiting})"
            if self.substep_dt_max is not None:
                line += f"; one substep's explicit limit is {self.substep_dt_max:.4g} s"
            return line
        verdict = "stable" if self.stable else "UNSTABLE: expect a blow-up"
        return (
            f"dt = {self.dt:g} s, predicted dt_max = {self.dt_max:.4g} s for {self.integrator} "
            f"(omega_max <= {self.omega_max:.4g} rad/s, {self.limiting}): {verdict}"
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


def estimate(world: WorldView, dt: float) -> Estimate:
    """The stability prediction for stepping ``world`` by ``dt`` s with its integrator."""
    integrator = world.active_integrator()
    if not math.isfinite(integrator.stable_omega_dt):
        return implicit_estimate(world, dt)
    total, contributions = gershgorin(world, explicit_only=False)
    parts = {name: float(np.sqrt(rows.max())) for name, rows in contributions.items()}
    name = integrator.name
    if not total.size or total.max() <= 0.0:
        what = "no stiff model limits it"
        return Estimate(name, dt, math.inf, 0.0, what, parts, integrator.adaptive)
    row = int(np.argmax(total))
    omega_max = float(np.sqrt(total[row]))
    strongest = max(contributions, key=lambda name: contributions[name][row])
    limiting = f"{strongest} at {world.label(int(world.built_columns.entity_ids[row]))}"
    if integrator.adaptive:
        most = math.ceil(omega_max * abs(dt) / integrator.stable_omega_dt)
        limiting = f"adaptive substeps; for stability {limiting} asks for up to {most} a step"
        one = integrator.stable_omega_dt / omega_max
        return Estimate(name, dt, math.inf, omega_max, limiting, parts, True, one)
    dt_max = integrator.stable_omega_dt / omega_max
    return Estimate(name, dt, dt_max, omega_max, limiting, parts)


def implicit_estimate(world: WorldView, dt: float) -> Estimate:
    """An implicit integrator's limit: that of the forces it treats explicitly (no differential),
    oscillating ones (omega dt < limit) and drag (decay rate at the current speeds, rate dt <
    limit), with the integrator's ``explicit_omega_dt`` as the limit."""
    integrator = world.active_integrator()
    limit = integrator.explicit_omega_dt
    total, contributions = gershgorin(world, explicit_only=True)
    parts = {name: float(np.sqrt(rows.max())) for name, rows in contributions.items()}
    inverse_mass, velocity = world.columns.inverse_mass, world.columns.state.velocity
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
    if omega_max >= rate_max:
        row = int(np.argmax(total))
        what = max(contributions, key=lambda name: contributions[name][row])
    else:
        what = max(rates, key=lambda name: rates[name].max())
        row = int(np.argmax(rates[what]))
        what += f" (decay rate {rate_max:.4g} 1/s at the current speed)"
    limiting = (
        f"{what} at {world.label(int(world.built_columns.entity_ids[row]))}, treated explicitly"
    )
    dt_max = limit / max(omega_max, rate_max)
    return Estimate(integrator.name, dt, dt_max, omega_max, limiting, parts)
