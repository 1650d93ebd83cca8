"""Velocity Verlet (kick-drift-kick): v += a dt/2; p += v dt; a' = a(p, v); v += a' dt/2.

Second order and symplectic (bounded energy for omega dt < 2). a' is evaluated at the new
positions and the half-step velocity, which is exact for forces that do not depend on velocity.
Those same forces are the next step's starting forces: when no active model depends on velocity
and the positions are still exactly those the step ended with (nobody wrote them in between:
checked, not assumed), the next force stage is skipped and a' is reused, so a step costs one
force evaluation, as in the textbook. With drag (velocity-dependent) it costs two.
"""

from __future__ import annotations

import numpy as np

from motes.ecs.columns import Columns
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.systems.integrators.kernels import (
    STATE_LIMIT,
    kick_checked,
    kick_checked_parallel,
    kick_drift,
    kick_drift_parallel,
    load_each,
)


@register_integrator
class VelocityVerlet(Integrator):
    name = "velocity-verlet"
    convergence_order = 2
    stable_omega_dt = 2.0
    # With drag the closing half kick uses the half-step velocity: v *= (1 - z/2)^2 a step.
    stable_decay_dt = 4.0
    summary = (
        "order 2, 1 force evaluation (2 with velocity-dependent forces), symplectic: "
        "bounded energy for omega dt < 2"
    )

    def __init__(self, count: int) -> None:
        self.force_end = np.zeros((count, 3))
        self.position_end = np.zeros((count, 3))
        self.reusable = False

    def forces_at_start(self, columns: Columns, forces: ForceEvaluator) -> bool:
        """Reuse the last step's end forces if they are the forces at the current state."""
        if not self.reusable or forces.velocity_dependent:
            return False
        if not np.array_equal(columns.state.position, self.position_end):
            return False
        np.copyto(columns.force, self.force_end)
        return True

    def load_kernels(self) -> None:
        load_each(kick_drift, kick_drift_parallel, kick_checked, kick_checked_parallel)

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        state, w = columns.state, columns.inverse_mass_xyz
        half = 0.5 * dt
        # Row halves (see motes.ecs.parallel) keep each row on the thread that sums its forces.
        kick_drift_ = kick_drift_parallel if forces.threads else kick_drift
        kick_checked_ = kick_checked_parallel if forces.threads else kick_checked
        # Kick by dt/2, drift by dt. Its check is not needed: the end of the step is checked.
        kick_drift_(state.position, state.velocity, w, columns.force, half, dt, STATE_LIMIT)
        forces(state, self.force_end)
        check = kick_checked_(state.velocity, w, self.force_end, half, state.position, STATE_LIMIT)
        np.copyto(self.position_end, state.position)
        self.reusable = True
        return check
