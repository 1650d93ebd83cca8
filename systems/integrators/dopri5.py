"""Dormand-Prince 5(4) (Dormand and Prince 1980, the DOPRI5 of Hairer, Norsett and Wanner):
adaptive substeps inside each frame step, to a tolerance.

The explicit Runge-Kutta pair of 7 stages on y = (p, v), y' = (v, f(p, v) / m): a fifth-order
solution y1 = y0 + h sum b_j k_j and an embedded fourth-order one whose difference from it,
h sum (b_j - b*_j) k_j, estimates the error of the fourth-order solution (so it is conservative
for y1, which is the one kept: "local extrapolation"). The last stage is evaluated at y1 itself
(its row of the tableau is b), so its force is the next substep's first ("first same as last",
FSAL): 6 evaluations a substep. The stage states are written with the same loop as y1, so the
seventh is y1 bit for bit and that force can also start the next frame step (checked, not
assumed: the world's positions and velocities must still be exactly y1). That holds with
velocity-dependent forces too, as the stage is evaluated at the whole state y1.

Substeps. The frame dt is the world's and never changes; a step covers it with substeps h that
the controller sizes. Each step starts again from the whole dt as its first guess: nothing
carries from one frame step to the next, so a run restarted from a saved state is the unbroken
run bit for bit. A substep is accepted when its error norm ``err`` <= 1; the next h (after
acceptance or rejection) is h * clamp(0.9 err^(-1/5), 0.2, 10), the standard controller for an
error estimate of order h^5 with safety factor 0.9, not growing right after a rejection. The
remaining time is then split evenly, h = remaining / ceil(remaining / h): the last substep ends
exactly on the frame end, and no sliver of a substep is left. A substep of dt / ``max_substeps``
is taken even if too inaccurate (``converged`` is then False), which bounds the work of a frame
and lets the blow-up guard report a state that has diverged.

Error norm: the maximum over all components of every particle's position and velocity of
|e_i| / (tol + tol max(|y0_i|, |y1_i|)), atol = rtol = ``tolerance`` (in m for positions, m/s
for velocities). The maximum, not the RMS: with the RMS a large error of one particle would be
diluted by many still ones, so the accuracy of each particle would depend on the size of the
scene; with the maximum every component meets the tolerance. The relative part scales with
|p|, so the position tolerance grows with the distance from the origin (1e3 m at 1e9 m, with
1e-6): far out, the velocities' part of the norm is what sizes the substeps. ``tolerance = inf``
takes the whole dt in one fixed DP5 step.

Stability: the stability function of the fifth-order solution is R(z) = 1 + z + z^2/2 + z^3/6 +
z^4/24 + z^5/120 + z^6/600. On the oscillator z = i omega h and |R(iy)|^2 - 1 =
y^6 (u^3 - 25 u^2 + 225 u - 200) / 360000 with u = y^2, negative until the real root
u = 0.994386: one substep is stable for omega h < 0.99719 (the often quoted 3.3 is the limit on
the negative real axis, 3.307, for decay, not for oscillation). Beyond it |R| exceeds 1 only
slightly (1 + 1.4e-6 at omega h = 1); the controller keeps the substeps far below it for any
usable tolerance, so the method is ``adaptive`` and this limit is for information only.
"""

from __future__ import annotations

import math
from fractions import Fraction
from typing import ClassVar

import numpy as np
from numba import njit

from motes.ecs.columns import Columns, State
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator
from motes.systems.integrators.kernels import STATE_LIMIT, first_bad

STAGES = 7


def _tableau() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(A, b, e): the stage coefficients (7, 7), the fifth-order weights b (7,) and the error
    weights e = b - b* (7,), from the exact fractions of Dormand and Prince."""
    a = [
        [],
        [Fraction(1, 5)],
        [Fraction(3, 40), Fraction(9, 40)],
        [Fraction(44, 45), Fraction(-56, 15), Fraction(32, 9)],
        [Fraction(19372, 6561), Fraction(-25360, 2187), Fraction(64448, 6561), Fraction(-212, 729)],
        [
            Fraction(9017, 3168),
            Fraction(-355, 33),
            Fraction(46732, 5247),
            Fraction(49, 176),
            Fraction(-5103, 18656),
        ],
    ]
    b = [
        Fraction(35, 384),
        Fraction(0),
        Fraction(500, 1113),
        Fraction(125, 192),
        Fraction(-2187, 6784),
        Fraction(11, 84),
        Fraction(0),
    ]
    b_star = [
        Fraction(5179, 57600),
        Fraction(0),
        Fraction(7571, 16695),
        Fraction(393, 640),
        Fraction(-92097, 339200),
        Fraction(187, 2100),
        Fraction(1, 40),
    ]
    a.append(b[:6])  # the seventh stage is at y1: FSAL
    matrix = np.zeros((STAGES, STAGES))
    for row, coefficients in enumerate(a):
        matrix[row, : len(coefficients)] = [float(c) for c in coefficients]
    error = np.array([float(x - y) for x, y in zip(b, b_star, strict=True)])
    return matrix, np.array([float(x) for x in b]), error


A, B, E = _tableau()

SAFETY = 0.9
FACTOR_MIN = 0.2
FACTOR_MAX = 10.0
EXPONENT = 0.2
"""1 / 5: the error estimate is of order h^5 (it is the fourth-order solution's local error)."""


@njit(cache=True, nogil=True)
def stage_state(start, slopes, a, stage, h, out):
    """The state of ``stage``: out = y0 + h sum_{j < stage} a[stage, j] k_j.

    ``start`` y0 and ``out``: (positions m, velocities m/s), float64 (N, 3) each. ``slopes``:
    (stage_velocity, stage_force, inverse_mass_xyz), k_j = (stage_velocity[j],
    stage_force[j] / m): (7, N, 3) m/s, (7, N, 3) N and (N, 3) 1/kg. ``a`` the (7, 7) tableau;
    ``h`` s.
    """
    position, velocity = start
    stage_velocity, stage_force, inverse_mass_xyz = slopes
    out_p, out_v = out
    size = 3 * position.shape[0]
    p, v, w = position.reshape(size), velocity.reshape(size), inverse_mass_xyz.reshape(size)
    k_p, k_f = stage_velocity.reshape(STAGES, size), stage_force.reshape(STAGES, size)
    p_out, v_out = out_p.reshape(size), out_v.reshape(size)
    for m in range(size):
        dp = 0.0
        dv = 0.0
        for j in range(stage):
            dp += a[stage, j] * k_p[j, m]
            dv += a[stage, j] * k_f[j, m]
        p_out[m] = p[m] + h * dp
        v_out[m] = v[m] + h * (w[m] * dv)


@njit(cache=True, nogil=True)
def error_norm(start, end, slopes, e, h, tolerance):
    """max_i |h sum_j e_j k_j,i| / (tol + tol max(|y0_i|, |y1_i|)) over every component i of
    positions and velocities; inf if any is NaN (a diverged substep is never accepted).
    ``start`` y0 and ``end`` y1: (positions, velocities); ``slopes`` as :func:`stage_state`'s."""
    p0, v0 = start
    p1, v1 = end
    stage_velocity, stage_force, inverse_mass_xyz = slopes
    size = 3 * p0.shape[0]
    p0, v0, p1, v1 = p0.reshape(size), v0.reshape(size), p1.reshape(size), v1.reshape(size)
    w = inverse_mass_xyz.reshape(size)
    k_p, k_f = stage_velocity.reshape(STAGES, size), stage_force.reshape(STAGES, size)
    worst = 0.0
    finite = True
    for m in range(size):
        ep = 0.0
        ev = 0.0
        for j in range(STAGES):
            ep += e[j] * k_p[j, m]
            ev += e[j] * k_f[j, m]
        ratio_p = abs(h * ep) / (tolerance + tolerance * max(abs(p0[m]), abs(p1[m])))
        ratio_v = abs(h * (w[m] * ev)) / (tolerance + tolerance * max(abs(v0[m]), abs(v1[m])))
        ratio = max(ratio_p, ratio_v)
        finite &= ratio_p == ratio_p and ratio_v == ratio_v
        worst = max(worst, ratio)
    return worst if finite else math.inf


@njit(cache=True, nogil=True)
def assign_checked(position, velocity, out_position, out_velocity, limit):
    """out = (position, velocity), checked as ``kernels.first_bad`` checks a state."""
    size = 3 * position.shape[0]
    p, v = position.reshape(size), velocity.reshape(size)
    p_out, v_out = out_position.reshape(size), out_velocity.reshape(size)
    ok = True
    for m in range(size):
        p_out[m] = p[m]
        v_out[m] = v[m]
        ok &= (abs(p[m]) <= limit) & (abs(v[m]) <= limit)
    if ok:
        return -1, -1
    return first_bad(out_position, out_velocity, limit, 0, out_position.shape[0])


@register_integrator
class DormandPrince5(Integrator):
    """Dormand-Prince 5(4) with adaptive substeps inside each frame step (see the module).

    Settings (class attributes, or set on an instance): ``tolerance``, atol = rtol of the error
    norm; ``max_substeps``, a frame step's smallest substep is dt / max_substeps. After each
    step: ``substeps`` (accepted) and ``rejected`` that step took, ``converged`` whether every
    substep met the tolerance; since the instance was made (each rebuild makes one): ``steps``,
    ``substeps_total`` and their ratio ``mean_substeps``.
    """

    name = "dopri5"
    convergence_order = 5
    stable_omega_dt = 0.9971890086325299  # one substep, for information (see the module)
    adaptive = True
    summary = (
        "order 5, adaptive substeps inside each step (Dormand-Prince 5(4), 6 force evaluations "
        "a substep), not symplectic: error held to the tolerance at any dt"
    )
    tolerance: ClassVar[float] = 1e-6
    max_substeps: ClassVar[int] = 10_000

    def __init__(self, count: int) -> None:
        shape = (count, 3)
        self.start_position = np.zeros(shape)  # m, y0's positions; its velocities are k1's
        self.stage_velocity = np.zeros((STAGES, *shape))  # m/s: the p-part of each k
        self.stage_force = np.zeros((STAGES, *shape))  # N: m times the v-part of each k
        self.probe_position = np.zeros(shape)  # m, the positions of stages 2 to 6
        self.end_position = np.zeros(shape)  # m, stage 7: y1's positions
        # Views made once: the (N, 3) rows of the stage arrays, and the states of stages 2 to 7.
        self.velocities = list(self.stage_velocity)
        self.forces = list(self.stage_force)
        self.probes = [State(self.probe_position, self.velocities[j]) for j in range(1, 6)]
        self.probes.append(State(self.end_position, self.velocities[6]))
        self.reusable = False
        self.substeps = 0
        self.rejected = 0
        self.converged = True
        self.steps = 0
        self.substeps_total = 0

    @property
    def mean_substeps(self) -> float:
        """Accepted substeps per step since the instance was made (0 before the first step)."""
        return self.substeps_total / self.steps if self.steps else 0.0

    def describe(self) -> str:
        return f"{self.summary} (tolerance {self.tolerance:g})"

    def forces_at_start(self, columns: Columns, forces: ForceEvaluator) -> bool:
        """Reuse the last stage's forces if the world's state is still exactly that stage's."""
        if not self.reusable:
            return False
        state = columns.state
        if not np.array_equal(state.position, self.end_position):
            return False
        if not np.array_equal(state.velocity, self.velocities[6]):
            return False
        np.copyto(columns.force, self.forces[6])
        return True

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> tuple[int, int]:
        if not self.tolerance > 0.0:
            raise ValueError(f"dopri5 tolerance must be > 0, not {self.tolerance!r}")
        state, w = columns.state, columns.inverse_mass_xyz
        p0, k_p, k_f = self.start_position, self.stage_velocity, self.stage_force
        velocities, forces_of = self.velocities, self.forces
        self.reusable = False  # until this step has written its last stage
        self.steps += 1
        self.substeps = self.rejected = 0
        self.converged = True
        if dt == 0.0:
            return first_bad(state.position, state.velocity, STATE_LIMIT, 0, state.count)
        np.copyto(p0, state.position)
        np.copyto(velocities[0], state.velocity)
        np.copyto(forces_of[0], columns.force)
        smallest = abs(dt) / self.max_substeps
        # One fixed step over the whole dt: asked for, or dt is not finite (the state is then
        # not either, and the blow-up guard reports it).
        fixed = math.isinf(self.tolerance) or not math.isfinite(dt)
        done, h, growth = 0.0, dt, FACTOR_MAX
        v0, p1, v1, f1 = velocities[0], self.end_position, velocities[6], forces_of[6]
        start, end, slopes = (p0, v0), (p1, v1), (k_p, k_f, w)
        while True:
            remaining = dt - done
            pieces = 1 if fixed else math.ceil(remaining / h)  # both have the sign of dt
            h = remaining / pieces
            for stage, probe in enumerate(self.probes, start=1):
                stage_state(start, slopes, A, stage, h, (probe.position, probe.velocity))
                forces(probe, forces_of[stage])
            err = 0.0 if fixed else error_norm(start, end, slopes, E, h, self.tolerance)
            if err <= 1.0 or abs(h) <= smallest:
                self.substeps += 1
                self.converged &= err <= 1.0
                if pieces == 1:
                    break
                done += h
                np.copyto(p0, p1)  # FSAL: y1 and f(y1) start the next substep
                np.copyto(v0, v1)
                np.copyto(forces_of[0], f1)
                factor = min(growth, FACTOR_MAX if err == 0.0 else SAFETY * err**-EXPONENT)
                growth = FACTOR_MAX
            else:
                self.rejected += 1
                factor = SAFETY * err**-EXPONENT  # 0 for err = inf, raised to FACTOR_MIN below
                growth = 1.0  # no growth right after a rejection
            h *= min(FACTOR_MAX, max(FACTOR_MIN, factor))
            if abs(h) < smallest:
                h = math.copysign(smallest, dt)
        self.substeps_total += self.substeps
        check = assign_checked(p1, v1, state.position, state.velocity, STATE_LIMIT)
        self.reusable = True
        return check
