"""Kick-drift splitting methods (Forest-Ruth, PEFRL): their update loops and their stability limit
on the oscillator.

A splitting method advances (p, v) by a sequence of drifts p += c h v and kicks v += d h f(p, v)/m,
with coefficients c_i, d_i that sum to 1 each. Every drift and kick is an exact flow of part of
the Hamiltonian, so the composition is symplectic; a palindromic sequence is also time-reversible.
The methods here evaluate their forces on a scratch state and write the world's state only in
their last loop: a force model that raises mid-step leaves the world as it was.

The loops run over the 3N flat components with the inverse mass repeated per component, like
those of :mod:`motes.systems.integrators.kernels` (so they vectorize), and compute each component as
their row-loop counterparts do. Input and output arrays may be the same (an update in place):
each component is read before it is written. All arrays float64 (N, 3), C-contiguous; inverse
mass 1/kg (0: immovable, its velocity never changes), force N, dt s.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numba import njit
from numpy.polynomial import Polynomial

from motes.systems.integrators.kernels import first_bad


@njit(cache=True, nogil=True)
def drift_into(position, velocity, drift_dt, out_position, out_velocity):
    """out_p = p + v drift_dt, out_v = v: a drift that starts a step from the world's state."""
    size = 3 * position.shape[0]  # not -1: a wrong-sized array raises rather than is overrun
    p, v = position.reshape(size), velocity.reshape(size)
    out_p, out_v = out_position.reshape(size), out_velocity.reshape(size)
    for m in range(np.uint64(size)):  # unsigned: no wraparound check, so LLVM vectorizes it
        out_p[m] = p[m] + v[m] * drift_dt
        out_v[m] = v[m]


@njit(cache=True, nogil=True)
def kick_drift_into(
    position,
    velocity,
    inverse_mass_xyz,
    force,
    kick_dt,
    drift_dt,
    out_position,
    out_velocity,
    limit,
):
    """out_v = v + (f / m) kick_dt, then out_p = p + out_v drift_dt; checked.

    Returns (row, 0) / (row, 1) for the first non-finite or beyond-``limit`` position / velocity
    written, or (-1, -1), as :func:`motes.systems.integrators.kernels.first_bad` defines it.
    """
    size = 3 * position.shape[0]
    p, v = position.reshape(size), velocity.reshape(size)
    w, f = inverse_mass_xyz.reshape(size), force.reshape(size)
    out_p, out_v = out_position.reshape(size), out_velocity.reshape(size)
    ok = True
    for m in range(np.uint64(size)):
        new_v = v[m] + w[m] * kick_dt * f[m]
        new_p = p[m] + new_v * drift_dt
        out_v[m] = new_v
        out_p[m] = new_p
        ok &= (abs(new_p) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(out_position, out_velocity, limit, 0, out_position.shape[0])


@njit(cache=True, nogil=True)
def kick_into(
    position, velocity, inverse_mass_xyz, force, kick_dt, out_position, out_velocity, limit
):
    """out_v = v + (f / m) kick_dt, out_p = p: a closing kick; checked as `kick_drift_into` is."""
    size = 3 * position.shape[0]
    p, v = position.reshape(size), velocity.reshape(size)
    w, f = inverse_mass_xyz.reshape(size), force.reshape(size)
    out_p, out_v = out_position.reshape(size), out_velocity.reshape(size)
    ok = True
    for m in range(np.uint64(size)):
        new_v = v[m] + w[m] * kick_dt * f[m]
        out_v[m] = new_v
        out_p[m] = p[m]
        ok &= (abs(p[m]) <= limit) & (abs(new_v) <= limit)
    if ok:
        return -1, -1
    return first_bad(out_position, out_velocity, limit, 0, out_position.shape[0])


# --- stability on the oscillator -----------------------------------------------------------------


def oscillator_trace(sequence: Sequence[tuple[str, float]]) -> Polynomial:
    """tr M(z), z = omega dt: the trace of one step's matrix on x'' = -omega^2 x.

    ``sequence`` lists the step's substeps in order, ("drift", c) or ("kick", d), each a fraction
    of dt. In the scaled state (x, v / omega) a drift is [[1, c z], [0, 1]] and a kick is
    [[1, 0], [-d z, 1]]; M(z) is their product, a matrix of polynomials in z.
    """
    one, zero = Polynomial([1.0]), Polynomial([0.0])
    matrix = [[one, zero], [zero, one]]
    for kind, fraction in sequence:
        step = Polynomial([0.0, fraction])
        factor = [[one, step], [zero, one]] if kind == "drift" else [[one, zero], [-step, one]]
        matrix = [
            [sum((factor[i][k] * matrix[k][j] for k in range(2)), zero) for j in range(2)]
            for i in range(2)
        ]
    return matrix[0][0] + matrix[1][1]


def oscillator_limit(sequence: Sequence[tuple[str, float]]) -> float:
    """The largest z = omega dt such that the splitting is stable on the oscillator for all
    0 < omega dt < z.

    Every drift and kick has determinant 1, so det M = 1 and the eigenvalues of M are
    tr/2 +- sqrt((tr/2)^2 - 1): on the unit circle (a rotation, bounded) while |tr M| < 2, real
    with one beyond 1 in modulus once |tr M| > 2. The limit is the smallest positive root of
    tr M(z) = 2 or tr M(z) = -2 (z = 0 is a double root of the first, divided out), found by
    numpy's companion-matrix roots and polished by Newton's method to rounding.
    """
    trace = oscillator_trace(sequence)
    slope = trace.deriv()
    candidates = []
    for target in (2.0, -2.0):
        polynomial = trace - target
        if target == 2.0:  # tr M - 2 = z^2 (...): drop the double root at z = 0
            polynomial = Polynomial(polynomial.coef[2:])
        for root in np.asarray(polynomial.roots(), dtype=complex).tolist():
            if abs(root.imag) <= 1e-9 * abs(root) and root.real > 0.0:
                candidates.append((root.real, target))
    z, target = min(candidates)
    for _ in range(4):
        z -= (trace(z) - target) / slope(z)
    return float(z)


# --- stability on a velocity decay (linear drag) -------------------------------------------------


def decay_limit(amplification: Polynomial) -> float:
    """The largest z = lambda dt such that a method whose step multiplies v by
    ``amplification(z)`` on v' = -lambda v is stable (|amplification| <= 1) for all 0 < z < z_max.

    amplification(0) = 1 and its slope there is -1 for a consistent method, so |.| < 1 just
    after 0; the limit is the smallest positive root of amplification = -1 or = 1 (the root at
    z = 0 of the second divided out), polished by Newton's method.
    """
    slope = amplification.deriv()
    candidates = []
    for target in (1.0, -1.0):
        polynomial = amplification - target
        if target == 1.0:  # amplification - 1 = z (...): drop the root at z = 0
            polynomial = Polynomial(polynomial.coef[1:])
        if polynomial.degree() < 1:
            continue
        for root in np.asarray(polynomial.roots(), dtype=complex).tolist():
            if abs(root.imag) <= 1e-9 * abs(root) and root.real > 0.0:
                candidates.append((root.real, target))
    if not candidates:
        return float("inf")
    z, target = min(candidates)
    for _ in range(4):
        z -= (amplification(z) - target) / slope(z)
    return float(z)


def kick_decay_limit(sequence: Sequence[tuple[str, float]]) -> float:
    """:func:`decay_limit` of a kick-drift splitting on linear drag: each kick uses the velocity
    before it, v *= 1 - d z, and drifts leave v alone, so one step multiplies v by the product of
    (1 - d z) over its kicks."""
    amplification = Polynomial([1.0])
    for kind, fraction in sequence:
        if kind == "kick":
            amplification = amplification * Polynomial([1.0, -fraction])
    return decay_limit(amplification)
