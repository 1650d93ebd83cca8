"""Forest-Ruth (Forest and Ruth 1990): fourth order, symplectic and time-reversible.

Yoshida's (1990) triple jump of velocity Verlet S2: S4(h) = S2(theta h) S2((1 - 2 theta) h)
S2(theta h). S2 is symmetric with an error series in odd powers of h, so the composition is
symmetric too and its h^3 error term vanishes when 2 theta^3 + (1 - 2 theta)^3 = 0, that is
theta = 1 / (2 - 2^(1/3)) = 1.3512: fourth order. The middle Verlet step is negative,
(1 - 2 theta) h = -1.7024 h, and the substeps are large: that is why its error constant is large
(PEFRL's is about 100 times smaller, see :mod:`motes.systems.integrators.pefrl`).

Written as kicks (K) and drifts (D), the adjacent half kicks of the three Verlet steps merge:

    K(theta/2) D(theta) F K((1 - theta)/2) D(1 - 2 theta) F K((1 - theta)/2) D(theta) F K(theta/2)

(fractions of dt; F evaluates the forces), three evaluations a step. The last one is at the
step's end positions, so, as with velocity Verlet, it is the next step's starting force when no
active model depends on velocity and the positions are still exactly those the step ended with
(checked, not assumed): then the next force stage is skipped. With drag (velocity-dependent) a
kick uses the velocity before it, as Verlet's does, so the order falls to one in the drag and a
step costs four evaluations.

On x'' = -omega^2 x the step's matrix has det 1 and trace 2 - z^2 + z^4/12 + c6 z^6
(z = omega dt, c6 = 0.1295): stable while the trace stays below 2, up to z = 1.5734, where
(c6 u^2 + u/12 - 1 = 0, u = z^2) a real eigenvalue leaves the unit circle
(:func:`motes.systems.integrators.splitting.oscillator_limit`).
"""

from __future__ import annotations

import numpy as np

from motes.ecs.columns import Columns, State
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.systems.integrators.kernels import STATE_LIMIT
from motes.systems.integrators.splitting import (
    kick_decay_limit,
    kick_drift_into,
    kick_into,
    oscillator_limit,
)

THETA = 1.0 / (2.0 - 2.0 ** (1.0 / 3.0))
SEQUENCE = (
    ("kick", THETA / 2),
    ("drift", THETA),
    ("kick", (1.0 - THETA) / 2),
    ("drift", 1.0 - 2.0 * THETA),
    ("kick", (1.0 - THETA) / 2),
    ("drift", THETA),
    ("kick", THETA / 2),
)
"""The step as fractions of dt, in order (see the module docstring)."""


@register_integrator
class ForestRuth(Integrator):
    name = "forest-ruth"
    convergence_order = 4
    stable_omega_dt = oscillator_limit(SEQUENCE)
    stable_decay_dt = kick_decay_limit(SEQUENCE)  # 2.35: its negative middle kicks amplify
    summary = (
        "order 4, 3 force evaluations (4 with velocity-dependent forces), symplectic and "
        "time-reversible: bounded energy for omega dt < 1.57 (Forest-Ruth triple jump of Verlet)"
    )

    def __init__(self, count: int) -> None:
        # The stages run on this scratch state; its position is the last step's end position
        # after the step, which is what forces_at_start compares with.
        self.scratch = State(np.zeros((count, 3)), np.zeros((count, 3)))
        self.force = np.zeros((count, 3))  # N, the forces of the two inner stages
        self.force_end = np.zeros((count, 3))  # N, at the end positions
        self.reusable = False

    def forces_at_start(self, columns: Columns, forces: ForceEvaluator) -> bool:
        """Reuse the last step's end forces if they are the forces at the current state."""
        if not self.reusable or forces.velocity_dependent:
            return False
        if not np.array_equal(columns.state.position, self.scratch.position):
            return False
        np.copyto(columns.force, self.force_end)
        return True

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        state, w, s = columns.state, columns.inverse_mass_xyz, self.scratch
        p0, v0, p, v = state.position, state.velocity, s.position, s.velocity
        outer, inner = THETA * dt, (1.0 - 2.0 * THETA) * dt
        half_outer, merged = 0.5 * outer, 0.5 * (1.0 - THETA) * dt
        self.reusable = False  # until this step has written its end forces
        # The checks of the inner stages are not needed: the end of the step is checked.
        kick_drift_into(p0, v0, w, columns.force, half_outer, outer, p, v, STATE_LIMIT)
        forces(s, self.force)
        kick_drift_into(p, v, w, self.force, merged, inner, p, v, STATE_LIMIT)
        forces(s, self.force)
        kick_drift_into(p, v, w, self.force, merged, outer, p, v, STATE_LIMIT)
        forces(s, self.force_end)
        check = kick_into(p, v, w, self.force_end, half_outer, p0, v0, STATE_LIMIT)
        self.reusable = True
        return check
