"""``motes tune``: the cheapest integrator and dt within a tolerance, verified independently.

The tests do not assert which integrator wins: they re-run each scene with the printed
``[world]`` settings and measure its error against a reference of their own (pefrl, another
method, at a quarter of the tuner's reference dt), which must be within the tolerance. The
scenes are chosen so that the winners differ (a stiff spring, a throw, a spring pair, orbits, a
damped float), and that they differ is checked.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import textwrap
import tomllib
from pathlib import Path

import numpy as np
import pytest

from motes.cli.main import main
from motes.scene import builtin
from motes.scene.build import build_world
from motes.scene.schema import Scene, load_scene
from motes.study.tune import reference_level, substep_counts

STIFF = textwrap.dedent(
    """\
    # a bob resting on a very stiff anchored spring: omega = 1000 rad/s
    [world]
    dt = 0.005
    frames = 200
    gravity = [0.0, 0.0, -9.807]
    record_every = 2

    [[particles]]
    name = "bob"
    position = [0.0, 0.0, -1.0]
    mass = 1.0
    anchor = { point = [0.0, 0.0, 0.0], stiffness = 1e6, rest_length = 1.0 }
    """
)
THROW = textwrap.dedent(
    """\
    # two shots under gravity alone
    [world]
    dt = 0.01
    frames = 100
    gravity = [0.0, 0.0, -9.807]
    record_every = 2

    [[particles]]
    name = "a"
    position = [0.0, 0.0, 0.0]
    velocity = [5.0, 0.0, 5.0]
    mass = 1.0

    [[particles]]
    name = "b"
    position = [0.0, 1.0, 0.0]
    velocity = [3.0, 0.0, 8.0]
    mass = 2.0
    """
)
CASES = {  # scene: (tolerance m, horizon s)
    "stiff": (1e-3, 0.2),
    "throw": (1e-6, 0.5),
    "hanging-spring": (1e-7, 0.5),
    "orbits": (1e-9, 0.5),
    "buoys": (0.15, 0.5),
}
SEARCH = ["--max-substeps", "64", "--workers", "1"]  # n up to 64 keeps each search to seconds


@pytest.fixture(scope="module")
def scenes(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("tune")
    paths = {}
    for name, text in (("stiff", STIFF), ("throw", THROW)):
        paths[name] = folder / f"{name}.toml"
        paths[name].write_text(text)
    for name in ("hanging-spring", "orbits", "buoys"):
        paths[name] = builtin.resolve(name)
    return paths


def tune_json(path: Path, tolerance: float, horizon: float, capsys, *extra: str):
    """Run ``motes tune --json``: (exit status, the object, stderr)."""
    args = ["tune", str(path), "--tolerance", str(tolerance), "--horizon", str(horizon)]
    status = main([*args, *SEARCH, "--json", *extra])
    captured = capsys.readouterr()
    return status, json.loads(captured.out), captured.err


@pytest.fixture(scope="module")
def answers(scenes) -> dict[str, dict]:
    """Every case's ``motes tune --json`` object (tuned once for the module)."""
    results = {}
    for name, (tolerance, horizon) in CASES.items():
        args = ["tune", str(scenes[name]), "--tolerance", str(tolerance)]
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            status = main([*args, "--horizon", str(horizon), *SEARCH, "--json"])
        assert status == 0, out.getvalue()
        results[name] = json.loads(out.getvalue())
    return results


def positions(scene: Scene, dt: float, every: int, frames: int) -> np.ndarray:
    """This file's own loop: ``frames`` frames of ``every`` steps of ``dt``, positions at each."""
    world, _ = build_world(scene.with_settings(dt=dt))
    out = []
    for _ in range(frames):
        world.run(every, dt)
        out.append(world.positions.copy())
    return np.array(out)


def independent_error(path: Path, answer: dict, horizon: float) -> float:
    """The error of the scene run with the printed [world] settings, against pefrl at a quarter
    of the tuner's reference dt (a different method, four times finer)."""
    scene = load_scene(path)
    keys = answer["world"]
    pasted = scene.with_settings(**keys)
    interval = keys["dt"] * keys["record_every"]
    frames = math.floor(horizon / interval + 1e-9)
    run = positions(pasted, keys["dt"], keys["record_every"], frames)
    fine = answer["reference"]["dt"] / 4
    reference = positions(scene.with_settings(integrator="pefrl"), fine, round(interval / fine),
                          frames)  # fmt: skip
    return float(np.max(np.linalg.norm(run - reference, axis=2)))


pytestmark = pytest.mark.slow  # five tunings of a few seconds each, shared by the module


@pytest.mark.parametrize("name", list(CASES))
def test_the_choice_is_within_the_tolerance_against_an_independent_reference(scenes, answers, name):
    tolerance, horizon = CASES[name]
    answer = answers[name]
    error = independent_error(scenes[name], answer, horizon)
    assert error <= tolerance, (answer["integrator"], error)
    # The printed error is honest too: both references are within tolerance / 100 of the truth.
    assert abs(error - answer["error"]) <= tolerance / 50
    assert answer["reference"]["converged"] is True
    assert answer["reference"]["change"] < tolerance / 100


def test_the_winners_differ_across_the_scenes(answers):
    winners = {name: a["integrator"] for name, a in answers.items()}
    assert len(set(winners.values())) >= 4, winners


def test_the_json_object_has_the_pinned_keys(answers):
    answer = answers["orbits"]
    assert {
        "integrator", "dt", "record_every", "tolerance", "error", "evaluations_per_second",
        "seconds_per_second", "world", "others", "reference",
    } <= set(answer)  # fmt: skip
    assert answer["world"]["integrator"] == answer["integrator"]
    assert answer["world"]["dt"] == answer["dt"] and answer["world"]["record_every"] > 0
    # the recorded frame rate is the scene's: 0.002 s * 25 = 0.05 s a frame
    assert answer["dt"] * answer["record_every"] == pytest.approx(0.05, rel=1e-12)
    assert (answer["tolerance"] is None) == (answer["integrator"] != "dopri5")
    others = {o["integrator"] for o in answer["others"]}
    assert others | {answer["integrator"]} == {
        "explicit-euler", "semi-implicit-euler", "velocity-verlet", "rk4", "implicit-euler",
        "forest-ruth", "pefrl", "dopri5",
    }  # fmt: skip


def test_the_choice_is_the_cheapest_that_meets_the_tolerance(answers):
    # Cheapest: fewest force evaluations per simulated second. No other integrator's best that
    # meets the tolerance may be cheaper.
    for answer in answers.values():
        for other in answer["others"]:
            if other["meets_tolerance"]:
                assert other["evaluations_per_second"] >= answer["evaluations_per_second"]


def test_the_text_answer_has_world_lines_to_paste(scenes, capsys):
    path = scenes["throw"]
    args = ["tune", str(path), "--tolerance", "1e-6", "--horizon", "0.5", *SEARCH]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "the best of every other integrator:" in out and "reference: RK4 at dt" in out
    pasted = out.split("paste into [world]:\n", 1)[1]
    keys = tomllib.loads(pasted)
    assert set(keys) == {"dt", "integrator", "record_every", "frames"}
    assert keys["dt"] * keys["record_every"] == pytest.approx(0.02, rel=1e-12)
    assert keys["frames"] * keys["dt"] == pytest.approx(1.0, rel=1e-12)  # the same run length


def test_an_energy_bound_is_kept(scenes, capsys):
    path = scenes["hanging-spring"]
    _, free, _ = tune_json(path, 1e-3, 0.5, capsys)
    bound = abs(free["energy_drift"]) / 2
    status, bounded, _ = tune_json(path, 1e-3, 0.5, capsys, "--energy", str(bound))
    assert status == 0
    assert abs(bounded["energy_drift"]) <= bound
    assert bounded["evaluations_per_second"] >= free["evaluations_per_second"]


def test_nothing_within_the_tolerance_exits_1_saying_what_came_closest(scenes, capsys):
    status, answer, err = tune_json(scenes["stiff"], 1e-12, 0.2, capsys, "--max-substeps", "2")
    assert status == 1 and answer["integrator"] is None
    assert "nothing in the search meets the tolerance of 1e-12 m: the closest is" in err
    assert err.count("\n") == 1


def test_a_reference_that_cannot_converge_exits_1_saying_so(scenes, capsys):
    # Verlet throws exactly (error ~1e-14 m), but judging 1e-13 m needs a reference that halving
    # its dt moves by less than 1e-15 m, below RK4's own rounding.
    status, answer, err = tune_json(scenes["throw"], 1e-13, 0.5, capsys)
    assert status == 1
    assert "the reference did not converge" in err and answer["failure"] in err


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--tolerance", "0"], "--tolerance: must be > 0 m"),
        (["--tolerance", "1e-3", "--energy", "-1"], "--energy: must be > 0"),
        (["--tolerance", "1e-3", "--max-substeps", "0"], "--max-substeps: must be >= 1"),
        (["--tolerance", "1e-3", "--horizon", "9"], "--horizon: 9 s is beyond the scene's run"),
        (["--tolerance", "1e-3", "--workers", "0"], "--workers: must be >= 1"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(scenes, capsys, args, message):
    assert main(["tune", str(scenes["stiff"]), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_candidates_divide_the_frame_and_references_are_sixteen_times_finer():
    assert substep_counts(1024)[:12] == [1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64]
    assert substep_counts(1024)[-3:] == [512, 768, 1024] and substep_counts(5) == [1, 2, 3, 4]
    assert [reference_level(n) for n in (1, 2, 3, 4, 6)] == [16, 32, 64, 64, 128]
