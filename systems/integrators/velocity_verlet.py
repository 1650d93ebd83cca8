"""Velocity Verlet (kick-drift-kick): v += a dt/2; p += v dt; a' = a(p, v); v += a' dt/2.

Second order and symplectic (bounded energy for omega dt < 2). The force stage gives a; a' is a
second evaluation, at the new positions and the half-step velocity (exact for forces that do not
depend on velocity). Two evaluations per step: the force stage cannot reuse the end-of-step forces
of the previous step without trusting that nobody changed the state in between.
"""

from __future__ import annotations

import numpy as np

from ecs.registry import Forces, Integrator, register_integrator
from ecs.storage import Columns
from systems.integrators.kernels import STATE_LIMIT, drift, kick, kick_checked


@register_integrator
class VelocityVerlet(Integrator):
    name = "velocity-verlet"
    evaluations_per_step = 2
    stable_omega_dt = 2.0
    summary = "order 2, 2 force evaluations, symplectic: bounded energy for omega dt < 2"

    def __init__(self, count: int) -> None:
        self.force_end = np.zeros((count, 3))

    def step(self, columns: Columns, dt: float, forces: Forces) -> tuple[int, int]:
        state = columns.state
        half = 0.5 * dt
        kick(state.velocity, columns.inverse_mass, columns.force, half)
        drift(state.position, state.velocity, dt)
        forces(state, self.force_end)
        w, f = columns.inverse_mass, self.force_end
        return kick_checked(state.velocity, w, f, half, state.position, STATE_LIMIT)
