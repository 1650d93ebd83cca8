"""PEFRL, the position-extended Forest-Ruth-like method of Omelyan, Mryglod and Folk ("Optimized
Verlet-like algorithms for molecular dynamics simulations", Phys. Rev. E 65, 056706, 2002):
fourth order, symplectic and time-reversible.

Forest-Ruth (:mod:`motes.systems.integrators.forest_ruth`) is the shortest palindrome of drifts (D)
and kicks (K) with fourth order. One more kick (four force evaluations) leaves a free parameter
beyond the order conditions; Omelyan et al. chose it to minimise the norm of the fifth-order error
terms, which comes out about 100 times smaller than Forest-Ruth's (its substeps are all smaller than
dt; chi and lambda are negative, but small):

    D(xi) F K((1 - 2 lambda)/2) D(chi) F K(lambda) D(1 - 2 (chi + xi)) F K(lambda) D(chi)
    F K((1 - 2 lambda)/2) D(xi)

(fractions of dt), xi = 0.1786178958448091, lambda = -0.2123418310626054,
chi = -0.06626458266981849. No force is evaluated at the step's start or end positions, so the
world skips the force stage (``needs_start_forces = False``) and a step costs four evaluations;
the ``Force`` accumulators then hold the forces of the last stage, and there is no end force to
reuse. With drag a kick uses the velocity before it, so the order falls to one in
the drag, as with velocity Verlet.

On x'' = -omega^2 x the step's matrix has det 1 and a trace of degree 8 in z = omega dt; it
first reaches -2 at z = 2.9894 (:func:`motes.systems.integrators.splitting.oscillator_limit`), the
limit. It is stable again on an island 3.5054 < z < 5.3665, which no estimate relies on.
"""

from __future__ import annotations

import numpy as np

from motes.ecs.columns import Columns, State
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.systems.integrators.kernels import STATE_LIMIT
from motes.systems.integrators.splitting import (
    drift_into,
    kick_decay_limit,
    kick_drift_into,
    oscillator_limit,
)

XI = 0.1786178958448091
LAMBDA = -0.2123418310626054
CHI = -0.06626458266981849
SEQUENCE = (
    ("drift", XI),
    ("kick", (1.0 - 2.0 * LAMBDA) / 2),
    ("drift", CHI),
    ("kick", LAMBDA),
    ("drift", 1.0 - 2.0 * (CHI + XI)),
    ("kick", LAMBDA),
    ("drift", CHI),
    ("kick", (1.0 - 2.0 * LAMBDA) / 2),
    ("drift", XI),
)
"""The step as fractions of dt, in order (see the module docstring)."""


@register_integrator
class Pefrl(Integrator):
    name = "pefrl"
    convergence_order = 4
    stable_omega_dt = oscillator_limit(SEQUENCE)
    stable_decay_dt = kick_decay_limit(SEQUENCE)
    needs_start_forces = False
    summary = (
        "order 4, 4 force evaluations, symplectic and time-reversible, error ~100x below "
        "Forest-Ruth's: bounded energy for omega dt < 2.99 (Omelyan et al.)"
    )

    def __init__(self, count: int) -> None:
        self.scratch = State(np.zeros((count, 3)), np.zeros((count, 3)))

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        # The stages' forces go to the accumulator, which the skipped force stage left free.
        state, w, s, f = columns.state, columns.inverse_mass_xyz, self.scratch, columns.force
        p0, v0, p, v = state.position, state.velocity, s.position, s.velocity
        outer_kick, inner_kick = 0.5 * (1.0 - 2.0 * LAMBDA) * dt, LAMBDA * dt
        outer, inner, middle = XI * dt, CHI * dt, (1.0 - 2.0 * (CHI + XI)) * dt
        # The checks of the inner stages are not needed: the end of the step is checked.
        drift_into(p0, v0, outer, p, v)
        forces(s, f)
        kick_drift_into(p, v, w, f, outer_kick, inner, p, v, STATE_LIMIT)
        forces(s, f)
        kick_drift_into(p, v, w, f, inner_kick, middle, p, v, STATE_LIMIT)
        forces(s, f)
        kick_drift_into(p, v, w, f, inner_kick, inner, p, v, STATE_LIMIT)
        forces(s, f)
        return kick_drift_into(p, v, w, f, outer_kick, outer, p0, v0, STATE_LIMIT)
