"""The testing API's traces follow particles by entity id in worlds that change."""

from __future__ import annotations

import numpy as np
import pytest

from motes.replay import testing
from motes.scene.build import build_world
from motes.scene.builtin import resolve
from motes.scene.schema import load_scene


def fountain_world():
    scene = load_scene(resolve("fountain"))
    world, _ = build_world(scene)
    return world, scene.settings.dt


def test_a_fountain_trace_follows_each_spark_by_id():
    world, dt = fountain_world()
    run = testing.trace(world, 150, dt, every=5)
    assert np.all(np.diff(run.ids) > 0)
    assert run.positions.shape == (len(run.frames), run.ids.shape[0], 3)
    # Ids are never reused: a spark is live over one unbroken run of frames.
    for column in range(run.ids.shape[0]):
        frames = np.flatnonzero(run.alive[:, column])
        assert frames.size and np.all(np.diff(frames) == 1)
    assert np.isnan(run.positions[~run.alive]).all()
    assert np.isfinite(run.positions[run.alive]).all()
    # The sparks of the first frames have expired by the last (2 s lifetimes, 2.5 s traced).
    assert not run.alive[-1, run.alive[1]].any()

    # Column j is the same particle in every frame: replay the world and compare by id.
    again, _ = fountain_world()
    for i in range(1, len(run.frames)):
        for _ in range(5):
            again.step(dt)
        ids = again.entity_ids
        columns = run.index(ids)
        assert np.array_equal(run.alive[i], np.isin(run.ids, ids))
        assert np.array_equal(run.positions[i, columns], again.positions)
        assert np.array_equal(run.velocities[i, columns], again.velocities)


def test_checks_over_a_changing_world_skip_the_particles_not_live():
    world, dt = fountain_world()
    run = testing.trace(world, 60, dt)
    testing.assert_within_region(run, lower=(-20, -20, -20), upper=(20, 20, 20))
    with pytest.raises(AssertionError, match="left the region"):
        testing.assert_within_region(run, lower=(-20, -20, 0.01), upper=(20, 20, 20))


def test_index_names_an_id_in_no_traced_frame():
    world, dt = fountain_world()
    run = testing.trace(world, 3, dt)
    with pytest.raises(KeyError, match=f"entity {int(run.ids[-1]) + 1000} "):
        run.index([int(run.ids[0]), int(run.ids[-1]) + 1000])


def test_a_trace_of_a_changing_recording_equals_its_exact_states(golden_dir):
    recording = testing.load_recording(golden_dir / "fountain.rrd")
    run = testing.trace_recording(recording)
    assert recording.dynamic is not None
    for i, state in enumerate(recording.dynamic):
        columns = run.index(state.ids)
        assert np.array_equal(run.positions[i, columns], state.position)
        assert np.array_equal(run.velocities[i, columns], state.velocity)
        assert run.alive[i].sum() == state.ids.shape[0]
    assert np.array_equal(run.frames, recording.frames[recording.keyframes])


def test_a_static_world_traces_every_particle_in_every_frame():
    run = testing.trace_scene("bridge", frames=20)
    assert run.alive.all()
    world, _ = build_world(load_scene(resolve("bridge")))
    assert np.array_equal(run.ids, world.entity_ids)
    assert run.names[:2] == [world.view.name(int(e)) for e in world.entity_ids[:2]]
