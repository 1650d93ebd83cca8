"""``motes run``: the recording contract, determinism, bad input, blow-ups."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from motes.cli.main import main
from motes.replay.reader import read_recording

SCENE = textwrap.dedent(
    """\
    [world]
    dt = 0.01
    frames = 40
    integrator = "semi-implicit-euler"
    gravity = [0.0, 0.0, -9.807]
    record_every = 5

    [[particles]]
    name = "top"
    position = [0.0, 0.0, 0.0]
    mass = inf

    [[particles]]
    name = "bob"
    position = [0.3, 0.0, -1.0]
    velocity = [0.0, 0.1, 0.0]
    mass = 1.0
    damping = 0.9
    anchor = { point = [0.0, 0.0, 1.0], stiffness = 10.0, rest_length = 0.5 }

    [[particles]]
    name = "float"
    position = [2.0, 0.0, 0.5]
    mass = 0.5
    buoyancy = { volume = 0.001, max_depth = 0.1, liquid_height = 0.0, liquid_density = 1000.0 }

    [[springs]]
    a = "top"
    b = "bob"
    stiffness = 20.0
    rest_length = 1.0
    """
)


def write(tmp_path: Path, text: str = SCENE, name: str = "scene.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def run(args: list[str], capsys) -> tuple[int, str, str]:
    status = main(["run", *args])
    captured = capsys.readouterr()
    return status, captured.out, captured.err


def verify(path: Path) -> None:
    rerun = Path(sys.executable).parent / "rerun"
    result = subprocess.run(
        [str(rerun), "rrd", "verify", str(path)], capture_output=True, text=True
    )
    assert result.returncode == 0, result.stderr


def test_run_writes_recording_with_contract_layout(tmp_path, capsys):
    scene, out = write(tmp_path), tmp_path / "out.rrd"
    status, stdout, _ = run([str(scene), "--out", str(out)], capsys)
    assert status == 0
    assert "recorded 9 frames" in stdout
    verify(out)
    recording = read_recording(out)
    assert recording.frames.tolist() == list(range(0, 41, 5))
    assert recording.sim_time == pytest.approx(recording.frames * 0.01)
    assert recording.points.shape == (9, 3, 3)
    first = np.array([[0, 0, 0], [0.3, 0, -1], [2, 0, 0.5]], dtype=np.float32)  # scene order
    assert np.array_equal(recording.points[0], first)
    assert recording.scene_text == SCENE
    assert recording.settings["integrator"] == "semi-implicit-euler"
    keyframes = recording.points[recording.keyframes]
    assert np.array_equal(keyframes, recording.position.astype(np.float32))


def test_same_scene_gives_bit_identical_positions(tmp_path, capsys):
    scene = write(tmp_path)
    for name in ("a.rrd", "b.rrd"):
        assert run([str(scene), "--out", str(tmp_path / name)], capsys)[0] == 0
    a, b = read_recording(tmp_path / "a.rrd"), read_recording(tmp_path / "b.rrd")
    assert np.array_equal(a.points, b.points) and np.array_equal(a.position, b.position)


def test_command_line_overrides_are_applied_and_recorded(tmp_path, capsys):
    scene, out = write(tmp_path), tmp_path / "o.rrd"
    args = [str(scene), "--out", str(out), "--frames", "6", "--dt", "0.02", "--record-every", "3"]
    assert run([*args, "--integrator", "rk4"], capsys)[0] == 0
    recording = read_recording(out)
    assert recording.frames.tolist() == [0, 3, 6]
    assert recording.sim_time[-1] == pytest.approx(0.12)
    assert recording.settings["overrides"] == {
        "frames": 6, "dt": 0.02, "integrator": "rk4", "record_every": 3,
    }  # fmt: skip


def test_no_record_writes_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert run([str(write(tmp_path)), "--no-record"], capsys)[0] == 0
    assert not list(tmp_path.rglob("*.rrd"))


def test_default_scene_runs_into_replays(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    status, _stdout, _ = run(["--frames", "10"], capsys)
    assert status == 0
    verify(tmp_path / "replays" / "bridge.rrd")


BAD_INPUTS = {
    "non-positive mass": ("mass = 1.0\ndamping = 0.9", "mass = 0.0\ndamping = 0.9", "particles[1] (bob): mass"),
    "negative mass": ("mass = 0.5", "mass = -0.5", "particles[2] (float): mass"),
    "nan mass": ("mass = 0.5", "mass = nan", "particles[2] (float): mass"),
    "missing mass": ("mass = 0.5\n", "", "particles[2] (float): mass: missing"),
    "non-finite vector": ("[0.3, 0.0, -1.0]", "[0.3, inf, -1.0]", "particles[1] (bob): position"),
    "wrong-length vector": ("[2.0, 0.0, 0.5]", "[2.0, 0.5]", "particles[2] (float): position"),
    "negative stiffness": ("stiffness = 20.0", "stiffness = -20.0", "springs[0]: stiffness"),
    "negative rest length": ("rest_length = 1.0", "rest_length = -1.0", "springs[0]: rest_length"),
    "negative anchor stiffness": ("stiffness = 10.0", "stiffness = -1.0", "particles[1] (bob) anchor: stiffness"),
    "unknown particle": ('b = "bob"', 'b = "bobby"', "springs[0]: b: unknown particle 'bobby'"),
    "zero dt": ("dt = 0.01", "dt = 0.0", "[world]: dt"),
    "negative dt": ("dt = 0.01", "dt = -0.01", "[world]: dt"),
    "unknown integrator": ('"semi-implicit-euler"', '"leapfrog"', "[world]: integrator: unknown integrator 'leapfrog'"),
    "damping above one": ("damping = 0.9", "damping = 1.5", "particles[1] (bob): damping"),
    "damping zero": ("damping = 0.9", "damping = 0.0", "particles[1] (bob): damping"),
    "zero max depth": ("max_depth = 0.1", "max_depth = 0.0", "particles[2] (float) buoyancy: max_depth"),
    "unknown key": ("velocity = [0.0, 0.1, 0.0]", "velocty = [0.0, 0.1, 0.0]", "particles[1] (bob): velocty: unknown key"),
    "unknown world key": ("record_every = 5", "record_evry = 5", "[world]: record_evry: unknown key"),
    "malformed toml": ("frames = 40", "frames = = 40", "malformed TOML"),
    "duplicate name": ('name = "float"', 'name = "bob"', "particles[2] (bob): name: duplicate"),
}  # fmt: skip


@pytest.mark.parametrize("case", BAD_INPUTS, ids=list(BAD_INPUTS))
def test_bad_scene_gives_one_line_and_writes_nothing(case, tmp_path, capsys):
    old, new, expected = BAD_INPUTS[case]
    assert old in SCENE, case
    scene = write(tmp_path, SCENE.replace(old, new, 1))
    out = tmp_path / "existing.rrd"
    out.write_bytes(b"precious")
    status, _, err = run([str(scene), "--out", str(out)], capsys)
    assert status == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"error: {scene}: ")
    assert expected in lines[0]
    assert out.read_bytes() == b"precious"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["existing.rrd", "scene.toml"]


def test_malformed_toml_names_the_line(tmp_path, capsys):
    scene = write(tmp_path, SCENE.replace("frames = 40", "frames = = 40"))
    _, _, err = run([str(scene)], capsys)
    assert "line 3" in err


def test_missing_scene_file(tmp_path, capsys):
    status, _, err = run([str(tmp_path / "nope.toml")], capsys)
    assert status == 2 and "nope.toml: no such scene file" in err


def test_bad_override_is_rejected_before_running(tmp_path, capsys):
    status, _, err = run(
        [str(write(tmp_path)), "--dt", "-1", "--out", str(tmp_path / "x.rrd")], capsys
    )
    assert status == 2 and "dt: must be > 0" in err
    assert not (tmp_path / "x.rrd").exists()


def test_blow_up_stops_with_one_line_and_keeps_a_valid_recording(tmp_path, capsys, stiff_scene):
    scene, out = write(tmp_path, stiff_scene), tmp_path / "boom.rrd"
    status, _, err = run([str(scene), "--out", str(out)], capsys)
    assert status == 3
    lines = err.strip().splitlines()
    assert lines[0].startswith("warning: ") and "dt <= 0.02 s would be stable" in lines[0]
    first = lines[1]
    assert first.startswith("error: ") and "blew up at frame" in first and "'bead'" in first
    assert "spring 'wall'-'bead'" in first and "omega dt = 5" in first
    verify(out)
    recording = read_recording(out)
    assert len(recording.frames) > 3
    assert np.all(np.isfinite(recording.points)) and np.all(np.isfinite(recording.velocity))
    blown = int(first.split("frame ")[1].split(":")[0])
    assert recording.frames[-1] == blown - 1


@pytest.mark.slow
def test_console_script_and_module_agree(tmp_path):
    scene = write(tmp_path)
    for command in (["motes"], [sys.executable, "-m", "motes"]):
        if command == ["motes"]:
            command = [str(Path(sys.executable).parent / "motes")]
        result = subprocess.run(
            [*command, "run", str(scene), "--frames", "-3"], capture_output=True, text=True
        )
        assert result.returncode == 2
        assert "Traceback" not in result.stderr
        assert result.stderr.count("\n") == 1
