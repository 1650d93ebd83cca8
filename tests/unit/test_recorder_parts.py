"""The recorder's parts: the kernels against numpy and the force models, the ring's bound, the
strain scale and the camera."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from motes.components import Mass, Position
from motes.ecs import World
from motes.scene.build import build_world
from motes.scene.builtin import scene_path
from motes.scene.schema import load_scene
from motes.systems.record.blueprint import FIELD_OF_VIEW, MARGIN, eye
from motes.systems.record.figure import Figure
from motes.systems.record.kernels import draw_particles, draw_segments
from motes.systems.record.layers import strain_scale, strains
from motes.systems.record.snapshot import Ring


def scene_world(name: str, steps: int = 0) -> World:
    world, _ = build_world(load_scene(scene_path(name)))
    world.run(steps, 0.001)
    return world


def drawn_segments(world: World, per_full: float = 20.0):
    springs = Figure.of(world.view).springs
    position = world.view.columns.state.position
    pairs = np.empty((springs.count, 2, 3), np.float32)
    colours = np.empty(springs.count, np.uint32)
    energy = draw_segments(position, springs.arrays(), per_full, pairs, colours)
    return springs, position, pairs, colours, energy


def test_the_segment_kernel_matches_numpy_and_the_spring_model():
    world = scene_world("cloth", steps=200)
    springs, position, pairs, colours, energy = drawn_segments(world)
    assert np.array_equal(pairs[:, 0], position[springs.start].astype(np.float32))
    assert np.array_equal(pairs[:, 1], position[springs.end].astype(np.float32))
    # The same sum in the same order as the force model's: the same bits.
    (model,) = [m for m in world.view.force_models() if m.name == "springs"]
    assert energy == model.potential_energy(position)
    t = np.clip(strains(springs, position) * 20.0, -1.0, 1.0)
    grey = 200.0 - 200.0 * np.abs(t)
    red = np.where(t > 0, np.minimum(grey + 255.0 * t, 255.0), grey).astype(np.uint32)
    blue = np.where(t <= 0, np.minimum(grey - 255.0 * t, 255.0), grey).astype(np.uint32)
    expected = np.stack([red, grey.astype(np.uint32), blue], axis=1).astype(np.int64)
    drawn = np.stack([(colours >> 24) & 255, (colours >> 16) & 255, (colours >> 8) & 255], 1)
    assert np.all(colours & 255 == 255)
    # The kernel multiplies by 1 / l where numpy divides by l: a strain one ulp apart can fall
    # on the other side of a whole channel value, so a channel may be one unit off, no more.
    assert np.abs(drawn.astype(np.int64) - expected).max() <= 1


def test_the_particle_kernel_gives_the_points_and_the_energies():
    world = scene_world("cloth", steps=200)
    columns = world.view.columns
    order = world.view.live_rows()
    points = np.empty((order.shape[0], 3), np.float32)
    bounds = np.array([[np.inf] * 3, [-np.inf] * 3])
    kinetic, gravity = draw_particles(
        columns.state.position, columns.state.velocity, columns.mass, order, world.gravity,
        points, bounds,
    )  # fmt: skip
    assert np.array_equal(points, world.positions.astype(np.float32))
    assert kinetic == pytest.approx(world.view.kinetic_energy(), rel=1e-12)
    (model,) = [m for m in world.view.force_models() if m.name == "uniform-gravity"]
    assert gravity == pytest.approx(model.potential_energy(columns.state.position), rel=1e-12)
    assert np.array_equal(bounds, [world.positions.min(0), world.positions.max(0)])


def test_the_ring_makes_the_simulation_wait_for_a_free_slot():
    world = World()
    world.spawn(Position(0.0, 0.0, 0.0), Mass(1.0))
    ring = Ring(3)
    held = [ring.take(world.view) for _ in range(3)]
    got: list[object] = []
    waiting = threading.Thread(target=lambda: got.append(ring.take(world.view)))
    waiting.start()
    waiting.join(timeout=0.3)
    assert waiting.is_alive() and not got  # all three in use: it waits
    ring.give_back(held[0])
    waiting.join(timeout=10)
    assert got == [held[0]]


def test_the_strain_scale_comes_from_the_world_s_own_strains():
    # The bridge starts loaded at 5.3 % strain: twice that (10.5 %), rounded up to a 1-2-5 step
    # (the bridge settles at 9-10 %, which a scale of 10 % drew in full red).
    bridge = scene_world("bridge")
    assert strain_scale(bridge.view, Figure.of(bridge.view)) == pytest.approx(0.2)
    # The cloth starts at rest length: twice the strain its pinned springs take holding its
    # weight (4.4 %), rounded up.
    cloth = scene_world("cloth")
    assert strain_scale(cloth.view, Figure.of(cloth.view)) == pytest.approx(0.1)
    plain = World()
    plain.spawn(Position(0.0, 0.0, 0.0), Mass(1.0))
    assert strain_scale(plain.view, Figure.of(plain.view)) == 0.05  # nothing to scale by


def test_the_eye_frames_the_bounds():
    """Every corner of the bounds inside the field of view, and one just at its edge with the
    margin: the eye no farther than it needs to be."""
    bounds = np.array([[-1.0, 0.0, -2.0], [3.0, 2.0, 0.0]])
    controls = eye(bounds)
    position = np.array(controls.position.as_arrow_array().to_pylist()[0])
    target = np.array(controls.look_target.as_arrow_array().to_pylist()[0])
    assert np.allclose(target, [1.0, 1.0, -1.0])
    assert position[1] < target[1] and position[2] > target[2]  # in front, above
    forward = (target - position) / np.linalg.norm(target - position)
    corners = np.array(
        [[x, y, z] for x in bounds[:, 0] for y in bounds[:, 1] for z in bounds[:, 2]]
    )
    rays = (corners - position) / np.linalg.norm(corners - position, axis=1)[:, None]
    angles = np.degrees(np.arccos(np.clip(rays @ forward, -1.0, 1.0)))
    half = np.degrees(FIELD_OF_VIEW) / 2
    assert angles.max() < half * np.sqrt(2)  # within the view's corners...
    assert angles.max() > half / MARGIN / 1.2  # ...and not from needlessly far
