"""The price of each integrator beyond its order: energy drift per period, and time per step.

- Energy: on the oscillator (k = m = 1 so omega = 1 rad/s, x0 = 1 m) at several omega dt, the
  relative change of the energy per period, from the energy averaged over the first period to
  that averaged over the last (averaging cancels the bounded oscillation of symplectic methods,
  so what remains is drift: growth for explicit Euler, numerical damping for implicit Euler).
- Time: wall time per step (median of 3) on the benchmark cloth (32 x 32 unit masses, k = 500
  N/m, dt = 1/600 s), and its ratio to semi-implicit Euler's, measured in the same run.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import dataclass

import numpy as np

from motes.scene.cloth import Cloth
from motes.study.problems import oscillator

OMEGA_DT = (0.01, 0.1, 0.5, 1.0)
BASELINE = "semi-implicit-euler"


@dataclass(frozen=True)
class EnergyDrift:
    """Relative energy change per period at ``omega_dt`` (negative: lost; 0.01 = 1 %)."""

    integrator: str
    omega_dt: float
    per_period: float


@dataclass(frozen=True)
class StepCost:
    """Wall time per step on the 32 x 32 cloth, s, and its ratio to semi-implicit Euler's."""

    integrator: str
    seconds_per_step: float
    ratio: float


def energy_drift(integrator: str, omega_dt: float, periods: int) -> EnergyDrift:
    """Per-period change of the period-averaged energy over ``periods`` periods."""
    world = oscillator(integrator)
    per_period = max(1, round(2 * math.pi / omega_dt))
    energies = np.empty(periods * per_period)
    for step in range(energies.size):
        world.step(omega_dt)
        energies[step] = world.view.kinetic_energy() + world.view.potential_energy()
    first, last = energies[:per_period].mean(), energies[-per_period:].mean()
    change = (last / first) ** (1.0 / (periods - 1)) - 1.0 if first > 0 else math.nan
    return EnergyDrift(integrator, omega_dt, float(change))


def step_costs(integrators: list[str], steps: int) -> list[StepCost]:
    """Seconds per step of each integrator on the cloth, interleaved, median of 3."""
    worlds = {name: Cloth(32).world(name) for name in integrators}
    for world in worlds.values():
        world.step(1 / 600)  # compile and build outside the timing
    times: dict[str, list[float]] = {name: [] for name in integrators}
    for _ in range(3):
        for name, world in worlds.items():
            started = time.perf_counter()
            world.run(steps, 1 / 600)
            times[name].append((time.perf_counter() - started) / steps)
    medians = {name: statistics.median(values) for name, values in times.items()}
    base = medians.get(BASELINE, next(iter(medians.values())))
    return [StepCost(name, medians[name], medians[name] / base) for name in integrators]


def price(integrators: list[str], quick: bool) -> tuple[list[EnergyDrift], list[StepCost]]:
    """Both tables of this module for ``integrators`` (``quick``: fewer periods and steps)."""
    periods = 4 if quick else 10
    drifts = [energy_drift(name, z, periods) for name in integrators for z in OMEGA_DT]
    return drifts, step_costs(integrators, 100 if quick else 400)


def price_markdown(drifts: list[EnergyDrift], costs: list[StepCost]) -> list[str]:
    """The report's section on energy drift and time per step."""
    names = list(dict.fromkeys(d.integrator for d in drifts))
    lines = [
        "## The price beyond the order: energy drift and time per step",
        "",
        "Oscillator (omega = 1 rad/s): relative change of the period-averaged energy per period "
        "(negative: numerical damping; the symplectic methods' bounded oscillation averages out).",
        "",
        "| integrator | " + " | ".join(f"omega dt = {z:g}" for z in OMEGA_DT) + " |",
        "| --- |" + " --- |" * len(OMEGA_DT),
    ]
    for name in names:
        cells = [f"{100 * d.per_period:+.3g} %" for d in drifts if d.integrator == name]
        lines.append(f"| {name} | " + " | ".join(cells) + " |")
    lines += [
        "",
        "Wall time per step on the 32 x 32 cloth (1,024 particles, 1,984 springs, dt = 1/600 s), "
        "median of 3, in one run:",
        "",
        "| integrator | us per step | relative to semi-implicit-euler |",
        "| --- | --- | --- |",
    ]
    lines += [
        f"| {c.integrator} | {1e6 * c.seconds_per_step:.1f} | {c.ratio:.2f}x |" for c in costs
    ]
    return lines
