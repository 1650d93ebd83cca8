"""Watching a run while it runs: ``--live``, ``--connect URL`` and ``--serve``.

The recording stream gets a gRPC sink beside its file (or instead of it, with ``--no-record``):

- ``--live`` spawns the native Rerun viewer (when a display exists) and streams to it;
- ``--connect URL`` streams to a viewer (or ``rerun --serve-grpc``) already running;
- ``--serve`` starts the Rerun server as a child process, on 127.0.0.1 only: a gRPC server
  (``--grpc-port``) and the web viewer (``--web-port``) connected to it; it prints the address
  to open and keeps serving after the run until interrupted, so a browser opened late still gets
  every frame (the server holds up to 1 GiB of them).
"""

from __future__ import annotations

import argparse
import signal
import subprocess
import sys
import threading
import uuid
from dataclasses import dataclass
from typing import Any

import rerun as rr

from motes.cli.view import grpc_url, rerun_executable, web_address
from motes.ecs.errors import SceneError
from motes.replay.session import has_display

SCHEMES = ("rerun://", "rerun+http://", "rerun+https://")


@dataclass
class Watch:
    """How a run is watched: ``kind`` (live, connect or serve), the gRPC ``url`` streamed to,
    the server child of ``--serve`` and the web address it serves."""

    kind: str
    url: str
    web_port: int = 9090
    server: subprocess.Popen[bytes] | None = None
    address: str | None = None

    def sinks(self) -> list[Any]:
        return [rr.GrpcSink(self.url)]


def watch_from(args: argparse.Namespace) -> Watch | None:
    """What ``args`` ask for (None: not watched); :class:`SceneError` (exit 2) for a request
    that cannot be met, before anything runs or is written."""
    chosen = [name for name in ("live", "connect", "serve") if getattr(args, name, None)]
    if len(chosen) > 1:
        raise SceneError(f"--{chosen[0]} and --{chosen[1]}: choose one way to watch")
    if not chosen:
        return None
    local = grpc_url(args.grpc_port)
    if chosen[0] == "connect":
        if not args.connect.startswith(SCHEMES):
            raise SceneError(
                f"--connect {args.connect}: not a Rerun gRPC URL (rerun+http://HOST:PORT/proxy)"
            )
        return Watch("connect", args.connect)
    if chosen[0] == "live" and not has_display():
        raise SceneError(
            "--live: no display to open the viewer on (DISPLAY is not set); use --serve to "
            "watch in a browser, or --connect URL"
        )
    return Watch(chosen[0], local, web_port=args.web_port)


def start(watch: Watch, grpc_port: int) -> None:
    """Start the viewer (``--live``) or the server (``--serve``, printing its address)."""
    if watch.kind == "live":
        stream = rr.RecordingStream("motes-viewer")
        stream.spawn(port=grpc_port, connect=False)
    elif watch.kind == "serve":
        command = [
            rerun_executable(), "--serve-web", "--bind", "127.0.0.1", "--port", str(grpc_port),
            "--web-viewer-port", str(watch.web_port),
        ]  # fmt: skip
        watch.server = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL
        )
        watch.address = web_address(grpc_port, watch.web_port)
        print(f"watch live at {watch.address}", flush=True)


def live_stream(key: str, watch: Watch) -> rr.RecordingStream:
    """A stream to ``watch`` only (``--no-record``), with the recording id motes run derives
    from ``key`` (the scene and settings)."""
    recording_id = uuid.uuid5(uuid.NAMESPACE_URL, "motes:" + key)
    stream = rr.RecordingStream("motes", recording_id=recording_id, send_properties=False)
    stream.set_log_time_enabled(False)
    stream.set_sinks(*watch.sinks())
    return stream


class LiveRecording:
    """What :func:`~motes.cli.run.simulate` finishes for ``--no-record`` with a watch:
    the stream, no file (``out`` None, nothing written, no write error)."""

    def __init__(self, key: str, watch: Watch) -> None:
        self.out = None
        self.written = 0
        self.error: OSError | None = None
        self.stream = live_stream(key, watch)

    def finish(self, completed: bool) -> None:
        """Flush and close the stream (``completed`` or not: a viewer keeps what it got)."""
        self.stream.flush()
        self.stream.disconnect()

    def abandon(self) -> None:
        self.stream.disconnect()


def stop(watch: Watch | None) -> None:
    """Stop the server of ``--serve`` now (the run failed)."""
    if watch is not None and watch.server is not None and watch.server.poll() is None:
        watch.server.terminate()
        watch.server.wait(timeout=10)


def finish(watch: Watch | None) -> None:
    """After the run: with ``--serve``, serve until Ctrl-C or SIGTERM, then stop the server."""
    if watch is None or watch.server is None:
        return
    print(f"still serving {watch.address} (Ctrl-C to stop)", file=sys.stderr, flush=True)
    stopped = threading.Event()
    # The run's own handling (motes.cli.signals) notes or ignores signals by now: serving
    # is a wait of its own, ended by the next SIGINT or SIGTERM.
    kinds = (signal.SIGINT, signal.SIGTERM)
    previous = {kind: signal.signal(kind, lambda *_: stopped.set()) for kind in kinds}
    mask = signal.pthread_sigmask(signal.SIG_UNBLOCK, kinds)
    try:
        while not stopped.wait(0.2) and watch.server.poll() is None:
            pass
    except KeyboardInterrupt:
        pass
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, mask)
        for kind, handler in previous.items():
            signal.signal(kind, handler)
        stop(watch)
