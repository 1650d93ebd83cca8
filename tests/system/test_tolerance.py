"""``[world] tolerance`` and ``motes run --tolerance``: dopri5's per-step tolerance from a scene.

The tolerance must reach the integrator and stay there through model rebuilds (a world makes a
new integrator instance at each), be recorded so that a replay reproduces the run, and be
refused with one line where it means nothing (any integrator but dopri5) or is not > 0.
"""

from __future__ import annotations

import textwrap
from pathlib import Path

import numpy as np
import pytest

from motes.cli.main import main
from motes.components import Mass, Position
from motes.ecs.errors import SceneError
from motes.replay.reader import read_recording
from motes.scene.build import build_world
from motes.scene.schema import parse_scene

SCENE = textwrap.dedent(
    """\
    [world]
    dt = 0.05
    frames = 20
    integrator = "dopri5"
    gravity = [0.0, 0.0, 0.0]
    tolerance = 1e-9

    [[particles]]
    name = "bob"
    position = [1.0, 0.0, 0.0]
    mass = 1.0
    anchor = { point = [0.0, 0.0, 0.0], stiffness = 100.0, rest_length = 0.0 }
    """
)


def write(tmp_path: Path, text: str = SCENE) -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(text)
    return path


def test_the_tolerance_reaches_dopri5_and_survives_a_rebuild():
    world, _ = build_world(parse_scene(SCENE))
    assert world.view.active_integrator().tolerance == 1e-9
    world.spawn(Position(5.0, 0.0, 0.0), Mass(1.0))  # a new particle: a new integrator instance
    world.step(0.05)
    assert world.view.active_integrator().tolerance == 1e-9


def test_without_a_tolerance_dopri5_keeps_its_default():
    world, _ = build_world(parse_scene(SCENE.replace("tolerance = 1e-9\n", "")))
    assert world.view.active_integrator().tolerance == 1e-6


def test_a_tighter_tolerance_takes_more_substeps_and_changes_the_run():
    # omega = 10 rad/s and dt = 0.05 s: omega dt = 0.5, well inside one substep's stability, so
    # the substep count is set by the tolerance alone; 1e-9 needs several, 1e-3 one.
    results = {}
    for tolerance in (1e-3, 1e-9):
        world, _ = build_world(parse_scene(SCENE.replace("1e-9", str(tolerance))))
        world.run(20, 0.05)
        results[tolerance] = (world.view.active_integrator().mean_substeps, world.positions.copy())
    assert results[1e-3][0] == 1.0 and results[1e-9][0] > 2.0
    assert not np.array_equal(results[1e-3][1], results[1e-9][1])


@pytest.mark.parametrize(
    ("find", "replace", "message"),
    [
        ('integrator = "dopri5"', 'integrator = "rk4"', "tolerance: valid only with dopri5"),
        ("tolerance = 1e-9", "tolerance = 0.0", "tolerance: must be > 0 or inf, got 0.0"),
        ("tolerance = 1e-9", 'tolerance = "tight"', "tolerance: must be a number"),
    ],
)
def test_bad_tolerances_are_one_line_naming_the_field(find, replace, message):
    with pytest.raises(SceneError) as error:
        parse_scene(SCENE.replace(find, replace), "level.toml")
    text = str(error.value)
    assert text.startswith("level.toml: [world]: ") and message in text and "\n" not in text


def test_run_tolerance_overrides_is_recorded_and_replays(tmp_path, capsys):
    scene, out = write(tmp_path), tmp_path / "loose.rrd"
    assert main(["run", str(scene), "--out", str(out), "--tolerance", "1e-3"]) == 0
    recording = read_recording(out)
    assert recording.settings["tolerance"] == 1e-3
    default = tmp_path / "tight.rrd"
    assert main(["run", str(scene), "--out", str(default)]) == 0
    assert not np.array_equal(read_recording(default).position, recording.position)
    capsys.readouterr()
    assert main(["replay", str(out)]) == 0  # only with the recorded 1e-3 are the frames the same
    assert "identical" in capsys.readouterr().out


def test_run_tolerance_with_another_integrator_is_refused_before_running(tmp_path, capsys):
    scene = write(tmp_path, SCENE.replace("tolerance = 1e-9\n", ""))
    out = tmp_path / "never.rrd"
    args = ["run", str(scene), "--integrator", "rk4", "--tolerance", "1e-6", "--out", str(out)]
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "command line: tolerance: valid only with dopri5" in err
    assert not out.exists()


def test_explain_reports_dopri5s_mean_substeps(tmp_path, capsys):
    scene = write(tmp_path)
    assert main(["run", str(scene), "--explain", "--no-record"]) == 0
    out = capsys.readouterr().out
    line = next(x for x in out.splitlines() if "substeps a step on average" in x)
    # The same 201 steps counted directly: --explain profiles 200 frames after a first step.
    world, _ = build_world(parse_scene(SCENE))
    world.run(201, 0.05)
    assert f"dopri5: {world.view.active_integrator().mean_substeps:.3g} substeps" in line
    assert "tolerance 1e-09" in line
