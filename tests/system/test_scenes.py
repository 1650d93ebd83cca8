"""System-level tests of the built-in scenes, through the public testing API
(:mod:`motes.replay.testing`)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from motes.replay import testing
from motes.scene.builtin import list_scenes, scene_path

SCENES = [name for name, _ in list_scenes()]
REQUIRED = {"projectile", "hanging-spring", "bridge", "cloth", "buoys", "bungee", "orbits"}


def test_the_promised_scenes_are_built_in():
    assert set(SCENES) >= REQUIRED


@pytest.mark.parametrize("name", SCENES)
def test_golden_recording_is_reproduced_bit_for_bit(name, golden_dir):
    path = golden_dir / f"{name}.rrd"
    assert path.is_file(), f"no golden recording for {name}: run python replays/golden.py {name}"
    assert path.stat().st_size < 400_000
    result = testing.assert_reproduces(path)
    assert result.frames_compared >= 10
    recording = testing.load_recording(path)
    assert recording.settings["scene"] == name
    # A golden recording is of the scene as shipped now (else regenerate it).
    assert recording.scene_text == scene_path(name).read_text(encoding="utf-8")


@pytest.mark.parametrize("name", SCENES)
def test_restart_from_a_recorded_frame_equals_the_unbroken_run(name, golden_dir):
    path = golden_dir / f"{name}.rrd"
    recording = testing.load_recording(path)
    keyframes = recording.frames[recording.keyframes]
    assert len(keyframes) >= 3
    middle = int(keyframes[len(keyframes) // 2])
    result = testing.assert_reproduces(path, from_frame=middle + 1)  # the keyframe before
    assert result.first_frame == middle and result.last_frame == recording.frames[-1]


def spring_lengths(run: testing.Trace, pairs: list[tuple[str, str]]) -> np.ndarray:
    a = run.rows([p[0] for p in pairs])
    b = run.rows([p[1] for p in pairs])
    return np.linalg.norm(run.positions[:, a] - run.positions[:, b], axis=2)


def test_cloth_stays_attached_at_its_pins():
    run = testing.trace_scene("cloth", every=10)
    pins = run.rows(["c-0-0", "c-0-11"])
    assert np.array_equal(
        run.positions[:, pins], np.repeat(run.positions[:1, pins], len(run.frames), 0)
    )
    # The springs at the pins hold: stretched by gravity but never more than 30 %.
    lengths = spring_lengths(run, [("c-0-0", "c-0-1"), ("c-0-0", "c-1-0"), ("c-0-11", "c-1-11")])
    assert lengths.max() < 0.13 and lengths[-1].min() > 0.1  # k = 4000 N/m
    # Detached, it would fall ~20 m in the 2 s; attached, it swings within its own size.
    testing.assert_within_region(run, lower=(-0.3, -1.3, -1.5), upper=(1.4, 1.3, 0.05))


def test_bridge_sags_but_holds():
    run = testing.trace_scene("bridge")
    middle = run.rows(["plank-4", "plank-5"])
    sag = -run.positions[-1, middle, 2]
    assert np.all(sag > 0.2) and np.all(sag < 2.0)
    names = ["post-left"] + [f"plank-{i}" for i in range(1, 9)] + ["post-right"]
    lengths = spring_lengths(run, list(itertools.pairwise(names)))
    assert lengths.max() < 1.5 * 0.95
    # Damped: the bridge comes to rest, and the total energy never rises.
    assert np.abs(run.velocities[-1]).max() < 0.05
    assert np.all(np.diff(run.total) <= 1e-9 * np.abs(run.total).max())


def test_buoys_float_at_their_archimedes_depth():
    run = testing.trace_scene("buoys")
    volume, half, rho = 0.004, 0.1, 1000.0
    for name, mass in (("light", 1.0), ("medium", 2.0), ("heavy", 3.0)):
        depth = half - 2 * half * mass / (rho * volume)
        assert run.positions[-1, run.rows([name])[0], 2] == pytest.approx(depth, abs=1e-4)


def test_orbits_keep_energy_and_angular_momentum():
    run = testing.trace_scene("orbits", every=50)
    testing.assert_energy_within(run, relative=1e-4)
    angular = np.abs(np.cross(run.positions, run.velocities)).max() * run.mass.max()
    testing.assert_angular_momentum_conserved(run, tolerance=1e-12 * angular * 1e3)
    testing.assert_momentum_conserved(run, tolerance=1e-10)
    inner = run.rows(["inner"])[0]
    radius = np.linalg.norm(run.positions[:, inner] - run.positions[:, 0], axis=1)
    assert np.abs(radius / 10.0 - 1.0).max() < 0.01  # the circular orbit stays circular


def test_projectile_shots_follow_the_parabola_and_drag_shortens_the_flight():
    run = testing.trace_scene("projectile")
    t = run.time[-1]
    shot = run.rows(["shot-45"])[0]
    v0 = np.array([14.142135623730951, 0.0, 14.142135623730951])
    exact = np.array([0.0, 1.0, 0.0]) + v0 * t + 0.5 * np.array([0, 0, -9.807]) * t * t
    assert np.abs(run.positions[-1, shot] - exact).max() < 1e-9
    dragged = run.rows(["shot-45-drag"])[0]
    assert run.positions[-1, dragged, 0] < 0.8 * run.positions[-1, shot, 0]


def test_bungee_jumper_is_caught_above_the_river():
    run = testing.trace_scene("bungee")
    jumper = run.rows(["jumper"])[0]
    lowest = run.positions[:, jumper, 2].min()
    # Free fall of 20 m, then the cord (k = 300 N/m) stops 80 kg within about 9 m more.
    assert 15.0 < lowest < 50.0 - 20.0
    testing.assert_within_region(run, lower=(-20, -20, 0.0), upper=(20, 20, 55), names=["jumper"])


def test_hanging_spring_energy_stays_bounded():
    run = testing.trace_scene("hanging-spring")
    testing.assert_energy_within(run, relative=0.02)


def test_testing_api_failures_name_the_frame():
    run = testing.trace_scene("projectile", frames=50)
    with pytest.raises(AssertionError, match="left the region at frame"):
        testing.assert_within_region(run, lower=(-1, -1, -1), upper=(5, 5, 5))
    with pytest.raises(AssertionError, match="momentum changed by"):
        testing.assert_momentum_conserved(run, tolerance=1e-3)  # gravity is external


def test_the_cloth_scene_file_is_what_its_generator_writes():
    from motes.scene.cloth import SCENE_FILE, scene_text

    assert scene_text() == SCENE_FILE.read_text(encoding="utf-8")
