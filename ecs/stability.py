"""Predict the largest stable dt of a world before running it.

For a linearised system x'' = -A x with A = M^-1/2 (-df/dx) M^-1/2, each integrator is stable
while omega_max dt stays below its limit (2 for symplectic Euler and Verlet, 2 sqrt 2 for RK4; see
``Integrator.stable_omega_dt``). omega_max^2 is bounded from above by Gershgorin's theorem: the
largest row sum of |A|, which every stiff force model reports per particle. So the predicted
``dt_max = limit / omega_max`` is conservative: never above the true limit for springs near their
rest length; for one anchored spring it is exact, for lattices (cloth) about 0.7 of it. Models an
implicit integrator treats implicitly (those with a differential) do not limit its dt. An adaptive
integrator (dopri5) is stable at any dt: it sizes its substeps to a tolerance; the estimate
says how many a step stability alone would ask for, up to omega_max dt / limit.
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
    """The prediction for one world and dt. ``parts``: omega (rad/s) per stiff model."""

    integrator: str
    dt: float
    dt_max: float
    omega_max: float
    limiting: str
    parts: dict[str, float] = field(default_factory=dict)

    @property
    def stable(self) -> bool:
        return self.dt <= self.dt_max

    def as_dict(self) -> dict[str, object]:
        """JSON-ready: integrator, dt, dt_max, stable, omega_max, limiting, parts."""
        finite = math.isfinite(self.dt_max)
        return {
            "integrator": self.integrator,
            "dt": self.dt,
            "dt_max": self.dt_max if finite else None,
            "stable": self.stable,
            "omega_max": self.omega_max,
            "limiting": self.limiting,
            "parts": self.parts,
        }

    def sentence(self) -> str:
        """One human line: what limits dt, the prediction, the verdict."""
        if not math.isfinite(self.dt_max):
            return f"dt = {self.dt:g} s: stable with {self.integrator} ({self.limiting})"
        verdict = "stable" if self.stable else "UNSTABLE: expect a blow-up"
        return (
            f"dt = {self.dt:g} s, predicted dt_max = {self.dt_max:.4g} s for {self.integrator} "
            f"(omega_max <= {self.omega_max:.4g} rad/s, {self.limiting}): {verdict}"
        )

    def warning(self) -> str:
        """What ``motes run`` warns when dt is above the limit (without ``warning: SOURCE: ``)."""
        if self.dt_max == 0.0:
            advice = f"{self.integrator} is unstable on any undamped spring at any dt"
        else:
            advice = f"dt <= {self.dt_max:.4g} s would be stable"
        return (
            f"dt = {self.dt:g} s exceeds the predicted stability limit {self.dt_max:.4g} s of "
            f"{self.integrator} ({self.limiting}, omega_max <= {self.omega_max:.4g} rad/s): "
            f"expect the run to blow up; {advice}"
        )


def estimate(world: WorldView, dt: float) -> Estimate:
    """The stability prediction for stepping ``world`` by ``dt`` s with its integrator."""
    integrator = world.active_integrator()
    inverse_mass = world.columns.inverse_mass
    implicit = not math.isfinite(integrator.stable_omega_dt)
    total = np.zeros(inverse_mass.shape[0])
    parts: dict[str, float] = {}
    contributions: dict[str, np.ndarray] = {}
    for model in world.force_models():
        if implicit and model.has_differential:
            continue
        rows = model.gershgorin_rows(inverse_mass)
        if rows is not None and rows.size:
            total += rows
            contributions[model.name] = rows
            parts[model.name] = float(np.sqrt(rows.max()))
    name = integrator.name
    if not total.size or total.max() <= 0.0:
        what = "no stiff model limits it" if not implicit else "implicit in every stiff model"
        return Estimate(name, dt, math.inf, 0.0, what, parts)
    row = int(np.argmax(total))
    omega_max = float(np.sqrt(total[row]))
    strongest = max(contributions, key=lambda name: contributions[name][row])
    limiting = f"{strongest} at {world.label(int(world.particles[row]))}"
    if integrator.adaptive:
        most = math.ceil(omega_max * abs(dt) / integrator.stable_omega_dt)
        limiting = f"adaptive substeps; for stability {limiting} asks for up to {most} a step"
        return Estimate(name, dt, math.inf, omega_max, limiting, parts)
    dt_max = integrator.stable_omega_dt / omega_max
    return Estimate(name, dt, dt_max, omega_max, limiting, parts)
