"""A pile of 1,000 spheres settling in a box of planes: the solver's integration test."""

from __future__ import annotations

import numpy as np
import pytest

from motes.components import Plane
from motes.ecs.schedule import Stage
from motes.scene.pile import box_world

G = 9.807
DT = 1 / 600
R = 0.05

pytestmark = pytest.mark.slow


def test_pile_settles_without_gaining_energy_or_leaving_the_box():
    world = box_world(10, 10, radius=R)
    start = world.view.kinetic_energy() + world.view.potential_energy()
    planes = [plane for _, plane in world.query(Plane)]
    normal = np.array([p.normal for p in planes])
    offset = np.array([p.offset for p in planes])
    highest, deepest_wall = -np.inf, 0.0
    for _ in range(round(10.0 / DT)):
        world.step(DT)
        highest = max(highest, world.view.kinetic_energy() + world.view.potential_energy())
        # Planes are solved last in a sweep and the box's planes are orthogonal: at the end of
        # every step no sphere overlaps a wall beyond rounding (let alone crosses it).
        deepest_wall = max(deepest_wall, -np.min(world.positions @ normal.T - offset - R))
    assert highest <= start
    assert deepest_wall <= 1e-12
    # At rest within the solver's resolution: an rms speed below a tenth of g dt (the speed a
    # resting sphere gains and loses each step), i.e. KE < 1000 m (0.1 g dt)^2 / 2 = 1.3e-3 J.
    assert world.view.kinetic_energy() <= 1000 * 0.5 * (0.1 * G * DT) ** 2
    # One sweep leaves the lower layers slightly compressed (Gauss-Seidel has not converged
    # through ten layers): penetrations stay a few percent of the radius.
    solver = world.schedule.stage(Stage.CONSTRAIN)[0]
    assert solver.last.max_penetration <= 0.05 * R
    assert solver.last.pair_contacts > 2 * 1000
