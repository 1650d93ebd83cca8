"""Where ``motes run`` leaves its recording when a run fails, is interrupted, or cannot write.

The rule (README, docs/recording.md, ``motes.cli.run``): a failed or interrupted run never
replaces an existing file; with nothing at the output path its partial recording goes there,
with a file there it goes to ``NAME.partial.rrd``; a write error keeps nothing.
"""

from __future__ import annotations

import errno
import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest
import rerun as rr

from motes.cli.main import main
from motes.ecs.world import World
from motes.replay.reader import read_recording
from motes.systems.record.recorder import RerunRecorder

RERUN = Path(sys.executable).parent / "rerun"


def verified(path: Path) -> bool:
    """``rerun rrd verify`` accepts ``path``."""
    result = subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True)
    return result.returncode == 0


def run(args: list[str], capsys) -> tuple[int, list[str], list[str]]:
    """``motes run ARGS`` in process: status, stdout lines, stderr lines."""
    status = main(["run", *args])
    captured = capsys.readouterr()
    return status, captured.out.splitlines(), captured.err.splitlines()


@pytest.fixture()
def previous(tmp_path, capsys) -> Path:
    """A good recording at ``tmp_path/golden.rrd``, as a user's earlier run left it."""
    out = tmp_path / "golden.rrd"
    assert run(["projectile", "--out", str(out), "--frames", "20"], capsys)[0] == 0
    return out


def leftovers(directory: Path) -> list[str]:
    """Hidden temporary files left in ``directory``."""
    return sorted(p.name for p in directory.iterdir() if p.name.startswith("."))


def test_a_blow_up_never_replaces_an_existing_recording(tmp_path, previous, capsys, stiff_scene):
    before = previous.read_bytes()
    scene = tmp_path / "stiff.toml"
    scene.write_text(stiff_scene)
    partial = tmp_path / "golden.partial.rrd"
    partial.write_bytes(b"an older partial recording")
    status, _, err = run([str(scene), "--out", str(previous)], capsys)
    assert status == 3
    assert previous.read_bytes() == before
    assert verified(partial)
    kept = read_recording(partial)
    assert kept.scene_text == stiff_scene and len(kept.frames) > 3
    assert err[0].startswith("warning: ")
    assert len(err) == 2, err  # the warning, then the one line of the blow-up
    assert "blew up at frame" in err[1] and f"kept {len(kept.frames)} recorded frames" in err[1]
    assert str(partial) in err[1] and f"{previous} is untouched" in err[1]
    assert leftovers(tmp_path) == []


def test_a_blow_up_with_nothing_at_the_output_path_keeps_its_frames_there(
    tmp_path, capsys, stiff_scene
):
    scene, out = tmp_path / "stiff.toml", tmp_path / "new.rrd"
    scene.write_text(stiff_scene)
    status, _, err = run([str(scene), "--out", str(out)], capsys)
    assert status == 3
    assert verified(out) and not (tmp_path / "new.partial.rrd").exists()
    assert f"in {out}" in err[-1] and "untouched" not in err[-1]


def signal_at_frame(monkeypatch, frame: int, signums: list[int]) -> None:
    """Send this process ``signums`` during the step from ``frame``: the run stops after it."""
    original = World.step

    def step(self, dt):
        if self.frame == frame:
            for signum in signums:
                os.kill(os.getpid(), signum)
        original(self, dt)

    monkeypatch.setattr(World, "step", step)


@pytest.mark.parametrize(
    ("signums", "status", "name"),
    [
        ([signal.SIGINT], 130, "SIGINT"),
        ([signal.SIGTERM], 143, "SIGTERM"),
        ([signal.SIGTERM, signal.SIGINT, signal.SIGTERM], 143, "SIGTERM"),
    ],
)
def test_an_interrupted_run_never_replaces_an_existing_recording(
    signums, status, name, tmp_path, previous, capsys, monkeypatch
):
    before = previous.read_bytes()
    signal_at_frame(monkeypatch, 7, signums)
    code, _, err = run(["projectile", "--out", str(previous), "--record-every", "1"], capsys)
    assert code == status
    assert previous.read_bytes() == before
    partial = tmp_path / "golden.partial.rrd"
    assert verified(partial)
    assert read_recording(partial).frames.tolist() == list(range(9))
    assert err == [
        f"interrupted ({name}) at frame 8 of 300; kept 9 recorded frames in {partial} "
        f"({previous} is untouched)"
    ]
    assert leftovers(tmp_path) == []


def test_an_interrupted_run_with_nothing_at_the_output_path_keeps_its_frames_there(
    tmp_path, capsys, monkeypatch
):
    out = tmp_path / "fresh.rrd"
    signal_at_frame(monkeypatch, 3, [signal.SIGINT, signal.SIGINT])
    code, _, err = run(["projectile", "--out", str(out), "--record-every", "1"], capsys)
    assert code == 130 and verified(out)
    assert read_recording(out).frames.tolist() == [0, 1, 2, 3, 4]
    assert err == [f"interrupted (SIGINT) at frame 4 of 300; kept 5 recorded frames in {out}"]


def test_signals_while_the_recording_is_finished_leave_it_complete(
    tmp_path, previous, capsys, monkeypatch
):
    """Signals after the last frame (here: while the recorder drains its queue) are noted, not
    raised: the run completed, so its recording replaces the output, and the status says so."""
    original = RerunRecorder.close

    def close(self):
        os.kill(os.getpid(), signal.SIGTERM)
        os.kill(os.getpid(), signal.SIGINT)
        original(self)

    monkeypatch.setattr(RerunRecorder, "close", close)
    code, _, err = run(["projectile", "--out", str(previous), "--frames", "50"], capsys)
    assert code == 143
    assert verified(previous)
    assert read_recording(previous).frames[-1] == 50
    assert err == [f"interrupted (SIGTERM) after the last frame; recorded 26 frames to {previous}"]
    assert leftovers(tmp_path) == [] and not (tmp_path / "golden.partial.rrd").exists()


def test_a_write_error_keeps_nothing_names_the_cause_and_stops_the_run(
    tmp_path, previous, capsys, monkeypatch
):
    """A fake writer that runs out of space after 20 kB (as a full disk does)."""
    from motes.cli import output

    before = previous.read_bytes()
    written = [0]
    original = output.write_chunk

    def filling(fd, data):
        if written[0] + len(data) > 20_000:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        written[0] += len(data)
        original(fd, data)

    monkeypatch.setattr(output, "write_chunk", filling)
    args = ["cloth", "--out", str(previous), "--frames", "100000", "--record-every", "1"]
    code, out, err = run([*args, "--max-bytes", "0"], capsys)
    assert code == 2 and out == []
    assert err == [
        f"error: {previous}: cannot write the recording: No space left on device (errno 28)"
    ]
    assert previous.read_bytes() == before
    assert leftovers(tmp_path) == [] and not (tmp_path / "golden.partial.rrd").exists()


@pytest.mark.parametrize("cut", [1, 12, 31, 32, 33, 1000, -1])
def test_a_stream_cut_short_is_found_incomplete(cut, previous, tmp_path):
    from motes.cli import output

    data = previous.read_bytes()
    assert output.stream_problem(previous, len(data)) is None
    cut_short = tmp_path / "cut.rrd"
    cut_short.write_bytes(data[:-cut] if cut > 0 else data[: -cut - 1] + b"\0")
    assert output.stream_problem(cut_short) is not None
    assert output.stream_problem(previous, len(data) + 1) is not None  # bytes written but lost


@pytest.mark.parametrize("dt", ["1e10", "1e308", "3.5e9"])
def test_a_simulated_time_beyond_the_timeline_is_bad_input(dt, tmp_path, previous, capsys):
    before = previous.read_bytes()
    code, _, err = run(["projectile", "--out", str(previous), "--dt", dt, "--frames", "3"], capsys)
    assert code == 2
    assert len(err) == 1 and "sim_time" in err[0] and "--no-record" in err[0]
    assert previous.read_bytes() == before and leftovers(tmp_path) == []


def test_a_huge_simulated_time_runs_without_a_recording(capsys):
    code, _, err = run(["projectile", "--no-record", "--dt", "1e10", "--frames", "3"], capsys)
    assert code == 3 and "blew up at frame" in err[-1]
    assert len(err) == 2 and err[0].startswith("warning: ")  # dt is far above drag's limit too


@pytest.mark.parametrize("out", ["", "  "])
def test_an_empty_out_is_a_bad_argument(out, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, _, err = run(["projectile", "--out", out], capsys)
    assert code == 2 and len(err) == 1 and "--out" in err[0] and "empty" in err[0]
    assert list(tmp_path.iterdir()) == []


def test_max_bytes_refuses_before_running_a_recording_expected_to_exceed_it(tmp_path, capsys):
    out = tmp_path / "big.rrd"
    code, _, err = run(
        ["cloth", "--out", str(out), "--frames", "5000", "--max-bytes", "1M"], capsys
    )
    assert code == 2 and len(err) == 1
    assert err[0].startswith("error: --max-bytes 1 MB: the recording of cloth would take about")
    assert list(tmp_path.iterdir()) == []


def test_max_bytes_stops_a_recording_that_outgrows_its_estimate(
    tmp_path, previous, capsys, monkeypatch
):
    from motes.cli import run as run_module

    monkeypatch.setattr(run_module, "estimated_frame_bytes", lambda world, *settings: 1)
    before = previous.read_bytes()
    args = ["cloth", "--out", str(previous), "--frames", "100000", "--record-every", "1"]
    code, _, err = run([*args, "--max-bytes", "300k"], capsys)
    assert code == 2 and len(err) == 1
    assert "reached --max-bytes 300 kB at frame" in err[0]
    partial = tmp_path / "golden.partial.rrd"
    assert previous.read_bytes() == before and verified(partial)
    # The run stops once the bytes written pass the limit; Rerun still holds what it has batched
    # and not yet written (measured: 0.9-2.6 MB for the cloth), hence the 4 MB of slack.
    assert 300_000 < partial.stat().st_size < 300_000 + 4_000_000


@pytest.mark.parametrize("scene", ["bridge", "cloth", "orbits", "buoys"])
def test_the_expected_size_is_within_a_factor_two_of_the_recording(scene, tmp_path, capsys):
    out = tmp_path / "x.rrd"
    code, lines, _ = run([scene, "--out", str(out), "--frames", "400", "--explain"], capsys)
    assert code == 0
    line = next(line for line in lines if line.startswith("recording: about "))
    number, unit = line.split()[2:4]
    expected = float(number) * {"bytes": 1, "kB": 1e3, "MB": 1e6, "GB": 1e9}[unit]
    assert 0.5 < expected / out.stat().st_size < 2.0, (expected, out.stat().st_size)


def test_bad_max_bytes_is_one_line(capsys):
    code, _, err = run(["projectile", "--max-bytes", "lots"], capsys)
    assert code == 2 and len(err) == 1 and "--max-bytes" in err[0]


def test_recording_bytes_are_counted_exactly(tmp_path, capsys):
    from motes.cli import output

    out = tmp_path / "counted.rrd"
    recording = output.AtomicRecording(out, "key")
    recording.stream.log("/x", rr.TextLog("hello"))
    where = recording.finish(completed=True)
    assert where == out and out.stat().st_size == recording.written > 0
    assert verified(out)


def test_the_max_bytes_default_is_the_documented_one():
    from motes.cli.main import build_parser
    from motes.cli.run import DEFAULT_MAX_BYTES

    assert build_parser().parse_args(["run"]).max_bytes == DEFAULT_MAX_BYTES == 2_000_000_000
