"""Classical fourth-order Runge-Kutta on (p, v): four force evaluations per step.

Fourth order and not symplectic (energy drifts slowly down on an oscillator); stable for
omega dt < 2 sqrt(2). The three intermediate states are evaluated by the force stage on scratch
arrays, never on the world's state.
"""

from __future__ import annotations

import numpy as np

from ecs.registry import Forces, Integrator, register_integrator
from ecs.storage import Columns, State


@register_integrator
class RungeKutta4(Integrator):
    name = "rk4"
    evaluations_per_step = 4
    stable_omega_dt = 2.0 * np.sqrt(2.0)
    summary = "order 4, 4 force evaluations, not symplectic: slow energy loss, omega dt < 2.83"

    def __init__(self, count: int) -> None:
        self.probe = State(np.zeros((count, 3)), np.zeros((count, 3)))
        self.force = np.zeros((count, 3))
        self.dp = np.zeros((count, 3))
        self.dv = np.zeros((count, 3))

    def step(self, columns: Columns, dt: float, forces: Forces) -> None:
        state, probe, w = columns.state, self.probe, columns.inverse_mass[:, None]
        p0, v0 = state.position, state.velocity
        # k1 = (v0, a0): a0 comes from the force stage.
        a = w * columns.force
        np.multiply(v0, dt / 6.0, out=self.dp)
        np.multiply(a, dt / 6.0, out=self.dv)
        v_stage = v0
        for fraction, weight in ((0.5, 2.0), (0.5, 2.0), (1.0, 1.0)):
            # y_probe = y0 + fraction dt k_previous, with k_previous = (v_stage, a).
            np.add(p0, fraction * dt * v_stage, out=probe.position)
            np.add(v0, fraction * dt * a, out=probe.velocity)
            forces(probe, self.force)
            a = w * self.force
            v_stage = probe.velocity.copy()
            self.dp += (weight * dt / 6.0) * v_stage
            self.dv += (weight * dt / 6.0) * a
        p0 += self.dp
        v0 += self.dv
