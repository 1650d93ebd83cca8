"""SIGINT and SIGTERM sent to a real ``motes run`` at any moment, one or several (issue 14,
case 1): the previous file untouched or a complete new one, no temporary file, 130 or 143 and
one line. And a full disk, for real, where a private tmpfs can be mounted (case 2).

The moments are spread over a calibrated run: from the first frames to past the last one, where
the recording is being closed and moved into place; each try reports which phase it hit (the
message says "at frame N" or "after the last frame"). ``MOTES_SIGNAL_TRIES`` sets the number of
tries (default 8).
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from motes.replay.reader import read_recording

pytestmark = pytest.mark.slow

TRIES = int(os.environ.get("MOTES_SIGNAL_TRIES", "8"))
RERUN = Path(sys.executable).parent / "rerun"
RUN = [sys.executable, "-m", "motes", "run", "cloth", "--record-every", "1", "--max-bytes", "0"]
SIGNAL_MASK = (1 << (signal.SIGINT - 1)) | (1 << (signal.SIGTERM - 1))
MOMENTS = (0.1, 0.5, 0.9, 0.94, 0.96, 0.98, 1.0, 1.02)
"""When the first signal goes, as a fraction of the calibrated time from the recording's start
to the process's exit."""


def verified(path: Path) -> bool:
    return (
        subprocess.run([str(RERUN), "rrd", "verify", str(path)], capture_output=True).returncode
        == 0
    )


def start(out: Path, frames: int) -> subprocess.Popen:
    # One BLAS thread: numpy's pool starts at import, before motes can block signals for it.
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1"}
    return subprocess.Popen(
        [*RUN, "--out", str(out), "--frames", str(frames)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
    )  # fmt: skip


def wait_for_recording(directory: Path, process: subprocess.Popen) -> float:
    """When the hidden temporary file appears: the recording is open."""
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline and process.poll() is None:
        if any(p.name.startswith(".") for p in directory.iterdir()):
            return time.monotonic()
        time.sleep(0.005)
    raise AssertionError("the recording never started")


@pytest.fixture(scope="module")
def calibration(tmp_path_factory) -> tuple[int, float]:
    """Frames and the seconds from the recording's start to the process's exit."""
    directory = tmp_path_factory.mktemp("calibration")
    frames = 1500
    process = start(directory / "c.rrd", frames)
    opened = wait_for_recording(directory, process)
    process.communicate(timeout=120)
    assert process.returncode == 0
    return frames, time.monotonic() - opened


def test_threads_motes_and_rerun_start_never_take_the_signals(tmp_path):
    process = start(tmp_path / "t.rrd", 100_000)
    try:
        wait_for_recording(tmp_path, process)
        time.sleep(0.5)
        masks = {}
        for task in Path(f"/proc/{process.pid}/task").iterdir():
            status = (task / "status").read_text()
            blocked = next(line for line in status.splitlines() if line.startswith("SigBlk:"))
            masks[(task.name, (task / "comm").read_text().strip())] = int(blocked.split()[1], 16)
    finally:
        process.send_signal(signal.SIGINT)
        process.communicate(timeout=60)
    others = {key: mask for key, mask in masks.items() if key[0] != str(process.pid)}
    assert len(others) >= 5, masks  # the recorder's worker, the drain, Rerun's threads
    assert all(mask & SIGNAL_MASK == SIGNAL_MASK for mask in others.values()), masks
    assert masks[(str(process.pid), "python")] & SIGNAL_MASK == 0  # the main thread takes them


@pytest.mark.parametrize("try_", range(TRIES))
def test_signals_at_any_moment_keep_the_previous_file_or_a_complete_new_one(
    try_, calibration, tmp_path, fuzz_tally
):
    frames, seconds = calibration
    out = tmp_path / "out.rrd"
    previous = b"an earlier recording, which a failed run must not replace"
    out.write_bytes(previous)
    # Two or three signals 50 ms apart, SIGINT and SIGTERM alternating, the first at a moment
    # of the calibrated run: most near its end, where the recording is being finished (about
    # 60 ms of a 1.5 s run), the rest mid-run; more tries shift each moment a little.
    moment = seconds * (MOMENTS[try_ % len(MOMENTS)] + 0.004 * (try_ // len(MOMENTS)))
    kinds = [signal.SIGINT, signal.SIGTERM] if try_ % 2 else [signal.SIGTERM, signal.SIGINT]
    kinds = kinds + kinds[:1] if try_ % 3 == 0 else kinds
    process = start(out, frames)
    wait_for_recording(tmp_path, process)
    time.sleep(moment)
    sent = []
    for kind in kinds:
        if process.poll() is not None:
            break
        process.send_signal(kind)
        sent.append(kind)
        time.sleep(0.05)
    _, err = process.communicate(timeout=120)
    lines = err.strip().splitlines()
    tally = fuzz_tally.setdefault("signals", {})
    leftovers = [p.name for p in tmp_path.iterdir() if p.name.startswith(".")]
    assert leftovers == [] and "Traceback" not in err, (leftovers, err)
    if not sent:  # the run ended before the first signal
        assert process.returncode == 0 and verified(out)
        tally["finished first"] = tally.get("finished first", 0) + 1
        return
    # The first signal handled decides. Python runs the handlers of signals pending together
    # (both arrived during one long C call: a flush, an fsync) in signal-number order, so the
    # status may be SIGINT's though SIGTERM was sent first; either way the line says which.
    statuses = {130 if kind == signal.SIGINT else 143 for kind in sent}
    assert process.returncode in statuses | {0}, (process.returncode, err)
    if process.returncode == 0:  # the signals arrived as the process was already exiting
        assert verified(out) and len(lines) == 0
        tally["exiting"] = tally.get("exiting", 0) + 1
        return
    name = "SIGINT" if process.returncode == 130 else "SIGTERM"
    assert len(lines) == 1 and lines[0].startswith(f"interrupted ({name}) "), lines
    if "after the last frame" in lines[0]:  # while the recording was finished: it is complete
        assert verified(out) and read_recording(out).frames[-1] == frames
        tally["while finishing"] = tally.get("while finishing", 0) + 1
    else:  # mid-run: the previous file stays, the frames so far are beside it
        partial = tmp_path / "out.partial.rrd"
        assert out.read_bytes() == previous and verified(partial)
        assert f"kept {len(read_recording(partial).frames)} recorded frames" in lines[0]
        tally["mid-run"] = tally.get("mid-run", 0) + 1


def test_a_full_disk_keeps_the_previous_file_and_says_why(tmp_path):
    """A 400 kB tmpfs in a private mount namespace holding a good recording: the run fills it."""
    if shutil.which("unshare") is None:
        pytest.skip("no unshare")
    disk = tmp_path / "disk"
    disk.mkdir()
    script = (
        f"mount -t tmpfs -o size=400k motes-test {disk} && cd {disk} && "
        f"{sys.executable} -m motes run projectile --out {disk}/good.rrd --frames 50 && "
        f"cp {disk}/good.rrd {disk}/copy && "
        f"{' '.join(RUN)} --frames 100000 --out {disk}/good.rrd; echo status=$?; "
        f"cmp {disk}/good.rrd {disk}/copy && echo unchanged; ls -a {disk}"
    )
    result = subprocess.run(
        ["unshare", "-rm", "sh", "-c", script], capture_output=True, text=True, timeout=300
    )
    if "status=" not in result.stdout:
        pytest.skip(f"no private tmpfs here: {result.stderr.strip()[-200:]}")
    lines = result.stderr.strip().splitlines()
    assert "status=2" in result.stdout, (result.stdout, result.stderr)
    assert lines == [
        f"error: {disk}/good.rrd: cannot write the recording: No space left on device (errno 28)"
    ]
    assert "unchanged" in result.stdout
    listing = result.stdout.split("unchanged", 1)[1].split()
    assert sorted(listing) == [".", "..", "copy", "good.rrd"], listing
