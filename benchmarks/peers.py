"""Peers: other engines running the same scenes, each optional.

- NVIDIA Warp (``pip install warp-lang``), CPU backend: the spring scenes (cloth, chain, free
  particles) written as Warp kernels on ``device="cpu"``, float64 like motes
  (:mod:`warp_kernels`).
- pymunk (``pip install pymunk``): the planar spring scenes (cloth, chain) in 2-D, the x-z plane
  mapped to pymunk's x-y, springs as ``DampedSpring`` constraints with zero damping, one solver
  iteration, immovable particles as static bodies.

A builder raises :class:`~scenes.UnsupportedError` with a note when its engine is not installed or
cannot run the scene; the benchmark prints the note and goes on. Units: m, m/s, kg, N/m, s.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from scenes import Scene, UnsupportedError


def _version(module: Any) -> str:
    return str(getattr(module, "__version__", getattr(module, "version", "?")))


def warp_version() -> str | None:
    """The installed Warp version, or None."""
    try:
        import warp
    except ImportError:
        return None
    return _version(warp)


def pymunk_version() -> str | None:
    """The installed pymunk version, or None."""
    try:
        import pymunk
    except ImportError:
        return None
    return _version(pymunk)


class WarpRunner:
    """A spring scene as two Warp kernels per step on the CPU device, float64."""

    name = "warp"
    device = "cpu"

    def __init__(self, scene: Scene) -> None:
        try:
            import warp as wp
            import warp_kernels
        except ImportError as error:
            raise UnsupportedError(f"warp-lang not installed ({error})") from None
        if scene.gravitating:
            raise UnsupportedError("pairwise gravity not written for Warp here")
        wp.init()
        self.wp = wp
        self.kernels = warp_kernels
        self.scene = scene
        device = self.device

        def vec3(array: np.ndarray) -> Any:
            return wp.array(array, dtype=wp.vec3d, device=device)

        self.position = vec3(scene.position)
        self.velocity = vec3(scene.velocity)
        self.force = wp.zeros(scene.count, dtype=wp.vec3d, device=device)
        self.weight = vec3(scene.weight)
        self.inverse_mass = wp.array(scene.inverse_mass, dtype=wp.float64, device=device)
        self.end_a = wp.array(scene.spring_a.astype(np.int32), dtype=wp.int32, device=device)
        self.end_b = wp.array(scene.spring_b.astype(np.int32), dtype=wp.int32, device=device)
        self.stiffness = wp.array(scene.stiffness, dtype=wp.float64, device=device)
        self.rest_length = wp.array(scene.rest_length, dtype=wp.float64, device=device)

    def _commands(self, dt: float) -> list[Any]:
        """The step's launches, recorded once (``record_cmd``) so a step only replays them."""
        wp = self.wp
        commands = []
        if self.scene.spring_count:
            commands.append(
                wp.launch(
                    self.kernels.spring_forces,
                    dim=self.scene.spring_count,
                    inputs=[
                        self.position,
                        self.end_a,
                        self.end_b,
                        self.stiffness,
                        self.rest_length,
                        self.force,
                    ],
                    device=self.device,
                    record_cmd=True,
                )
            )
        commands.append(
            wp.launch(
                self.kernels.integrate,
                dim=self.scene.count,
                inputs=[
                    self.position,
                    self.velocity,
                    self.force,
                    self.weight,
                    self.inverse_mass,
                    wp.float64(dt),
                ],
                device=self.device,
                record_cmd=True,
            )
        )
        return commands

    def reset(self) -> None:
        """Back to the scene's initial positions (m) and velocities (m/s), forces zero."""
        self.position.assign(self.scene.position)
        self.velocity.assign(self.scene.velocity)
        self.force.zero_()

    def run(self, steps: int, dt: float) -> None:
        """Take ``steps`` steps of ``dt`` seconds."""
        commands = [command.launch for command in self._commands(dt)]
        for _ in range(steps):
            for launch in commands:
                launch()
        self.wp.synchronize_device(self.device)

    def positions(self) -> np.ndarray:
        """A copy of the positions, float64 (N, 3), m."""
        return np.array(self.position.numpy(), dtype=np.float64).reshape(-1, 3)

    def close(self) -> None:
        """Nothing to release (the arrays go with the runner)."""


class PymunkRunner:
    """A planar spring scene in pymunk: bodies, zero-damping ``DampedSpring``s, 1 iteration.

    pymunk moves positions with the old velocity before it applies forces (p += v dt, then
    v += a dt): after k steps its positions are semi-implicit Euler's after k - 1, which is what
    :attr:`position_lag` tells the deviation check.
    """

    name = "pymunk"
    position_lag = 1

    def __init__(self, scene: Scene) -> None:
        try:
            import pymunk
        except ImportError as error:
            raise UnsupportedError(f"pymunk not installed ({error})") from None
        if scene.gravitating:
            raise UnsupportedError("pymunk has no pairwise gravity")
        if not scene.planar:
            raise UnsupportedError("2-D engine: runs only scenes that stay in the x-z plane")
        self.scene = scene
        space = pymunk.Space()
        space.iterations = 1
        space.gravity = (float(scene.gravity[0]), float(scene.gravity[2]))
        self.bodies = []
        for mass in scene.mass.tolist():
            if math.isinf(mass):
                body = pymunk.Body(body_type=pymunk.Body.STATIC)
            else:
                body = pymunk.Body(mass, math.inf)
            self.bodies.append(body)
        self.space = space
        self.reset()
        space.add(*self.bodies)
        springs = [
            pymunk.DampedSpring(self.bodies[a], self.bodies[b], (0, 0), (0, 0), rest, k, 0.0)
            for a, b, k, rest in scene.spring_rows()
        ]
        space.add(*springs)

    def reset(self) -> None:
        """Back to the scene's initial positions (m) and velocities (m/s), x-z as pymunk's x-y."""
        position = self.scene.position[:, [0, 2]].tolist()
        velocity = self.scene.velocity[:, [0, 2]].tolist()
        for body, p, v in zip(self.bodies, position, velocity, strict=True):
            body.position = p
            if body.body_type != body.STATIC:
                body.velocity = v

    def run(self, steps: int, dt: float) -> None:
        """Take ``steps`` steps of ``dt`` seconds."""
        step = self.space.step
        for _ in range(steps):
            step(dt)

    def positions(self) -> np.ndarray:
        """The positions, float64 (N, 3), m, back in the x-z plane (y = 0)."""
        planar = np.array([tuple(body.position) for body in self.bodies], dtype=np.float64)
        out = np.zeros((len(self.bodies), 3))
        out[:, 0] = planar[:, 0]
        out[:, 2] = planar[:, 1]
        return out

    def close(self) -> None:
        """Nothing to release."""


def build_warp(scene: Scene) -> WarpRunner:
    """The Warp CPU peer for ``scene`` (``UnsupportedError``: not installed, no springs law)."""
    return WarpRunner(scene)


def build_pymunk(scene: Scene) -> PymunkRunner:
    """The pymunk peer for ``scene`` (``UnsupportedError`` if not installed or not planar)."""
    return PymunkRunner(scene)
