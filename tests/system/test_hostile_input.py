"""Hostile scene files and arguments: one line, the documented status, nothing non-finite recorded.

Issue 14's cases 4-6, 8, 9, 12, 15, 16 and 18, each as the audit found it.
"""

from __future__ import annotations

import json
import os
import textwrap
import warnings
from pathlib import Path

import pytest

from motes.cli.main import main
from motes.ecs.registry import integrators
from motes.scene import builtin

ONE = textwrap.dedent(
    """\
    [world]
    dt = 0.01
    frames = 20
    gravity = [0.0, 0.0, -9.807]

    [[particles]]
    name = "p"
    position = POSITION
    mass = MASS
    """
)
PAIR = textwrap.dedent(
    """\
    [world]
    dt = 0.01
    frames = 20
    gravity = [0.0, 0.0, 0.0]

    [pairwise_gravity]
    G = 1.0
    softening = SOFTENING

    [[particles]]
    name = "a"
    position = [0.0, 0.0, 0.0]
    mass = 1.0
    gravitating = true

    [[particles]]
    name = "b"
    position = [1.0, 0.0, 0.0]
    mass = 1.0
    gravitating = true
    """
)
BUILT_IN = [name for name, _ in builtin.list_scenes()]


def one(position: str = "[0.0, 0.0, 0.0]", mass: str = "1.0", extra: str = "") -> str:
    return ONE.replace("POSITION", position).replace("MASS", mass) + extra


def motes(args: list[str], capsys) -> tuple[int, list[str], list[str]]:
    """``motes ARGS`` in process, numpy warnings recorded: status, stdout and stderr lines."""
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        status = main(args)
    captured = capsys.readouterr()
    runtime = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert not runtime, [str(w.message) for w in runtime]
    return status, captured.out.splitlines(), captured.err.splitlines()


def strict_json(text: str) -> dict:
    """Parse ``text`` as strict JSON: ``NaN`` and ``Infinity`` are errors."""

    def refuse(constant: str) -> None:
        raise ValueError(f"not strict JSON: {constant}")

    return json.loads(text, parse_constant=refuse)


def scene_file(tmp_path: Path, text: str, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def assert_bad_input(status: int, err: list[str], *expected: str) -> None:
    assert status == 2, err
    assert len(err) == 1, err
    assert err[0].startswith("error: ")
    for text in expected:
        assert text in err[0], err[0]


# --- 4: check --json -------------------------------------------------------------------------


@pytest.mark.parametrize("integrator", sorted(integrators()))
@pytest.mark.parametrize("scene", BUILT_IN)
def test_check_json_is_strict_json_with_the_verdict_of_the_exit_status(scene, integrator, capsys):
    status, out, err = motes(["check", scene, "--integrator", integrator, "--json"], capsys)
    # stdout is the one JSON line; stderr holds warnings only: rope-bridge's side cables start
    # stretched, which check warns about (and --json gives as start_violation_m).
    assert len(err) == (1 if scene == "rope-bridge" else 0) and len(out) == 1
    assert all(line.startswith("warning: ") for line in err)
    document = strict_json(out[0])
    assert status == (0 if document["stable"] else 1)
    text_status, text, _ = motes(["check", scene, "--integrator", integrator], capsys)
    assert text_status == status
    assert ("UNSTABLE" in text[0]) == (status == 1)


def test_check_json_writes_null_for_an_infinite_rate(tmp_path, capsys):
    """k / m = 1e300 / 1e-10 overflows: omega_max is inf, which strict JSON cannot hold."""
    extra = "anchor = { point = [0.0, 0.0, 1.0], stiffness = 1e300 }\n"
    scene = scene_file(tmp_path, one(mass="1e-10", extra=extra))
    status, out, _ = motes(["check", str(scene), "--json"], capsys)
    document = strict_json(out[0])
    assert status == 1 and document["stable"] is False
    assert document["omega_max"] is None and document["dt_max"] == 0.0


# --- 5, 6: huge integers, deep nesting -----------------------------------------------------------

HUGE = "1" + "0" * 400


@pytest.mark.parametrize(
    ("position", "mass", "field"),
    [
        ("[0.0, 0.0, 0.0]", HUGE, "mass: must be finite or inf, got an integer of about 401"),
        (f"[{HUGE}, 0.0, 0.0]", "1.0", "position: must be finite, got [1000"),
        ("[0.0, 0.0, 0.0]", "1" + "0" * 5000, "malformed TOML"),
    ],
)
@pytest.mark.parametrize("command", [["run"], ["check"], ["check", "--json"]])
def test_huge_integers_are_one_line(position, mass, field, command, tmp_path, capsys):
    scene = scene_file(tmp_path, one(position, mass))
    status, out, err = motes([command[0], str(scene), *command[1:]], capsys)
    assert_bad_input(status, err, field)
    assert out == [] and len(err[0]) < 400


@pytest.mark.parametrize("setting", [f"frames = {HUGE}", f"record_every = {HUGE}"])
def test_huge_frame_counts_are_one_line(setting, tmp_path, capsys):
    key = setting.split()[0]
    scene = scene_file(tmp_path, one().replace("frames = 20", setting))
    assert_bad_input(*motes(["run", str(scene)], capsys)[::2], f"{key}: must be <= ")


@pytest.mark.parametrize(
    "value", ["[" * 500 + "]" * 500, "{ a = " * 340 + "1" + " }" * 340, "[" * 200 + "]" * 200]
)
def test_deep_nesting_is_one_line(value, tmp_path, capsys):
    scene = scene_file(tmp_path, one(position=value))
    status, _, err = motes(["check", str(scene)], capsys)
    assert_bad_input(status, err, "scene.toml: ")
    assert len(err[0]) < 400


# --- 8, 9: blow-up diagnosis with k = 0, softening**3 ---------------------------------------------


def test_a_blow_up_beside_a_spring_of_zero_stiffness_is_diagnosed(tmp_path, capsys):
    fast = one(mass="1.0", position="[1e38, 0.0, 0.0]").replace("dt = 0.01", "dt = 1.0")
    fast += "velocity = [1e38, 0.0, 0.0]\nanchor = { point = [0.0, 0.0, 0.0], stiffness = 0.0 }\n"
    scene = scene_file(tmp_path, fast)
    status, _, err = motes(["run", str(scene), "--no-record"], capsys)
    assert status == 3 and len(err) == 1
    assert "blew up at frame 3: 'p'" in err[0] and "no spring or other oscillating" in err[0]


@pytest.mark.parametrize("softening", ["1e103", "1e155", "1e300"])
@pytest.mark.parametrize("command", [["run", "--no-record"], ["check"], ["check", "--json"]])
def test_a_huge_softening_is_no_traceback(softening, command, tmp_path, capsys):
    scene = scene_file(tmp_path, PAIR.replace("SOFTENING", softening))
    status, out, err = motes([command[0], str(scene), *command[1:]], capsys)
    assert status == 0, err
    if "--json" in command:
        assert strict_json(out[0])["stable"] is True


# --- 12: non-finite values recorded ---------------------------------------------------------------


@pytest.mark.parametrize(
    ("position", "extra", "field"),
    [
        ("[1e300, 0.0, 0.0]", "", "particles[0] (p): position: must be within"),
        ("[0.0, 0.0, 0.0]", "velocity = [0.0, -1e39, 0.0]\n", "(p): velocity: must be within"),
        (
            "[0.0, 0.0, 0.0]",
            "anchor = { point = [1e300, 0.0, 0.0], stiffness = 1.0 }\n",
            "(p) anchor: point: must be within",
        ),
        (
            "[0.0, 0.0, 0.0]",
            "buoyancy = { volume = 1e300, max_depth = 1.0 }\n",
            "(p) buoyancy: volume: must be within",
        ),
        (
            "[0.0, 0.0, 0.0]",
            "buoyancy = { volume = 1.0, max_depth = 1.0, liquid_height = -1e300 }\n",
            "(p) buoyancy: liquid_height: must be within",
        ),
    ],
)
def test_geometry_float32_cannot_hold_is_bad_input(position, extra, field, tmp_path, capsys):
    scene, out = scene_file(tmp_path, one(position, extra=extra)), tmp_path / "x.rrd"
    assert_bad_input(*motes(["run", str(scene), "--out", str(out)], capsys)[::2], field)
    assert not out.exists()


def test_a_mass_whose_inverse_overflows_is_bad_input(tmp_path, capsys):
    scene = scene_file(tmp_path, one(mass="1e-310"))
    assert_bad_input(*motes(["check", str(scene)], capsys)[::2], "(p): mass: must be >= 5.56e-309")


@pytest.mark.parametrize(
    "text",
    [
        one("[0.0, 0.0, 1e9]", "1e300"),  # inf potential energy at rest
        one("[0.0, 0.0, 0.0]", "1e300", "velocity = [1e10, 0.0, 0.0]\n"),  # inf kinetic
        one("[3e38, 0.0, 0.0]", "1.0", "velocity = [1e38, 0.0, 0.0]\n"),  # blows up at frame 1
        one(
            "[3.4e38, 0.0, 0.0]",
            "1.0",
            "buoyancy = { volume = 1.6e116, max_depth = 1.0, liquid_height = 3.4e38 }\n"
            '[[particles]]\nname = "q"\nposition = [-3.4e38, 0.0, 0.0]\nmass = 1.0\n'
            "buoyancy = { volume = 1.0, max_depth = 1.0, liquid_height = 3.4e38 }\n",
        ),  # a liquid surface 6.8e38 m wide
    ],
    ids=["potential", "kinetic", "frame-1", "wide-liquid"],
)
def test_extreme_valid_scenes_record_no_non_finite_value(text, tmp_path, capsys, recorded_values):
    scene, out = scene_file(tmp_path, text), tmp_path / "x.rrd"
    status, _, err = motes(["run", str(scene), "--out", str(out)], capsys)
    assert status in (0, 3) and len(err) <= 2, err
    values, non_finite = recorded_values(out)
    assert values > 0 and non_finite == [], non_finite


# --- 15, 16: built-in names against paths; the viewer's arguments --------------------------------


def test_a_name_with_a_path_is_a_path_not_a_built_in(tmp_path, capsys, monkeypatch):
    outside = tmp_path / "outside"
    outside.mkdir()
    (outside / "evil.toml").write_text(one())
    escape = os.path.relpath(outside / "evil", builtin.SCENES_DIR)
    work = tmp_path / "work"
    work.mkdir()
    monkeypatch.chdir(work)
    for command in (["run", escape, "--no-record"], ["check", escape]):
        assert_bad_input(*motes(command, capsys)[::2], "no such scene file")


@pytest.mark.parametrize("name", ["./cloth", "cloth.toml", "cloth/", "CLOTH"])
def test_only_plain_names_are_built_ins(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert_bad_input(*motes(["check", name], capsys)[::2], "no such scene file")


def test_the_viewer_gets_an_absolute_path_and_binds_to_loopback(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "--version").write_bytes(b"a file that looks like an option")
    status, out, _ = motes(["view", "./--version", "--print-command"], capsys)
    assert status == 0
    command = out[-1].split(" ")
    assert command[-1] == str(tmp_path / "--version") and command[-2] == "--"
    assert command[command.index("--bind") + 1] == "127.0.0.1"


# --- 18: messages ---------------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["two\\nlines", "\\u001b[2J\\u001b[Hclear", "tab\\there"])
def test_names_with_control_characters_are_escaped(name, tmp_path, capsys):
    text = one(mass="-1.0").replace('name = "p"', f'name = "{name}"')
    scene = scene_file(tmp_path, text)
    status, _, err = motes(["run", str(scene)], capsys)
    assert_bad_input(status, err, "mass: must be > 0")
    assert "\x1b" not in err[0] and "\t" not in err[0]


def test_a_file_name_with_a_newline_stays_one_line(tmp_path, capsys):
    scene = scene_file(tmp_path, one(mass="-1.0"), name="bad\nname.toml")
    assert_bad_input(*motes(["run", str(scene)], capsys)[::2], "bad\\nname.toml")


@pytest.mark.parametrize(
    "args",
    [["run", "--frames", "x"], ["run", "--bogus"], ["replay"], ["frobnicate"], ["check", "--dt"]],
)
def test_argument_errors_are_one_line_with_a_hint(args, capsys):
    status = main(args)
    err = capsys.readouterr().err.splitlines()
    assert status == 2 and len(err) == 1, err
    assert err[0].startswith("error: motes") and "--help" in err[0]


def test_drag_on_a_rejected_adaptive_stage_warns_nothing(tmp_path, capsys):
    """Found by the scene fuzzer: two gravitating particles on one spot (no softening) pull
    apart so hard that a dopri5 trial stage is non-finite, and drag's numpy force on it warned
    'invalid value encountered in multiply' on stderr before the blow-up's one line."""
    text = (
        '[world]\ndt = 0.001\nframes = 1\nintegrator = "dopri5"\n\n'
        "[pairwise_gravity]\nG = 1.0\n\n"
        '[[particles]]\nname = "p1"\nposition = [0.0, 0.0, 0.0]\nmass = 1.0\n'
        "buoyancy = { volume = 0.01, max_depth = 0.1 }\ndrag = { k1 = 0.1, k2 = 0.05 }\n"
        "gravitating = true\n\n"
        '[[particles]]\nname = "p2"\nposition = [0.0, 0.0, 0.0]\nmass = 1.0\n'
        "anchor = { point = [0.0, 0.0, 0.0], stiffness = 20.0, rest_length = 0.5 }\n"
        "buoyancy = { volume = 0.01, max_depth = 0.1 }\ngravitating = true\n"
    )
    scene = scene_file(tmp_path, text)
    status, _, err = motes(["run", str(scene), "--out", str(tmp_path / "x.rrd")], capsys)
    assert status == 3 and len(err) == 1 and "blew up at frame 1" in err[0]
