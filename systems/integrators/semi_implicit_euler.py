"""Semi-implicit (symplectic) Euler: v += a dt, then p += v dt with the new velocity.

First order like explicit Euler and as cheap, but symplectic: energy stays bounded on an
oscillator while omega dt < 2. The default integrator.
"""

from __future__ import annotations

from motes.ecs.columns import Columns
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.systems.integrators.kernels import (
    STATE_LIMIT,
    kick_drift,
    kick_drift_parallel,
    load_each,
)


@register_integrator
class SemiImplicitEuler(Integrator):
    name = "semi-implicit-euler"
    convergence_order = 1
    stable_omega_dt = 2.0
    summary = "order 1, 1 force evaluation, symplectic: bounded energy for omega dt < 2 (default)"

    def load_kernels(self) -> None:
        load_each(kick_drift, kick_drift_parallel)

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        state = columns.state
        w, f = columns.inverse_mass_xyz, columns.force
        update = kick_drift_parallel if forces.threads else kick_drift  # see motes.ecs.parallel
        return update(state.position, state.velocity, w, f, dt, dt, STATE_LIMIT)
