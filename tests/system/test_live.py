"""Watching runs live: ``motes run --serve`` / ``--connect`` / ``--live`` and
``world.record(..., live=URL)``."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest

from motes.cli.main import main
from motes.cli.view import rerun_executable
from motes.replay.reader import read_recording

MOTES = [sys.executable, "-m", "motes"]
pytestmark = pytest.mark.filterwarnings("ignore:RRD file has no footer")  # the saver's copy


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return int(probe.getsockname()[1])


def wait_until(check, seconds: float = 60.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        try:
            if check():
                return
        except OSError:
            pass
        time.sleep(0.2)
    raise AssertionError(f"not within {seconds} s: {check}")


def answers(url: str) -> bool:
    return urllib.request.urlopen(url, timeout=2).status == 200


def read_stream(url: str, out: Path, until: Path) -> None:
    """Save what the gRPC server at ``url`` streams into ``out`` (``rerun URL --save``) until
    ``until`` exists and ``out`` stops growing, then stop the saver with Ctrl-C."""
    saver = subprocess.Popen(
        [rerun_executable(), url, "--save", str(out), "--port", str(free_port())],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        wait_until(until.is_file)
        sizes: list[int] = []
        wait_until(lambda: out.is_file() and sizes.append(out.stat().st_size) is None
                   and len(sizes) > 5 and sizes[-1] == sizes[-5])  # fmt: skip
    finally:
        saver.send_signal(signal.SIGINT)
        saver.wait(timeout=30)


@pytest.mark.slow
def test_serve_streams_the_run_to_a_web_viewer_on_loopback(tmp_path):
    grpc, web = free_port(), free_port()
    out, got = tmp_path / "bridge.rrd", tmp_path / "streamed.rrd"
    args = ["run", "bridge", "--frames", "400", "--record-every", "10", "--out", str(out)]
    process = subprocess.Popen(
        [*MOTES, *args, "--serve", "--grpc-port", str(grpc), "--web-port", str(web)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    try:
        first = process.stdout.readline() if process.stdout else ""
        assert first.startswith(f"watch live at http://127.0.0.1:{web}/?url=rerun%2Bhttp"), first
        wait_until(lambda: answers(f"http://127.0.0.1:{web}/"))
        read_stream(f"rerun+http://127.0.0.1:{grpc}/proxy", got, until=out)
        streamed, written = read_recording(got), read_recording(out)
        assert streamed.frames.tolist() == written.frames.tolist() == list(range(0, 401, 10))
        assert np.array_equal(streamed.points, written.points)
        assert streamed.scene_text == written.scene_text
    finally:
        process.send_signal(signal.SIGINT)  # it serves until interrupted
        _, err = process.communicate(timeout=60)
    assert process.returncode == 0, err  # the run itself completed
    assert "still serving" in err and "Traceback" not in err
    with pytest.raises(OSError):  # the server is gone with it
        answers(f"http://127.0.0.1:{web}/")


@pytest.mark.slow
def test_a_code_world_streams_to_a_running_server(tmp_path):
    from motes.components import Mass, Position
    from motes.ecs import World

    grpc = free_port()
    server = subprocess.Popen(
        [rerun_executable(), "--serve-grpc", "--bind", "127.0.0.1", "--port", str(grpc)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    try:
        url = f"rerun+http://127.0.0.1:{grpc}/proxy"
        world = World()
        world.spawn(Position(0.0, 0.0, 10.0), Mass(1.0))
        out = tmp_path / "fall.rrd"
        with world.record(out, every=10, live=url):
            world.run(100, 0.01)
        read_stream(url, tmp_path / "streamed.rrd", until=out)
        streamed = read_recording(tmp_path / "streamed.rrd")
        assert np.array_equal(streamed.points, read_recording(out).points)
    finally:
        server.terminate()
        server.wait(timeout=30)


def test_watching_asks_are_checked_before_anything_runs(tmp_path, capsys, monkeypatch):
    out = tmp_path / "never.rrd"
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setattr(sys, "platform", "linux")
    cases = [
        (["--live"], "--live: no display to open the viewer on"),
        (["--connect", "http://127.0.0.1:9/"], "not a Rerun gRPC URL"),
        (["--serve", "--live"], "choose one way to watch"),
    ]
    for extra, message in cases:
        assert main(["run", "bridge", "--frames", "5", "--out", str(out), *extra]) == 2
        err = capsys.readouterr().err
        assert message in err and err.count("\n") == 1
    assert not out.exists()
