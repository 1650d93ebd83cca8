#!/usr/bin/env python3
"""Speed and quality side by side (issue 20 item 4): what a step costs and what it achieves.

    python benchmarks/contacts_quality.py [--repeats R] [--only rope chain]

Scenes (semi-implicit Euler, one step a frame, defaults: no ``iterations`` set):
- ``rope``: 50 rods of 0.1 m between 0.1 kg particles, hung from a fixed point by the first and
  released horizontally, 60 Hz for 2 s (the swing from release, where a step moves the tail
  farthest against its links).
- ``chain``: the same with 1,000 rods, 60 Hz for 2 s.
- ``column``: 40 spheres of r = 0.05 m and 1 kg stacked touching on a floor (restitution 0.1,
  friction 0.4, the pairs' too), 60 Hz frames of 4 substeps for 3 s: the overlaps at the end
  (the deepest, the bottom pair's and the median, as fractions of r) and the RMS and largest
  speed; timed per 60 Hz frame.

Each scene is run ``--repeats`` times from its start after one untimed run (kernels loaded,
caches warm), every step but the first timed; the time per step is the median over the runs
(min and max beside it). Quality,
from the untimed run: the largest relative length error |length - l| / l over every rod and step
(measured from the positions, not from the solver's own report), steps that ended above the
residual 1e-9 and those at a cap, steps that took the fallback projection, and the energy change
from the start (J; no damping: a loss is the fallback's damping).

Warp's XPBD (1.9) on the same scenes runs only if ``warp`` is importable; otherwise a line says
it is not installed. Time only on an idle machine: the load (``os.getloadavg``) is printed.
"""

from __future__ import annotations

import argparse
import os
import statistics
import time
from collections.abc import Callable

import numpy as np

from motes.components import ContactSettings, Rod
from motes.ecs import World
from motes.ecs.schedule import Stage
from motes.systems.constraints.bond_solve import TOLERANCE

LINK = 0.1
"""Rod length, m."""
MASS = 0.1
"""Particle mass, kg."""
SCENES = {"rope": (50, 60, 2.0), "chain": (1000, 60, 2.0)}
"""name: (rods, frames per second, seconds)."""
RADIUS = 0.05
"""The column's spheres, m."""
COLUMN = (40, 4, 3.0)
"""The column's spheres, substeps of a 60 Hz frame, seconds."""


def rope(rods: int) -> World:
    """``rods`` rods of LINK between particles of MASS along +x, hung from the origin."""
    world = World(integrator="semi-implicit-euler")
    ids = world.spawn_particles([[LINK * (k + 1), 0.0, 0.0] for k in range(rods)], None, MASS)
    world.rod(int(ids[0]), point=(0.0, 0.0, 0.0))
    for k in range(1, rods):
        world.rod(int(ids[k]), int(ids[k - 1]))
    return world


def length_error(world: World) -> Callable[[], float]:
    """A function giving the largest |length - l| / l of ``world``'s rods now (rows gathered
    once: the rope does not change while it runs)."""
    rods = [rod for _, rod in world.query(Rod)]
    a = world.view.rows(np.array([rod.a for rod in rods]))
    joined = np.array([rod.b is not None for rod in rods])
    b = np.zeros(len(rods), dtype=np.int64)
    b[joined] = world.view.rows(np.array([rod.b for rod in rods if rod.b is not None]))
    point = np.array([rod.point if rod.b is None else (0.0, 0.0, 0.0) for rod in rods])
    length = np.array([rod.length for rod in rods])

    def error() -> float:
        x = world.positions
        ends = np.where(joined[:, None], x[b], point)
        return float(np.max(np.abs(np.linalg.norm(x[a] - ends, axis=1) - length) / length))

    return error


def quality(rods: int, hz: int, seconds: float) -> dict[str, float]:
    """One run of the scene, measured after every step."""
    world = rope(rods)
    solver = world.schedule.stage(Stage.CONSTRAIN)[0]
    error = length_error(world)
    start = world.view.kinetic_energy() + world.view.potential_energy()
    worst, above, capped, fallbacks = 0.0, 0, 0, 0
    for _ in range(round(hz * seconds)):
        world.step(1.0 / hz)
        last = solver.last
        worst = max(worst, error())
        above += int(last.capped_components > 0 or last.link_residual > TOLERANCE)
        capped += int(last.capped_components > 0)
        fallbacks += int(last.fallbacks > 0)
    energy = world.view.kinetic_energy() + world.view.potential_energy() - start
    return {"error": worst, "above": above, "capped": capped, "fallbacks": fallbacks,
            "energy": energy}  # fmt: skip


def timed(rods: int, hz: int, seconds: float, repeats: int) -> list[float]:
    """Seconds per step of ``repeats`` runs from the start, all steps but the first (which
    builds the schedule and the bonds' elimination program) timed."""
    out = []
    steps = round(hz * seconds) - 1
    for _ in range(repeats):
        world = rope(rods)
        world.step(1.0 / hz)
        began = time.perf_counter()
        world.run(steps, 1.0 / hz)
        out.append((time.perf_counter() - began) / steps)
    return out


def column(count: int) -> World:
    """``count`` spheres of RADIUS and 1 kg stacked touching on a floor at z = 0."""
    settings = ContactSettings(restitution=0.1, friction=0.4)
    world = World(integrator="semi-implicit-euler", contacts=settings)
    world.plane((0.0, 0.0, 1.0), 0.0, restitution=0.1, friction=0.4)
    z = RADIUS + 2 * RADIUS * np.arange(count)
    world.spawn_particles(np.column_stack([0 * z, 0 * z, z]), None, 1.0, radii=RADIUS)
    return world


def column_line(repeats: int) -> str:
    """The column's quality at the end of its run and its time per 60 Hz frame."""
    count, substeps, seconds = COLUMN
    dt, frames = 1.0 / (60 * substeps), round(60 * seconds)
    times = []
    for k in range(repeats + 1):  # the first run loads the kernels and is not timed
        world = column(count)
        began = time.perf_counter()
        world.run(frames * substeps, dt)
        if k:
            times.append((time.perf_counter() - began) / frames)
    z = np.sort(world.positions[:, 2])
    pair = (2 * RADIUS - np.diff(z)) / RADIUS  # a straight column: neighbours by height
    floor = (RADIUS - z[0]) / RADIUS
    speed = np.linalg.norm(world.velocities, axis=1)
    return (
        f"column ({count} spheres, 60 Hz x {substeps}, {seconds:g} s): "
        f"{1e3 * statistics.median(times):.4f} ms a frame ({repeats} runs); overlap deepest "
        f"{max(pair.max(), floor):.3g} r (bottom pair {pair[0]:.3g} r, floor {floor:.3g} r), "
        f"median {np.median(pair):.3g} r; RMS speed {np.sqrt(np.mean(speed**2)):.2g} m/s, "
        f"largest {speed.max():.2g} m/s"
    )


def warp_line() -> str:
    try:
        import warp  # noqa: F401
    except ImportError:
        return "warp: not installed (pip install warp-lang==1.9.1), its XPBD is not compared"
    return "warp: installed, but this script has no Warp version of these scenes: not compared"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--repeats", type=int, default=5)
    names = [*SCENES, "column"]
    parser.add_argument("--only", nargs="+", choices=names, default=names)
    args = parser.parse_args(argv)
    load = os.getloadavg()
    print(f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f} on {os.cpu_count()} cores")
    for name in args.only:
        if name == "column":
            print(column_line(args.repeats))
            continue
        rods, hz, seconds = SCENES[name]
        q = quality(rods, hz, seconds)  # also loads the kernels before the timing
        t = timed(rods, hz, seconds, args.repeats)
        steps = round(hz * seconds)
        print(
            f"{name} ({rods} rods, {hz} Hz, {seconds:g} s from release): "
            f"{1e3 * statistics.median(t):.4f} ms a step (min {1e3 * min(t):.4f}, "
            f"max {1e3 * max(t):.4f}, {args.repeats} runs); largest length error "
            f"{q['error']:.2g}; {q['above']:.0f} of {steps} steps above {TOLERANCE:g} "
            f"({q['capped']:.0f} capped); {q['fallbacks']:.0f} fallback steps; energy change "
            f"{q['energy']:+.3g} J"
        )
    print(warp_line())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
