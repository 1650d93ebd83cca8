"""The per-entity esper baseline: one entity per particle, plain-float components, esper Processors.

This is how a world would be written on esper alone, without motes' columns: every particle is an
entity with ``Pos``, ``Vel``, ``Frc`` (three Python floats each) and ``Body`` (mass, inverse
mass); every spring is an entity with a ``Link``. Four Processors run per step, in this order:
clear the forces, add the spring forces, add the weights m g, and the semi-implicit Euler step
v += (f / m) dt, p += v dt, each a Python loop over the entities. The physics and the order of the
floating-point operations follow motes, so the results agree to rounding.

A ``Link`` holds references to its ends' components, resolved once when it is made, rather than
their entity ids: the fastest way to write the spring loop on esper, so the baseline is not
slowed by lookups that a careful esper user would avoid.

esper keeps its worlds in module globals: the baseline runs in a world of its own name, switches
back to the caller's world after each call and deletes its world in :meth:`EsperRunner.close`.
Units: m, m/s, kg, N, s.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

import esper
import numpy as np
from scenes import Scene, UnsupportedError

_world_ids = itertools.count(1)


@dataclass(slots=True)
class Pos:
    """Position, m."""

    x: float
    y: float
    z: float


@dataclass(slots=True)
class Vel:
    """Velocity, m/s."""

    x: float
    y: float
    z: float


@dataclass(slots=True)
class Frc:
    """Force accumulator, N."""

    x: float = 0.0
    y: float = 0.0
    z: float = 0.0


@dataclass(slots=True)
class Body:
    """Mass, kg (``math.inf`` is immovable), and inverse mass, 1/kg (0 for immovable)."""

    mass: float
    inverse_mass: float


@dataclass(slots=True)
class Link:
    """A Hooke spring: its ends' position and force components, stiffness N/m, rest length m."""

    pos_a: Pos
    pos_b: Pos
    frc_a: Frc
    frc_b: Frc
    stiffness: float
    rest_length: float


class ClearForces(esper.Processor):
    """Zero every force accumulator."""

    def process(self, dt: float) -> None:
        for _, f in esper.get_component(Frc):
            f.x = 0.0
            f.y = 0.0
            f.z = 0.0


class SpringForces(esper.Processor):
    """f_a = -k (L - l) d / L, f_b = -f_a, d = p_a - p_b; nothing at L = 0 (as motes)."""

    def process(self, dt: float) -> None:
        sqrt = math.sqrt
        for _, s in esper.get_component(Link):
            pa = s.pos_a
            pb = s.pos_b
            dx = pa.x - pb.x
            dy = pa.y - pb.y
            dz = pa.z - pb.z
            length = sqrt(dx * dx + dy * dy + dz * dz)
            if length == 0.0:
                continue
            scale = -s.stiffness * (length - s.rest_length) / length
            fa = s.frc_a
            fb = s.frc_b
            fa.x += scale * dx
            fa.y += scale * dy
            fa.z += scale * dz
            fb.x -= scale * dx
            fb.y -= scale * dy
            fb.z -= scale * dz


class Weights(esper.Processor):
    """f += m g on movable particles (immovable ones get nothing); ``gravity`` in m/s^2."""

    def __init__(self, gravity: tuple[float, float, float]) -> None:
        self.gravity = gravity

    def process(self, dt: float) -> None:
        gx, gy, gz = self.gravity
        for _, (f, body) in esper.get_components(Frc, Body):
            if body.inverse_mass > 0.0:
                m = body.mass
                f.x += m * gx
                f.y += m * gy
                f.z += m * gz


class SemiImplicitEuler(esper.Processor):
    """v += (f / m) dt, then p += v dt with the new v (``dt`` in s)."""

    def process(self, dt: float) -> None:
        for _, (p, v, f, body) in esper.get_components(Pos, Vel, Frc, Body):
            w = body.inverse_mass * dt
            vx = v.x + w * f.x
            vy = v.y + w * f.y
            vz = v.z + w * f.z
            v.x = vx
            v.y = vy
            v.z = vz
            p.x += vx * dt
            p.y += vy * dt
            p.z += vz * dt


class EsperRunner:
    """A :class:`~scenes.Scene` as esper entities and Processors, in an esper world of its own."""

    name = "esper"

    def __init__(self, scene: Scene) -> None:
        if scene.gravitating:
            pairs = scene.work_per_step
            raise UnsupportedError(
                f"pairwise gravity per entity is a pure-Python O(N^2) loop ({pairs:,} pairs "
                f"per step at about 1.1 us a pair in CPython: ~{pairs * 1.1e-6:.0f} s a step): "
                "not run"
            )
        self.scene = scene
        self.world_name = f"motes-bench-esper-{next(_world_ids)}"
        self._closed = False
        with self._context():
            self.entities: list[int] = []
            self.pos: list[Pos] = []
            self.vel: list[Vel] = []
            frc: list[Frc] = []
            inverse_mass = scene.inverse_mass
            for p, v, m, w in zip(
                scene.position.tolist(),
                scene.velocity.tolist(),
                scene.mass.tolist(),
                inverse_mass.tolist(),
                strict=True,
            ):
                pos, vel, f = Pos(*p), Vel(*v), Frc()
                self.entities.append(esper.create_entity(pos, vel, f, Body(m, w)))
                self.pos.append(pos)
                self.vel.append(vel)
                frc.append(f)
            for a, b, k, rest in scene.spring_rows():
                esper.create_entity(Link(self.pos[a], self.pos[b], frc[a], frc[b], k, rest))
            gravity = tuple(float(g) for g in scene.gravity)
            esper.add_processor(ClearForces(), priority=4)
            if scene.spring_count:
                esper.add_processor(SpringForces(), priority=3)
            if any(gravity):
                esper.add_processor(Weights(gravity), priority=2)  # type: ignore[arg-type]
            esper.add_processor(SemiImplicitEuler(), priority=1)

    @contextmanager
    def _context(self) -> Iterator[None]:
        if self._closed:
            raise RuntimeError(f"esper world {self.world_name} is closed")
        previous = esper.current_world
        esper.switch_world(self.world_name)
        try:
            yield
        finally:
            esper.switch_world(previous)

    def reset(self) -> None:
        """Back to the scene's initial positions (m) and velocities (m/s)."""
        for pos, p in zip(self.pos, self.scene.position.tolist(), strict=True):
            pos.x, pos.y, pos.z = p
        for vel, v in zip(self.vel, self.scene.velocity.tolist(), strict=True):
            vel.x, vel.y, vel.z = v

    def run(self, steps: int, dt: float) -> None:
        """Take ``steps`` steps of ``dt`` seconds (``esper.process(dt)`` each)."""
        with self._context():
            process = esper.process
            for _ in range(steps):
                process(dt)

    def positions(self) -> np.ndarray:
        """The positions, float64 (N, 3), m, in scene row order."""
        return np.array([(p.x, p.y, p.z) for p in self.pos])

    def close(self) -> None:
        """Delete this runner's esper world (switching away from it first if it is current)."""
        if self._closed:
            return
        self._closed = True
        if self.world_name in esper.list_worlds():
            if esper.current_world == self.world_name:
                esper.switch_world("default")
            esper.delete_world(self.world_name)


def build(scene: Scene) -> EsperRunner:
    """The per-entity esper baseline for ``scene``."""
    return EsperRunner(scene)
