"""Classical fourth-order Runge-Kutta on (p, v): four force evaluations per step.

Fourth order and not symplectic (energy drifts slowly down on an oscillator); stable for
omega dt < 2 sqrt(2). The three intermediate states are evaluated by the force stage on scratch
arrays, never on the world's state; the scratch is allocated once per rebuild, so a step
allocates nothing.

With y = (p, v) and k = (v, a(p, v)): k1 at y0; k2 at y0 + dt/2 k1; k3 at y0 + dt/2 k2;
k4 at y0 + dt k3; y1 = y0 + dt/6 (k1 + 2 k2 + 2 k3 + k4).
"""

from __future__ import annotations

import numpy as np
from numba import njit
from numpy.polynomial import Polynomial

from motes.ecs.columns import Columns, State
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.systems.integrators.kernels import STATE_LIMIT, apply_increment
from motes.systems.integrators.splitting import decay_limit

# Flat loops over the 3N components with a per-component inverse mass vectorize (see
# motes.systems.integrators.kernels); each component sees the row loop's operations, in order.


@njit(cache=True, nogil=True)
def probe_state(p0, v0, v_prev, force_prev, inverse_mass_xyz, c, probe_p, probe_v):
    """probe = y0 + c k_prev, with k_prev = (v_prev, force_prev / m)."""
    n = p0.size  # every array is (N, 3); a wrong-sized one raises in reshape
    p0, v0, v_prev, force_prev = (
        p0.reshape(n),
        v0.reshape(n),
        v_prev.reshape(n),
        force_prev.reshape(n),
    )
    w, probe_p, probe_v = inverse_mass_xyz.reshape(n), probe_p.reshape(n), probe_v.reshape(n)
    for m in range(n):
        probe_p[m] = p0[m] + c * v_prev[m]
        probe_v[m] = v0[m] + c * w[m] * force_prev[m]


@njit(cache=True, nogil=True)
def add_slope(dp, dv, v_stage, force_stage, inverse_mass_xyz, c, first):
    """(dp, dv) (+)= c k, with k = (v_stage, force_stage / m); ``first`` assigns."""
    n = dp.size
    dp, dv, v_stage, force = (
        dp.reshape(n),
        dv.reshape(n),
        v_stage.reshape(n),
        force_stage.reshape(n),
    )
    w = inverse_mass_xyz.reshape(n)
    if first:
        for m in range(n):
            dp[m] = c * v_stage[m]
            dv[m] = c * w[m] * force[m]
    else:
        for m in range(n):
            dp[m] += c * v_stage[m]
            dv[m] += c * w[m] * force[m]


@register_integrator
class RungeKutta4(Integrator):
    name = "rk4"
    convergence_order = 4
    stable_omega_dt = 2.0 * np.sqrt(2.0)
    # On v' = -lambda v a step multiplies v by the Taylor polynomial of exp(-z) to order 4.
    stable_decay_dt = decay_limit(Polynomial([1.0, -1.0, 1 / 2, -1 / 6, 1 / 24]))  # 2.785
    summary = "order 4, 4 force evaluations, not symplectic: slow energy loss, omega dt < 2.83"

    def __init__(self, count: int) -> None:
        # Two probe states used in turn: a stage reads the previous probe while writing the next.
        self.probes = [State(np.zeros((count, 3)), np.zeros((count, 3))) for _ in range(2)]
        self.forces = [np.zeros((count, 3)) for _ in range(2)]
        self.dp = np.zeros((count, 3))
        self.dv = np.zeros((count, 3))

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        state, w = columns.state, columns.inverse_mass_xyz
        p0, v0 = state.position, state.velocity
        add_slope(self.dp, self.dv, v0, columns.force, w, dt / 6.0, True)  # k1
        v_prev, force_prev = v0, columns.force
        for index, (fraction, weight) in enumerate(((0.5, 2.0), (0.5, 2.0), (1.0, 1.0))):
            probe, force = self.probes[index % 2], self.forces[index % 2]
            probe_state(
                p0, v0, v_prev, force_prev, w, fraction * dt, probe.position, probe.velocity
            )
            forces(probe, force)
            add_slope(self.dp, self.dv, probe.velocity, force, w, weight * dt / 6.0, False)
            v_prev, force_prev = probe.velocity, force
        return apply_increment(p0, v0, self.dp, self.dv, STATE_LIMIT)
