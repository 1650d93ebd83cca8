"""Linearised backward (implicit) Euler, after Baraff and Witkin, "Large Steps in Cloth Simulation"
(SIGGRAPH 1998): one linear solve per step, stable at any dt for springs, anchors and buoyancy.

Backward Euler wants v1 = v0 + h M^-1 f(x1), x1 = x0 + h v1. Linearising f(x1) ~ f0 + K (x1 - x0),
with K = df/dx at x0 and x1 - x0 = h (v0 + dv), gives one linear system for dv:

    (M - h^2 K) dv = h (f0 + h K v0),    then v1 = v0 + dv, x1 = x0 + h v1.

- f0 is the force stage's total force (``columns.force``), so every force model is in it. K is
  the sum of the ``add_differential`` of the models with ``has_differential`` (springs, anchors,
  buoyancy); the others are treated explicitly (in f0, not in K): pairwise gravity and drag are,
  in effect, stepped by semi-implicit Euler inside an implicit step, so their own stability limits
  still hold. Uniform gravity is constant, so leaving it out of K is exact. Drag's velocity
  derivative (B&W's df/dv term) is not used either.
- The solve is matrix-free conjugate gradients (CG). K is symmetric and, with the springs'
  clamped transverse term (see :mod:`motes.systems.forces.springs`), negative semi-definite, so
  M - h^2 K is symmetric positive definite and CG converges. CG runs on the mass-scaled system
  (I - h^2 S K S) y = h S (f0 + h K v0), dv = S y, S = M^-1/2: that is CG with the exact Jacobi
  preconditioner of M, and it is also B&W's constraint filter for immovable particles: their
  S = 0 (inverse mass 0), so their rows of the right-hand side and of every CG direction are 0
  and their dv is exactly 0, without ever forming inf * 0.
- With internal forces only, the right-hand side has no net momentum and the total-translation
  vector is an eigenvector of the scaled operator, so every CG iterate keeps momentum to rounding
  even before the solve converges.
- Order 1 and not symplectic: on x'' = -omega^2 x each step multiplies the energy by exactly
  1 / (1 + (omega dt)^2) (numerical damping), the price of unconditional stability.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np
from numba import njit

from motes.ecs.columns import Columns, State
from motes.ecs.contracts import ForceEvaluator, Integrator
from motes.ecs.registry import register_integrator


@njit(cache=True, nogil=True)
def scale_by_row(out, scale, x):
    """out = S x: each row of ``x`` (N, 3) times ``scale`` (N,)."""
    for i in range(x.shape[0]):
        for k in range(3):
            out[i, k] = scale[i] * x[i, k]


@njit(cache=True, nogil=True)
def right_hand_side(out, scale, force, k_velocity, h):
    """out = h S (f0 + h K v0), (N, 3); returns out . out (the squared norm of b)."""
    total = 0.0
    for i in range(out.shape[0]):
        for k in range(3):
            b = h * scale[i] * (force[i, k] + h * k_velocity[i, k])
            out[i, k] = b
            total += b * b
    return total


@njit(cache=True, nogil=True)
def finish_operator(out, p, scale, k_scaled, h2):
    """out = p - h^2 S K S p, given ``k_scaled`` = K S p; returns p . out (p^T A p)."""
    total = 0.0
    for i in range(p.shape[0]):
        for k in range(3):
            a = p[i, k] - h2 * scale[i] * k_scaled[i, k]
            out[i, k] = a
            total += p[i, k] * a
    return total


@njit(cache=True, nogil=True)
def start_residual(r, b, a_y):
    """r = b - A y0, (N, 3); returns r . r."""
    total = 0.0
    for i in range(r.shape[0]):
        for k in range(3):
            value = b[i, k] - a_y[i, k]
            r[i, k] = value
            total += value * value
    return total


@njit(cache=True, nogil=True)
def cg_update(y, r, p, a_p, alpha):
    """y += alpha p, r -= alpha A p; returns the new r . r."""
    total = 0.0
    for i in range(y.shape[0]):
        for k in range(3):
            y[i, k] += alpha * p[i, k]
            value = r[i, k] - alpha * a_p[i, k]
            r[i, k] = value
            total += value * value
    return total


@njit(cache=True, nogil=True)
def cg_direction(p, r, beta):
    """p = r + beta p: the next conjugate direction."""
    for i in range(p.shape[0]):
        for k in range(3):
            p[i, k] = r[i, k] + beta * p[i, k]


@njit(cache=True, nogil=True)
def advance(position, velocity, scale, y, h):
    """v += S y (that is dv), then x += h v with the new velocity."""
    for i in range(position.shape[0]):
        for k in range(3):
            v = velocity[i, k] + scale[i] * y[i, k]
            velocity[i, k] = v
            position[i, k] += h * v


@register_integrator
class ImplicitEuler(Integrator):
    """Linearised backward Euler with a matrix-free, mass-preconditioned CG solve.

    Settings (class attributes, or set on an instance): ``tolerance``, the CG stop on the relative
    residual |r| / |b| of the scaled system; ``max_iterations`` per step (an unconverged solve
    keeps its last iterate, as B&W do); ``warm_start``, start CG from the previous step's solution
    rather than from 0. After each step ``iterations`` holds the CG iterations it took,
    ``residual`` the relative residual reached and ``converged`` whether it met ``tolerance``.
    """

    name = "implicit-euler"
    convergence_order = 1
    stable_omega_dt = math.inf
    explicit_omega_dt = 2.0  # pairwise gravity and drag are stepped by semi-implicit Euler in it
    stable_decay_dt = 2.0  # drag is in f0 only (explicit): v1 = v0 + h f0 / m, as in Euler
    summary = (
        "order 1, 1 force evaluation + a CG solve on df/dx, not symplectic: energy decays, "
        "stable at any dt for springs, anchors and buoyancy (Baraff-Witkin)"
    )
    tolerance: ClassVar[float] = 1e-10
    max_iterations: ClassVar[int] = 200
    warm_start: ClassVar[bool] = False

    def __init__(self, count: int) -> None:
        shape = (count, 3)
        self.scale = np.zeros(count)  # S = M^-1/2, 1/sqrt(kg); 0 for immovable particles
        self.y = np.zeros(shape)  # the solution in scaled form, dv = S y, sqrt(kg) m/s
        self.b = np.zeros(shape)
        self.r = np.zeros(shape)
        self.p = np.zeros(shape)
        self.a_p = np.zeros(shape)
        self.scaled = np.zeros(shape)  # S p: the position change the differentials act on
        self.k_scaled = np.zeros(shape)  # K S p, N
        self.iterations = 0
        self.residual = 0.0
        self.converged = True

    def step(self, columns: Columns, dt: float, forces: ForceEvaluator) -> None:
        state = columns.state
        np.sqrt(columns.inverse_mass, out=self.scale)
        # b = h S (f0 + h K v0): K v0 is the force change along the unperturbed drift.
        self.k_scaled.fill(0.0)
        forces.add_differential(state, state.velocity, self.k_scaled)
        b_norm2 = right_hand_side(self.b, self.scale, columns.force, self.k_scaled, dt)
        self._solve(state, dt, forces, b_norm2)
        advance(state.position, state.velocity, self.scale, self.y, dt)

    def _apply(self, state: State, h2: float, forces: ForceEvaluator, p: np.ndarray) -> float:
        """a_p = (I - h^2 S K S) p; returns p . a_p."""
        scale_by_row(self.scaled, self.scale, p)
        self.k_scaled.fill(0.0)
        forces.add_differential(state, self.scaled, self.k_scaled)
        return finish_operator(self.a_p, p, self.scale, self.k_scaled, h2)

    def _solve(self, state: State, h: float, forces: ForceEvaluator, b_norm2: float) -> None:
        """Conjugate gradients on (I - h^2 S K S) y = b, into ``self.y``."""
        h2 = h * h
        self.iterations = 0
        if b_norm2 == 0.0:  # at rest in equilibrium: dv = 0 exactly, nothing to iterate
            self.y.fill(0.0)
            self.residual, self.converged = 0.0, True
            return
        if self.warm_start and np.any(self.y):
            self._apply(state, h2, forces, self.y)
            rr = start_residual(self.r, self.b, self.a_p)
        else:
            self.y.fill(0.0)
            np.copyto(self.r, self.b)
            rr = b_norm2
        np.copyto(self.p, self.r)
        goal = self.tolerance * self.tolerance * b_norm2
        while rr > goal and self.iterations < self.max_iterations:
            p_a_p = self._apply(state, h2, forces, self.p)
            if not p_a_p > 0.0:  # a user model with an indefinite differential (or NaN): stop
                break
            rr_next = cg_update(self.y, self.r, self.p, self.a_p, rr / p_a_p)
            cg_direction(self.p, self.r, rr_next / rr)
            rr = rr_next
            self.iterations += 1
        self.residual = math.sqrt(rr / b_norm2)
        self.converged = rr <= goal
