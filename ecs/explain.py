"""``motes run SCENE --explain``: the models a scene activates and what each costs per frame.

The costs are measured on a throwaway copy of the world (built from the same scene), so the run
itself is unaffected: each system's stage method is wrapped with a timer for a few hundred frames.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from ecs.world import World


@dataclass
class Cost:
    """One scheduled system: its stage, name, what it acts on and its cost per frame (s)."""

    stage: str
    name: str
    description: str
    seconds: float = 0.0


def _timed(cost: Cost, method: Callable[..., Any]) -> Callable[..., Any]:
    def wrapper(*args: Any) -> Any:
        started = time.perf_counter()
        result = method(*args)
        cost.seconds += time.perf_counter() - started
        return result

    return wrapper


def measure(world: World, dt: float, frames: int = 200) -> tuple[list[Cost], float]:
    """Per-system costs (s per frame) and the whole step's, over ``frames`` steps of ``world``."""
    world.step(dt)  # build, compile, warm the caches
    forces = world._forces
    costs: list[Cost] = []
    clear = Cost("clear", "clear-forces", "zero the accumulators, then add the constant forces")
    forces.clear = _timed(clear, forces.clear)
    costs.append(clear)
    for system in world.schedule:
        describe = getattr(system, "describe", None)
        cost = Cost(system.stage.label, system.name, describe() if describe else "")
        method_name = {"force": "accumulate", "integrate": "step", "record": "observe"}.get(
            cost.stage
        )
        if cost.stage == "integrate" and not hasattr(system, "step"):
            method_name = "advance"
        if cost.stage == "clear":
            continue
        if getattr(system, "constant_force", None) is not None:
            cost.description += " (constant: folded into clear)"
        else:
            setattr(system, method_name, _timed(cost, getattr(system, method_name)))
        costs.append(cost)
    started = time.perf_counter()
    world.run(frames, dt)
    total = (time.perf_counter() - started) / frames
    for cost in costs:
        cost.seconds /= frames
    return costs, total


def report(name: str, world: World, dt: float, frames: int = 200) -> str:
    """The table ``--explain`` prints."""
    costs, total = measure(world, dt, frames)
    lines = [f"{name}: {world.particle_count()} particles; active systems, cost per frame:"]
    for cost in costs:
        lines.append(
            f"  {cost.stage:<9} {cost.name:<20} {1e6 * cost.seconds:9.1f} us  {cost.description}"
        )
    accounted = sum(c.seconds for c in costs)
    lines.append(f"  {'':<9} {'engine overhead':<20} {1e6 * (total - accounted):9.1f} us")
    lines.append(f"  {'':<9} {'whole step':<20} {1e6 * total:9.1f} us")
    return "\n".join(lines)
