"""Explicit Euler, exactly Millington's ``Particle::integrate`` (Cyclone): p += v dt, then
v += a dt (a from the old state).

First order; on an undamped oscillator its energy grows by (1 + (omega dt)^2) every step, so it is
never stable there: it is here as Cyclone's method and as the baseline of the study.
"""

from __future__ import annotations

from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.ecs.storage import Columns
from motes.systems.integrators.kernels import STATE_LIMIT, drift_kick, drift_kick_halves, prime


@register_integrator
class ExplicitEuler(Integrator):
    name = "explicit-euler"
    convergence_order = 1
    stable_omega_dt = 0.0
    summary = (
        "order 1, 1 force evaluation, not symplectic: energy grows (Millington's "
        "Particle::integrate)"
    )

    def prime(self) -> None:
        prime(drift_kick, drift_kick_halves)

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        state = columns.state
        w, f = columns.inverse_mass_xyz, columns.force
        update = drift_kick_halves if forces.threads else drift_kick  # see motes.ecs.halves
        return update(state.position, state.velocity, w, f, dt, STATE_LIMIT)
