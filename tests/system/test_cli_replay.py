"""``motes replay``, ``motes view``, ``motes scenes`` and interrupted runs."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest
import rerun as rr

from motes.cli.main import main
from motes.replay.reader import read_recording
from motes.systems.forces.springs import Springs

MOTES = [sys.executable, "-m", "motes"]


@pytest.fixture()
def recording(tmp_path):
    """The bridge, frames 0..200 every 20th, the exact state on frames 0, 100 and 200."""
    out = tmp_path / "bridge.rrd"
    args = ["--frames", "200", "--record-every", "20", "--keyframe-every", "5"]
    assert main(["run", "bridge", "--out", str(out), *args]) == 0
    return out


def test_replay_of_an_unchanged_engine_is_identical(recording, capsys):
    capsys.readouterr()
    assert main(["replay", str(recording)]) == 0
    out = capsys.readouterr().out
    assert "identical" in out and "compared 11 frames" in out and "largest deviation 0" in out
    assert "the exact state of 3 keyframes" in out


def nudge_plank_3(monkeypatch, newtons: float) -> None:
    original = Springs.accumulate

    def nudged(self, position, velocity, force):
        original(self, position, velocity, force)
        force[3, 2] += newtons  # plank-3

    monkeypatch.setattr(Springs, "accumulate", nudged)


@pytest.mark.parametrize(
    ("keyframe_every", "frame", "particle"),
    [(1, 1, "'plank-3'"), (10, 5, "'plank-1'")],
)
def test_replay_names_the_first_differing_frame_and_particle(
    tmp_path, capsys, monkeypatch, keyframe_every, frame, particle
):
    """1e-9 N moves plank-3 by ~1e-13 m, far below float32's resolution: the float64 state of
    the next keyframe catches it: frame 1 with --keyframe-every 1; else frame 5, the last, by
    when the springs have carried the change to plank-1 (the first row that differs)."""
    recording = tmp_path / "every.rrd"
    args = ["--frames", "5", "--record-every", "1", "--keyframe-every", str(keyframe_every)]
    assert main(["run", "bridge", "--out", str(recording), *args]) == 0
    nudge_plank_3(monkeypatch, 1e-9)
    capsys.readouterr()
    assert main(["replay", str(recording)]) == 1
    out = capsys.readouterr().out
    assert f"differs from frame {frame}: particle {particle} position z: recorded " in out


def test_replay_catches_a_visible_change_between_keyframes(tmp_path, capsys, monkeypatch):
    """1 N moves plank-3 by ~1e-5 m in a step (float32 spacing near 1 m: 6e-8 m): the float32
    points of frame 1, no keyframe, differ."""
    recording = tmp_path / "every.rrd"
    args = ["--frames", "5", "--record-every", "1", "--keyframe-every", "10"]
    assert main(["run", "bridge", "--out", str(recording), *args]) == 0
    nudge_plank_3(monkeypatch, 1.0)
    capsys.readouterr()
    assert main(["replay", str(recording)]) == 1
    out = capsys.readouterr().out
    said = "differs from frame 1: particle 'plank-3' position z (float32 points): recorded "
    assert said in out


def test_replay_from_a_frame_restarts_from_the_keyframe_at_or_before_it(recording, capsys):
    capsys.readouterr()
    for asked in ("100", "101", "199"):
        assert main(["replay", str(recording), "--from", asked]) == 0
        out = capsys.readouterr().out
        assert "compared 6 frames (frames 100..200; the exact state of 2 keyframes" in out
    assert main(["replay", str(recording), "--from", "99"]) == 0
    assert "compared 11 frames (frames 0..200" in capsys.readouterr().out
    assert main(["replay", str(recording), "--from", "201"]) == 2
    assert "frame 201 is past the last frame, 200" in capsys.readouterr().err


def test_replay_of_unreadable_or_sceneless_files_exits_2(tmp_path, capsys):
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"not a recording")
    assert main(["replay", str(junk)]) == 2
    assert main(["replay", str(tmp_path / "missing.rrd")]) == 2
    bare = tmp_path / "bare.rrd"
    stream = rr.RecordingStream("other")
    stream.save(bare)
    stream.set_time("frame", sequence=0)
    stream.log("/world/particles", rr.Points3D([[0, 0, 0]]))
    stream.flush()
    stream.disconnect()
    assert main(["replay", str(bare)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 3 and "holds no scene" in err


def test_scenes_lists_name_then_description(capsys):
    assert main(["scenes"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    names = [line.split()[0] for line in lines]
    assert {"cloth", "bridge", "orbits"} <= set(names)
    assert all(len(line.split(maxsplit=1)) == 2 for line in lines)


def test_running_a_builtin_scene_never_touches_its_golden_file(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    assert main(["run", "cloth", "--frames", "10"]) == 0
    assert (tmp_path / "replays" / "cloth.rrd").is_file()


@pytest.mark.slow
@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_interrupted_run_keeps_a_valid_recording(tmp_path, sig, status):
    out = tmp_path / "long.rrd"
    args = ["run", "cloth", "--frames", "10000000", "--record-every", "50", "--out", str(out)]
    args += ["--max-bytes", "0"]  # a run left going, as a user might
    process = subprocess.Popen([*MOTES, *args], stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not list(tmp_path.glob(".long.rrd.*.tmp")) and time.monotonic() < deadline:
        time.sleep(0.1)
    time.sleep(1.5)
    process.send_signal(sig)
    _, err = process.communicate(timeout=60)
    assert process.returncode == status, err
    assert "interrupted" in err and "Traceback" not in err
    verify = subprocess.run([str(Path(sys.executable).parent / "rerun"), "rrd", "verify", str(out)])
    assert verify.returncode == 0
    recorded = read_recording(out)
    assert len(recorded.frames) >= 2
    assert recorded.keyframes[-1] == len(recorded.frames) - 1  # the stop ends on a keyframe
    assert not list(tmp_path.glob(".*.tmp"))


def test_view_serves_the_web_viewer_on_loopback(recording, tmp_path):
    printed = subprocess.run(
        [*MOTES, "view", str(recording), "--web", "--print-command"], capture_output=True, text=True
    )
    assert "--bind 127.0.0.1" in printed.stdout and "--serve-web" in printed.stdout
    # the address printed loads the recording (the bare one shows Rerun's welcome page)
    assert "?url=rerun%2Bhttp%3A%2F%2F127.0.0.1%3A9876%2Fproxy" in printed.stdout
    process = subprocess.Popen(
        [*MOTES, "view", str(recording), "--web", "--port", "19876", "--web-port", "19090"],
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
    )
    try:
        status, deadline = None, time.monotonic() + 30
        while status is None and time.monotonic() < deadline:
            try:
                status = urllib.request.urlopen("http://127.0.0.1:19090/", timeout=2).status
            except OSError:
                time.sleep(0.3)
        assert status == 200
    finally:
        process.terminate()
        process.wait(timeout=10)
    # `motes view` became the viewer (no child left behind): the port is free again.
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline:
        try:
            urllib.request.urlopen("http://127.0.0.1:19090/", timeout=1)
            time.sleep(0.2)
        except OSError:
            break
    else:
        raise AssertionError("the web viewer kept running after motes view was terminated")


def test_view_of_a_missing_file_exits_2(tmp_path, capsys):
    assert main(["view", str(tmp_path / "nope.rrd")]) == 2
    assert "no such recording" in capsys.readouterr().err
