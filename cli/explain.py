"""``motes run SCENE --explain``: the systems a scene activates and what each costs per frame.

The costs are measured by :meth:`motes.ecs.view.View.profile` on a throwaway copy of the world
(built from the same scene), so the run itself is unaffected. An adaptive integrator (dopri5) also
reports how many substeps its steps took, on average, over the measured frames, and the
constrain stage what it achieved over them (:mod:`motes.systems.constraints.achieved`; the
end-of-run line of ``motes run`` reports the same over the run: :func:`achieved_clause`).
"""

from __future__ import annotations

from motes.ecs.schedule import Stage
from motes.ecs.world import World
from motes.systems.constraints.achieved import achieved


def report(name: str, world: World, dt: float, frames: int = 200) -> str:
    """The table ``--explain`` prints, measured over ``frames`` steps of ``world``."""
    integrator = world.view.active_integrator()  # profile steps this instance (then rebuilds)
    solvers = world.schedule.stage(Stage.CONSTRAIN)  # and these
    costs, total = world.view.profile(frames, dt)
    lines = [f"{name}: {world.particle_count()} particles; active systems, cost per frame:"]
    for cost in costs:
        lines.append(
            f"  {cost.stage:<9} {cost.name:<20} {1e6 * cost.seconds:9.1f} us  {cost.description}"
        )
    accounted = sum(c.seconds for c in costs)
    lines.append(f"  {'':<9} {'engine overhead':<20} {1e6 * (total - accounted):9.1f} us")
    lines.append(f"  {'':<9} {'whole step':<20} {1e6 * total:9.1f} us")
    if integrator.adaptive:
        mean = getattr(integrator, "mean_substeps", float("nan"))
        tolerance = getattr(integrator, "tolerance", float("nan"))
        lines.append(
            f"  {integrator.name}: {mean:.3g} substeps a step on average over "
            f"{frames + 1} steps (tolerance {tolerance:g})"
        )
    for name, solved in achieved(solvers):
        lines.append(f"  {name}: {solved.sentence()}")
    return "\n".join(lines)


def achieved_clause(world: World) -> str:
    """'; ' and what the constrain stage achieved over the run, for the end-of-run line; '' when
    the world has no constraints."""
    found = achieved(world.schedule.stage(Stage.CONSTRAIN))
    return "".join(f"; {name}: {solved.sentence()}" for name, solved in found)
