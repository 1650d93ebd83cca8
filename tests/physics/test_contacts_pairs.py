"""Contacts between spheres: textbook impacts, Newton's cradles, static colliders, edge cases."""

from __future__ import annotations

import numpy as np
import pytest

from motes.components import ContactSettings
from motes.ecs import World

DT = 1 / 600
R = 0.1


def spheres(x, v=None, mass=1.0, radius=R, gravity=(0.0, 0.0, 0.0), **contacts) -> World:
    world = World(gravity=gravity, contacts=ContactSettings(**contacts))
    x = np.asarray(x, dtype=np.float64)
    world.spawn_particles(x, v, mass, radii=radius)
    return world


@pytest.mark.parametrize(("m1", "m2", "u1", "u2"), [(1.0, 3.0, 2.0, -1.0), (2.5, 0.4, 0.7, 0.0)])
def test_head_on_unequal_masses_textbook_velocities(m1, m2, u1, u2):
    e = 0.5
    world = spheres(
        [[-0.2, 0.0, 0.0], [0.2, 0.0, 0.0]], [[u1, 0, 0], [u2, 0, 0]], [m1, m2], restitution=e
    )
    world.run(200, DT)
    v = world.velocities
    p = m1 * u1 + m2 * u2
    v1 = (p - m2 * e * (u1 - u2)) / (m1 + m2)
    v2 = (p + m1 * e * (u1 - u2)) / (m1 + m2)
    # Both passes are mass-weighted along the normal (w_a / (w_a + w_b), not / (w_a + w_b)), so
    # momentum changes by rounding only, and the velocity pass sets the relative normal velocity
    # to e times the approach speed.
    assert v[0, 0] == pytest.approx(v1, abs=1e-12)
    assert v[1, 0] == pytest.approx(v2, abs=1e-12)
    assert abs(m1 * v[0, 0] + m2 * v[1, 0] - p) <= 1e-12
    assert np.all(v[:, 1:] == 0.0)


def cradle(gap: float, iterations: int = 1) -> World:
    n = 5
    x = [[k * (2 * R + gap), 0.0, 0.0] for k in range(n)]
    v = np.zeros((n, 3))
    v[0, 0] = 1.0
    return spheres(x, v, restitution=1.0, iterations=iterations)


def test_spaced_newtons_cradle_transfers_exactly():
    # Gaps of 1 cm: one impact at a time, each an equal-mass elastic exchange.
    world = cradle(0.01)
    world.run(600, DT)
    assert world.velocities[-1, 0] == pytest.approx(1.0, abs=1e-12)
    assert np.max(np.abs(world.velocities[:-1])) <= 1e-12


def test_touching_newtons_cradle_is_a_simultaneous_impact():
    # Documented (docs/physics.md): touching balls are solved together, not pairwise as in
    # Cyclone. One sweep: the first pair rebounds with e = 1, the rest get targets of 0 (they
    # were not approaching at the start of the step); the momentum spreads down the row as
    # dyadic fractions, exactly representable: -1/8, 33/256, 9/32, 183/512, 183/512.
    world = cradle(0.0)
    world.run(600, DT)
    v = world.velocities[:, 0]
    assert v == pytest.approx([-1 / 8, 33 / 256, 9 / 32, 183 / 512, 183 / 512], abs=1e-12)
    assert abs(v.sum() - 1.0) <= 1e-12  # momentum
    assert 0.5 * np.sum(v**2) <= 0.5  # no energy gained
    # More sweeps converge to the row moving as one body hit elastically by the first ball.
    world = cradle(0.0, iterations=64)
    world.run(600, DT)
    assert world.velocities[:, 0] == pytest.approx([-0.6, 0.4, 0.4, 0.4, 0.4], abs=1e-3)


def test_immovable_particle_is_a_static_collider():
    # Infinite mass: it takes none of the correction and keeps its bits.
    world = spheres(
        [[0.0, 0.0, 0.0], [0.0, 0.0, 0.25]], [[0, 0, 0], [0, 0, -1.0]], [np.inf, 1.0],
        restitution=0.5,
    )  # fmt: skip
    world.run(100, DT)
    assert np.all(world.positions[0] == 0.0) and np.all(world.velocities[0] == 0.0)
    assert world.velocities[1, 2] == pytest.approx(0.5, abs=1e-12)


def test_coincident_particles_separate_without_nan():
    # Zero distance and zero slip: the normal falls back to the start-of-step separation, or
    # +z; friction skips a zero slip rather than dividing by it.
    world = spheres(np.zeros((2, 3)), restitution=0.5, friction=0.5)
    world.step(DT)
    x = world.positions
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(world.velocities))
    assert abs(x[0, 2] - x[1, 2]) == pytest.approx(2 * R)


def test_untouched_particles_keep_their_bits_and_points_do_not_collide():
    # Two overlapping spheres and a sphere far away, no gravity: nothing writes the far one.
    rng = np.random.default_rng(3)
    x = rng.normal(size=(3, 3)) * 10
    x[1] = x[0] + [0.0, 0.0, 0.15]
    v = rng.normal(size=(3, 3))
    world = spheres(x, v)
    free = World(gravity=(0.0, 0.0, 0.0))
    free.spawn_particles(x, v, 1.0)
    world.step(DT)
    free.step(DT)
    assert np.array_equal(world.positions[2], free.positions[2])
    assert np.array_equal(world.velocities[2], free.velocities[2])
    assert not np.array_equal(world.positions[0], free.positions[0])
    points = spheres(np.zeros((2, 3)), radius=0.0)
    points.step(DT)
    assert np.all(points.positions == 0.0)


def test_radius_edit_takes_effect_at_the_next_step():
    # Parameters are live table entries: shrinking a radius to 0 makes the sphere a point.
    world = spheres([[0.0, 0.0, 0.0], [0.0, 0.0, 0.15]])
    ids = world.entity_ids
    from motes.components import Radius

    world.component(int(ids[0]), Radius).metres = 0.0
    world.component(int(ids[1]), Radius).metres = 0.0
    world.step(DT)
    assert world.positions[1, 2] == 0.15
