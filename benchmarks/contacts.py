#!/usr/bin/env python3
"""The contact benchmark: 10,000 spheres (r = 0.05 m) settling in a box, motes against Warp's
particle XPBD integrator on the CPU and pymunk (2-D circles).

    python benchmarks/contacts.py [--count N] [--repeats R] [--memory STEPS] [--only NAME ...]
    python benchmarks/bench.py --only contacts      # the same, from the main benchmark

The scene (``motes.scene.pile.box_world``): a jittered 20 x 20 x 25 lattice of 1 kg spheres
(spacing 0.11 m) in a box of a floor and four walls, friction 0.5 on the planes, no restitution,
semi-implicit Euler; one sweep. Two ways of stepping it: dt = 1/600 s, and 60 Hz frames of 4
substeps (dt = 1/240 s). Each engine settles for ``--settle`` s (not timed), then is timed over
``--repeats`` blocks of ``--frames`` frames; the median and the spread (min - max) of the
blocks' time per frame are reported. motes' constrain stage is also split into its phases
(grid, pair search, sweep, velocity pass): ns per contact per sweep and ns per particle for the
grid. Warp runs ``warp.sim.XPBDIntegrator(iterations=1)`` on ``device="cpu"`` with its hash grid
rebuilt every substep, the floor as its ground plane and the walls as static boxes (y up there:
the scene is mapped x, z, y). pymunk runs the 2-D analogue: as many circles, 100 wide, in a box
of static segments, ``space.iterations = 1``.
"""

from __future__ import annotations

import argparse
import os
import resource
import statistics
import time
from collections.abc import Callable

import numpy as np

from motes.ecs.schedule import Stage
from motes.scene.pile import box_world, half_width, lattice

RADIUS = 0.05
FRICTION = 0.5
CONFIGS = (("1/600 s", 1 / 600, 1), ("60 Hz x 4", 1 / 240, 4))
"""(label, dt s, substeps per frame)."""


def shape(count: int) -> tuple[int, int]:
    """(side, layers) of the lattice: side^2 layers >= count, about 25 layers."""
    side = round(np.sqrt(count / 25))
    return side, int(np.ceil(count / side**2))


class Motes:
    name = "motes"

    def __init__(self, count: int) -> None:
        side, layers = shape(count)
        self.world = box_world(side, layers, radius=RADIUS, friction=FRICTION)
        self.count = self.world.particle_count()

    def step(self, dt: float) -> None:
        self.world.step(dt)

    def solver(self):
        return self.world.schedule.stage(Stage.CONSTRAIN)[0]


class Warp:
    name = "warp xpbd"

    def __init__(self, count: int) -> None:
        import warp as wp
        import warp.sim

        wp.config.quiet = True
        wp.init()
        self.wp = wp
        side, layers = shape(count)
        x = lattice(side, layers, RADIUS)[:count]
        builder = warp.sim.ModelBuilder(up_vector=(0.0, 1.0, 0.0))
        builder.default_particle_radius = RADIUS
        for p in x:  # once, at build (not timed)
            builder.add_particle((p[0], p[2], p[1]), (0.0, 0.0, 0.0), 1.0, RADIUS)
        half = half_width(side, RADIUS)
        height = 4.0
        for pos, size in (
            ((-half - 0.5, height, 0.0), (0.5, height, half + 1)),
            ((half + 0.5, height, 0.0), (0.5, height, half + 1)),
            ((0.0, height, -half - 0.5), (half + 1, height, 0.5)),
            ((0.0, height, half + 0.5), (half + 1, height, 0.5)),
        ):
            builder.add_shape_box(body=-1, pos=pos, hx=size[0], hy=size[1], hz=size[2], mu=FRICTION)
        builder.set_ground_plane(mu=FRICTION)
        self.model = builder.finalize(device="cpu")
        self.model.ground = True
        self.model.particle_mu = FRICTION
        self.integrator = warp.sim.XPBDIntegrator(iterations=1)
        self.state_0 = self.model.state()
        self.state_1 = self.model.state()
        self.collide = warp.sim.collide
        self.count = count

    def step(self, dt: float) -> None:
        self.model.particle_grid.build(self.state_0.particle_q, RADIUS * 2.0)
        self.collide(self.model, self.state_0)
        self.state_0.clear_forces()
        self.integrator.simulate(self.model, self.state_0, self.state_1, dt)
        self.state_0, self.state_1 = self.state_1, self.state_0
        self.wp.synchronize()


class Pymunk:
    name = "pymunk (2-D)"

    def __init__(self, count: int) -> None:
        import pymunk

        self.space = pymunk.Space()
        self.space.gravity = (0.0, -9.807)
        self.space.iterations = 1
        wide = 100
        spacing = 2 * RADIUS + 0.01
        rng = np.random.default_rng(1)
        for k in range(count):
            body = pymunk.Body(1.0, pymunk.moment_for_circle(1.0, 0, RADIUS))
            x = (k % wide - (wide - 1) / 2) * spacing + rng.uniform(-0.004, 0.004)
            body.position = (x, RADIUS + 0.005 + (k // wide) * spacing)
            circle = pymunk.Circle(body, RADIUS)
            circle.friction = FRICTION
            self.space.add(body, circle)
        half = wide * spacing / 2 + 0.01
        walls = (((-half, 0), (half, 0)), ((-half, 0), (-half, 50)), ((half, 0), (half, 50)))
        for a, b in walls:
            segment = pymunk.Segment(self.space.static_body, a, b, 0.0)
            segment.friction = FRICTION
            self.space.add(segment)
        self.count = count

    def step(self, dt: float) -> None:
        self.space.step(dt)


def build(name: str, count: int) -> object | None:
    makers: dict[str, Callable[[int], object]] = {"motes": Motes, "warp": Warp, "pymunk": Pymunk}
    try:
        return makers[name](count)
    except ImportError as error:
        print(f"  {name}: not run ({error})")
        return None


def time_frames(engine, dt: float, substeps: int, frames: int, repeats: int) -> list[float]:
    """Seconds per frame of each of ``repeats`` blocks of ``frames`` frames."""
    blocks = []
    for _ in range(repeats):
        began = time.perf_counter()
        for _ in range(frames * substeps):
            engine.step(dt)
        blocks.append((time.perf_counter() - began) / frames)
    return blocks


def phases(engine: Motes, dt: float, steps: int) -> dict[str, float]:
    """Seconds per step of each phase of motes' constrain stage, over ``steps`` steps."""
    solver = engine.solver()
    solver.timings = {}
    for _ in range(steps):
        engine.step(dt)
    out = {k: v / steps for k, v in solver.timings.items()}
    solver.timings = None
    return out


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def memory(count: int, steps: int) -> None:
    engine = Motes(count)
    for _ in range(100):
        engine.step(1 / 240)
    scratch = engine.solver().scratch
    print(f"\nmemory, motes, {steps} steps of dt = 1/240 s after 100 of warm-up:")
    print(f"  start: RSS {rss_mb():.1f} MiB, solver scratch {scratch.nbytes() / 2**20:.2f} MiB")
    for k in range(steps):
        engine.step(1 / 240)
        if (k + 1) % (steps // 5) == 0:
            print(
                f"  step {k + 1:6d}: RSS {rss_mb():.1f} MiB (max "
                f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.1f}), scratch "
                f"{scratch.nbytes() / 2**20:.2f} MiB, grow events {scratch.grow_events}"
            )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--count", type=int, default=10_000)
    parser.add_argument("--settle", type=float, default=1.0, help="s of settling, not timed")
    parser.add_argument("--frames", type=int, default=10, help="frames per timed block")
    parser.add_argument("--repeats", type=int, default=5, help="timed blocks per engine")
    parser.add_argument("--memory", type=int, default=0, help="also the memory check, STEPS")
    parser.add_argument("--only", nargs="+", default=["motes", "warp", "pymunk"])
    args = parser.parse_args(argv)
    print(
        f"contact benchmark: {args.count} spheres r = {RADIUS} m settling in a box, one sweep; "
        f"{os.cpu_count()} cores, load {', '.join(f'{x:.2f}' for x in os.getloadavg())}"
    )
    rows = []
    for label, dt, substeps in CONFIGS:
        for name in args.only:
            engine = build(name, args.count)
            if engine is None:
                continue
            engine.step(dt)  # compiles / loads the kernels
            for _ in range(round(args.settle / dt)):
                engine.step(dt)
            blocks = time_frames(engine, dt, substeps, args.frames, args.repeats)
            median = statistics.median(blocks)
            rows.append((label, engine.name, engine.count, median, min(blocks), max(blocks)))
            print(f"  {label:10s} {engine.name:14s} {1e3 * median:8.2f} ms/frame")
            if isinstance(engine, Motes):
                split = phases(engine, dt, 20)
                last = engine.solver().last
                contacts = last.contacts
                grid = split["grid"] + split["pairs"]
                print(
                    f"    motes phases (us/step): grid {1e6 * split['grid']:.0f}, pairs "
                    f"{1e6 * split['pairs']:.0f}, sweep {1e6 * split['sweep']:.0f}, velocity "
                    f"{1e6 * split['velocity']:.0f}; {last.pair_contacts} pair + "
                    f"{last.plane_contacts} plane contacts, max penetration "
                    f"{1e3 * last.max_penetration:.2f} mm; sweep "
                    f"{1e9 * split['sweep'] / contacts:.1f} ns/contact, grid "
                    f"{1e9 * grid / engine.count:.0f} ns/particle"
                )
    print("\n| step | engine | particles | ms/frame median | min - max |")
    print("| --- | --- | --- | --- | --- |")
    for label, name, count, median, low, high in rows:
        spread = f"{1e3 * low:.2f} - {1e3 * high:.2f}"
        print(f"| {label} | {name} | {count} | {1e3 * median:.2f} | {spread} |")
    if args.memory:
        memory(args.count, args.memory)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
