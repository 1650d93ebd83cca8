"""``motes view FILE.rrd``: open a recording in the Rerun viewer, native or web (``--web``).

The web viewer is served on 127.0.0.1 only, for machines without a display; the command prints
the address to open and runs until interrupted. The native viewer's own server binds to
127.0.0.1 too (Rerun's default is every interface). The file goes to the viewer as an absolute
path after ``--``, so no file name (``./--version``) is taken for an option.
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from urllib.parse import quote

from motes.replay.reader import existing_recording
from motes.replay.rerun_binary import rerun_executable


def viewer_command(path: Path, web: bool, port: int, web_port: int) -> list[str]:
    """The command line that opens ``path``: the native viewer or a web server, loopback only."""
    command = [rerun_executable(), "--bind", "127.0.0.1"]
    if web:
        command += ["--serve-web", "--port", str(port), "--web-viewer-port", str(web_port)]
    return [*command, "--", str(path.absolute())]


def grpc_url(port: int) -> str:
    """The Rerun gRPC URL of a server on 127.0.0.1 at ``port``."""
    return f"rerun+http://127.0.0.1:{port}/proxy"


def web_address(port: int, web_port: int) -> str:
    """The address that opens what a server serves (gRPC ``port``, web viewer ``web_port``): the
    web viewer told where the data is (the bare web viewer address shows Rerun's welcome page,
    with nothing loaded)."""
    return f"http://127.0.0.1:{web_port}/?url={quote(grpc_url(port), safe='')}"


def view_command(args: argparse.Namespace) -> int:
    """Carry out ``motes view``; returns the viewer's exit status."""
    path = existing_recording(args.file)
    command = viewer_command(path, args.web, args.port, args.web_port)
    if args.web:
        address = web_address(args.port, args.web_port)
        print(f"serving {path}: open {address} (Ctrl-C to stop)", flush=True)
    if args.print_command:
        print(" ".join(command))
        return 0
    sys.stdout.flush()
    # Become the viewer rather than wait on it as a child: a signal sent to `motes view` (Ctrl-C,
    # SIGTERM from a supervisor) then reaches the viewer itself and leaves nothing running.
    os.execv(command[0], command)
    return 0  # not reached
