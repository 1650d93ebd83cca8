"""Explicit Euler, exactly Millington's ``Particle::integrate`` (Cyclone): p += v dt, then
v += a dt (a from the old state).

First order; on an undamped oscillator its energy grows by (1 + (omega dt)^2) every step, so it is
never stable there: it is here as Cyclone's method and as the baseline of the study.
"""

from __future__ import annotations

from motes.ecs.columns import Columns
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.systems.integrators.kernels import (
    STATE_LIMIT,
    drift_kick,
    drift_kick_parallel,
    load_each,
)


@register_integrator
class ExplicitEuler(Integrator):
    name = "explicit-euler"
    convergence_order = 1
    stable_omega_dt = 0.0
    summary = (
        "order 1, 1 force evaluation, not symplectic: energy grows (Millington's "
        "Particle::integrate)"
    )

    def load_kernels(self) -> None:
        load_each(drift_kick, drift_kick_parallel)

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        state = columns.state
        w, f = columns.inverse_mass_xyz, columns.force
        update = drift_kick_parallel if forces.threads else drift_kick  # see motes.ecs.parallel
        return update(state.position, state.velocity, w, f, dt, STATE_LIMIT)
