"""The blow-up guard: stop a run whose state is non-finite or too large to record as float32.

It runs first in the record stage, so a bad frame is never recorded. The error names the frame,
the particle and the likely cause: dt against the stiffest part of the model.
"""

from __future__ import annotations

import numpy as np

from motes.ecs.contracts import WorldView
from motes.ecs.errors import BlowUpError, SceneError
from motes.ecs.registry import register_system
from motes.ecs.schedule import Stage
from motes.ecs.stability import estimate
from motes.systems.integrators.kernels import STATE_LIMIT, first_bad


def stiffest_part(world: WorldView) -> tuple[float, str] | None:
    """The highest angular frequency (rad/s) among the active force models, and its source."""
    found = [model.stiffest() for model in world.force_models()]
    # omega = 0 (a spring of k = 0) oscillates at no frequency: it cannot explain a blow-up.
    candidates = [c for c in found if c is not None and np.isfinite(c[0]) and c[0] > 0.0]
    return max(candidates, key=lambda c: c[0]) if candidates else None


def likely_cause(world: WorldView, dt: float) -> str:
    """A phrase comparing omega dt of the stiffest part (or lambda dt of the strongest drag) with
    the integrator's stability limit."""
    integrator = world.active_integrator()
    # Drag linearised at rest: the blown-up speeds would make any quadratic drag look guilty.
    whole = estimate(world, dt, np.zeros_like(world.columns.state.velocity))
    if whole.limiting.startswith("drag") and not whole.stable:
        return (
            f"likely cause: dt = {dt:g} s against {whole.limiting}: lambda dt = "
            f"{whole.decay_max * dt:.3g}, {integrator.name} is stable below "
            f"{integrator.stable_decay_dt:.3g} (dt < {whole.dt_max:.3g} s; motes check)"
        )
    stiffest = stiffest_part(world)
    if stiffest is None:
        return f"dt = {dt:g} s; no spring or other oscillating model explains it"
    omega, what = stiffest
    limit = integrator.stable_omega_dt
    if integrator.adaptive:
        return (
            f"dt = {dt:g} s; {integrator.name} sizes its substeps to its tolerance, so dt is not "
            f"the likely cause unless its smallest substep ran out (stiffest: {what}, "
            f"omega dt = {omega * dt:.3g})"
        )
    if not np.isfinite(limit):
        return (
            f"dt = {dt:g} s; {integrator.name} is stable on springs at any dt, so look at the "
            "forces it treats explicitly (pairwise gravity, drag)"
        )
    if limit == 0.0:
        return (
            f"{integrator.name} is unstable on any undamped oscillation; the stiffest is {what}, "
            f"omega dt = {omega * dt:.3g} (try semi-implicit-euler)"
        )
    return (
        f"likely cause: dt = {dt:g} s against {what}: omega dt = {omega * dt:.3g}, "
        f"{integrator.name} is stable below {limit:.3g} (dt < {limit / omega:.3g} s); "
        f"the whole model's predicted limit is dt_max = {whole.dt_max:.3g} s (motes check)"
    )


def check_initial_state(world: WorldView, source: str | None = None) -> None:
    """Frame 0 guarded like every other frame: :class:`~motes.ecs.errors.BlowUpError` at frame
    0 if the initial state is non-finite or beyond float32 (what a recording holds).

    With ``source`` (a scene file) the error is a :class:`~motes.ecs.errors.SceneError` naming
    it: such a state is bad input, not a blow-up.
    """
    state = world.columns.state
    row, which = first_bad(state.position, state.velocity, STATE_LIMIT, 0, state.count)
    if row < 0:
        return
    entity = int(world.columns.entity_ids[row])
    quantity = "position" if which == 0 else "velocity"
    cause = f"the initial state; |{quantity}| must be finite and <= {STATE_LIMIT:.4g} (float32)"
    error = BlowUpError(world.frame, entity, int(row), quantity, cause)
    if source is not None:
        raise SceneError(f"{source}: {error.message(world.label(entity))}")
    error.args = (error.message(world.label(entity)),)
    raise error


@register_system
class BlowUpGuard:
    """Raise :class:`~motes.ecs.errors.BlowUpError` on a non-finite or float32-overflowing state."""

    name = "blow-up-guard"
    stage = Stage.RECORD
    order = -1

    @classmethod
    def wanted(cls, world: WorldView) -> bool:
        return True

    def __init__(self, world: WorldView) -> None:
        pass

    def observe(self, world: WorldView) -> None:
        check = world.state_check
        if check is None:  # the integrator did not scan the state it wrote: scan it here
            state = world.built_columns.state
            check = first_bad(state.position, state.velocity, STATE_LIMIT, 0, state.count)
        row, which = check
        if row < 0:
            return
        dt = world.last_dt
        entity = int(world.built_columns.entity_ids[row])
        quantity = "position" if which == 0 else "velocity"
        error = BlowUpError(world.frame, entity, int(row), quantity, likely_cause(world, dt))
        error.args = (error.message(world.label(entity)),)
        raise error

    def describe(self) -> str:
        return "stop on non-finite or float32-overflowing state"
