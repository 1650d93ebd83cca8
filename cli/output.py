"""The file ``motes run`` records into: written beside the output, checked, then moved into place.

Where the file goes (the rule the README and ``docs/recording.md`` state): a run that completes
replaces ``OUT``. A failed or interrupted run never replaces an existing file: with nothing at
``OUT`` its partial recording goes to ``OUT``; with a file there it goes beside it as
``NAME.partial.rrd`` (replacing an older partial) and ``OUT`` stays as it was. A write error (a
full disk, a vanished directory) keeps nothing: the temporary file is removed, ``OUT`` untouched.

How: Rerun's file sink writes into a FIFO in a private temporary directory, and a drain thread
copies what arrives into a hidden temporary file beside ``OUT``. Owning the writes is what lets a
run see the operating system's error (``ENOSPC``) as an exception with its errno: Rerun's sink
only logs it, stops writing, and the logging calls behind it then wait forever (a run on a full
disk hung). The drain keeps reading after an error, so Rerun never waits; the run checks
:attr:`AtomicRecording.error` every step and stops. The drain also counts the bytes
(``--max-bytes``). Before the rename the closed stream is checked complete
(:func:`stream_problem`): every byte the sink wrote reached the file, the file is synced, and it
ends with the RRD footer whose recorded span ends where the file does.
"""

from __future__ import annotations

import contextlib
import errno
import os
import shutil
import struct
import tempfile
import threading
import uuid
from pathlib import Path
from typing import Any

import rerun as rr

from motes.cli import signals
from motes.ecs.errors import MotesError

CHUNK_BYTES = 1 << 20
FOOTER_MAGIC = b"RRF2FOOT"
FOOTER_BYTES = 32
"""The RRD stream footer: u64 start and u64 length of the footer message (little-endian, from
the end of the 12-byte stream header), a u32 checksum, ``RRF2FOOT``, a u32 version."""
STREAM_HEADER_BYTES = 12
CLOSE_TIMEOUT_S = 60.0


class OutputError(MotesError):
    """The recording could not be written (exit status 2): the message names the path and cause."""


def partial_path(out: Path) -> Path:
    """Where a failed run's recording goes when ``out`` already exists: ``NAME.partial.rrd``."""
    return out.with_name(f"{out.stem}.partial{out.suffix}")


def write_chunk(fd: int, data: bytes) -> None:
    """Write all of ``data`` to ``fd`` (``os.write`` may write part of it); OSError on failure.

    Module-level so that a test can replace it with a writer that fails (``ENOSPC``)."""
    view = memoryview(data)
    while view:
        view = view[os.write(fd, view) :]


def stream_problem(path: Path, expected_size: int | None = None) -> str | None:
    """Why the RRD file at ``path`` is not a complete, closed stream, or None if it is.

    Checks the size (when the writer's byte count is known) and the footer: a file cut short by a
    full disk, or a stream whose sink was never closed, has no footer or one whose span does not
    end where the file does.
    """
    size = path.stat().st_size
    if expected_size is not None and size != expected_size:
        return f"holds {size} of the {expected_size} bytes written"
    if size < STREAM_HEADER_BYTES + FOOTER_BYTES:
        return f"is {size} bytes, too short for a closed Rerun stream"
    with path.open("rb") as file:
        file.seek(size - FOOTER_BYTES)
        footer = file.read(FOOTER_BYTES)
    start, length, _checksum = struct.unpack("<QQI", footer[:20])
    if footer[20:28] != FOOTER_MAGIC:
        return "has no Rerun stream footer (the stream was not closed)"
    if start + length != size - FOOTER_BYTES:
        return "has a Rerun stream footer that does not match its size"
    return None


class _Drain(threading.Thread):
    """Copies what Rerun's sink writes into the FIFO to the temporary file; counts the bytes.

    After a write error it keeps reading (and drops the data), so that the sink never blocks.
    """

    def __init__(self, source: int, target: int) -> None:
        super().__init__(name="motes-recording-drain", daemon=True)
        self.source, self.target = source, target
        self.written = 0
        self.error: OSError | None = None

    def run(self) -> None:
        signals.block_in_this_thread()
        while data := os.read(self.source, CHUNK_BYTES):
            if self.error is not None:
                continue
            try:
                write_chunk(self.target, data)
                self.written += len(data)
            except OSError as error:
                self.error = error


class AtomicRecording:
    """A Rerun stream recorded into a temporary file beside ``out`` and moved into place by
    :meth:`finish` (see the module for the rule), and to ``sinks`` too (a live viewer).
    :class:`OutputError` if the directory cannot take the file; nothing is left behind then."""

    def __init__(self, out: Path, recording_key: str, sinks: list[Any] | None = None) -> None:
        self.out = out
        self.temporary = out.with_name(f".{out.name}.{os.getpid()}.tmp")
        self.finished = False
        self._keeper = self._source = -1
        self._drain: _Drain | None = None
        self._fifo_dir: Path | None = None
        self._target = _create(self.temporary, out)
        try:
            self._fifo_dir = Path(tempfile.mkdtemp(prefix="motes-stream-"))
            fifo = self._fifo_dir / "stream.rrd"
            os.mkfifo(fifo, 0o600)
            # Open the read end first (non-blocking, so it does not wait for a writer), then a
            # write end of our own, so the drain sees no end of file until finish() closes it.
            self._source = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)
            self._keeper = os.open(fifo, os.O_WRONLY)
            os.set_blocking(self._source, True)
            self._drain = _Drain(self._source, self._target)
            recording_id = uuid.uuid5(uuid.NAMESPACE_URL, "motes:" + recording_key)
            with signals.blocked():  # Rerun's threads start here and inherit the blocked mask
                self._drain.start()
                self.stream = rr.RecordingStream(
                    "motes", recording_id=recording_id, send_properties=False
                )
                self.stream.set_log_time_enabled(False)
                # the recorder sends the blueprint; ``sinks``: also watched live (cli.live)
                self.stream.set_sinks(rr.FileSink(str(fifo)), *(sinks or []))
        except OSError as error:
            self._discard()
            raise OutputError(f"--out {out}: cannot record: {_reason(error)}") from None
        except BaseException:
            self._discard()
            raise

    @property
    def written(self) -> int:
        """Bytes written to the temporary file so far."""
        return self._drain.written if self._drain is not None else 0

    @property
    def error(self) -> OSError | None:
        """The first write error, if any: the run should stop, the recording is lost."""
        return self._drain.error if self._drain is not None else None

    def finish(self, completed: bool) -> Path:
        """Close the stream, check the file and move it where the rule says; return the path.

        ``completed``: the run simulated every frame. :class:`OutputError` (the temporary file
        removed, ``out`` untouched) when the file could not be written whole.
        """
        if self.finished:
            raise RuntimeError("the recording is already finished")
        self.finished = True
        try:
            self.stream.flush()
            self.stream.disconnect()
            self._close("_keeper")
            assert self._drain is not None
            self._drain.join(CLOSE_TIMEOUT_S)
            if self._drain.is_alive():
                raise OutputError(f"{self.out}: the recording stream did not close")
            if self.error is not None:
                raise OutputError(f"{self.out}: cannot write the recording: {_reason(self.error)}")
            os.fsync(self._target)
            problem = stream_problem(self.temporary, self.written)
            if problem is not None:
                raise OutputError(f"{self.out}: the recording is incomplete: it {problem}")
            destination = self.out if completed or not _exists(self.out) else partial_path(self.out)
            os.replace(self.temporary, destination)
            return destination
        except OSError as error:
            raise OutputError(f"{self.out}: cannot write the recording: {_reason(error)}") from None
        finally:
            self._discard()

    def abandon(self) -> None:
        """Drop the recording: close everything, remove the temporary file."""
        self.finished = True
        with contextlib.suppress(Exception):  # already failing: cleaning up is all that is left
            self.stream.disconnect()
        self._discard()

    def _discard(self) -> None:
        """Close the file descriptors and remove the temporary file (if still there) and FIFO."""
        self._close("_keeper")  # the drain then reads to the end of what the sink wrote
        if self._drain is not None and self._drain.is_alive():
            self._drain.join(CLOSE_TIMEOUT_S)
        self._close("_source")
        self._close("_target")
        with contextlib.suppress(OSError):  # already moved into place, or never made
            self.temporary.unlink()
        if self._fifo_dir is not None:
            shutil.rmtree(self._fifo_dir, ignore_errors=True)
            self._fifo_dir = None

    def _close(self, name: str) -> None:
        fd = getattr(self, name, -1)
        setattr(self, name, -1)
        if fd >= 0:
            with contextlib.suppress(OSError):
                os.close(fd)


def _create(temporary: Path, out: Path) -> int:
    """Create the hidden temporary file (exclusively); OutputError naming ``out`` if it cannot."""
    try:
        return os.open(temporary, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
    except OSError as error:
        if error.errno in (errno.EACCES, errno.EROFS, errno.EPERM):
            raise OutputError(
                f"--out {out}: cannot write in {out.parent}: {_reason(error)}"
            ) from None
        raise OutputError(f"--out {out}: cannot create it: {_reason(error)}") from None


def _exists(path: Path) -> bool:
    try:
        return path.exists()
    except OSError:
        return False


def _reason(error: OSError) -> str:
    """An OSError's cause in words: ``No space left on device (errno 28)``."""
    if error.errno is None:
        return str(error)
    return f"{error.strerror or os.strerror(error.errno)} (errno {error.errno})"


def describe_bytes(count: float) -> str:
    """``12.3 MB``: a byte count in decimal units."""
    for unit, size in (("GB", 1e9), ("MB", 1e6), ("kB", 1e3)):
        if count >= size:
            return f"{count / size:.3g} {unit}"
    return f"{count:.0f} bytes"
