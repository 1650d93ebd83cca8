"""The pygame example runs headless (SDL's dummy video driver): the game loop, aiming, drawing."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pygame")


def load_example(repository):
    spec = importlib.util.spec_from_file_location("fountain", repository / "examples/fountain.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_fountain_example_runs_headless_for_hundreds_of_frames(repository):
    env = {**os.environ, "SDL_VIDEODRIVER": "dummy", "SDL_AUDIODRIVER": "dummy"}
    done = subprocess.run(
        [sys.executable, str(repository / "examples/fountain.py"), "--frames", "300", "--fixed"],
        env=env, capture_output=True, text=True, timeout=300,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    last = done.stdout.strip().splitlines()[-1]
    assert last.startswith("300 frames, ") and "sparks at the end" in last
    sparks = int(last.split(", ")[1].split()[0])
    assert abs(sparks - 600 * 2.0) <= 20  # rate x lifetime, the steady state after 5 s


def test_aiming_turns_the_jet_and_drawing_lights_its_pixels(repository, monkeypatch):
    monkeypatch.setenv("SDL_VIDEODRIVER", "dummy")
    example = load_example(repository)
    world, emitter = example.make_world(600.0)
    mouse = (example.SIZE[0], example.GROUND - 100)  # to the right, low
    example.aim(world, emitter, mouse)
    world.step(example.DT)  # the first sparks leave along the aim, within the 0.15 rad cone
    aim = np.array([(mouse[0] - example.SIZE[0] / 2) / example.SCALE, 0.0, 100 / example.SCALE])
    v = world.velocities
    cosine = v @ (aim / np.linalg.norm(aim)) / np.linalg.norm(v, axis=1)
    assert v.shape[0] == 10 and cosine.min() >= np.cos(0.15) - 1e-12
    world.run(29, example.DT)
    pixels = np.zeros(example.SIZE, dtype=np.int64)
    example.draw(pixels, world.positions)
    assert np.count_nonzero(pixels) > 50


def test_the_sparks_bounce_on_the_ground_and_none_goes_through(repository):
    """The example composes churn (an emitter, lifetimes) with a contact plane: after 3 s, with
    sparks born and expiring every step, none is below z = 0 and some have come back up."""
    example = load_example(repository)
    world, _ = example.make_world(600.0)
    lowest, rebounds = np.inf, 0
    for _ in range(180):
        world.step(example.DT)
        z, vz = world.positions[:, 2], world.velocities[:, 2]
        lowest = min(lowest, float(z.min()))
        # Launched sparks leave at vz >= 10 cos(0.15) m/s; a rebound (e = 0.5) leaves slower.
        rebounds += int(np.count_nonzero((z < 0.05) & (vz > 0.5) & (vz < 8.0)))
    assert lowest >= -1e-12 and rebounds > 0
