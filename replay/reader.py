"""Read a motes recording (``.rrd``) back into numpy arrays, through ``rerun.chunk.RrdReader``.

The layout written by :mod:`motes.systems.record.recorder` is documented there and in the README.
A file that is not laid out that way (damaged, crafted, edited) is a :class:`RecordingError`
with a one-line message, never another exception: frames numbered twice or below 0, frames of
different particle counts, a state array of the wrong length or under another name, settings
that are not a JSON object. Rerun's own warnings about the file are not printed.
"""

from __future__ import annotations

import json
import os
import subprocess
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun.chunk as rrc

from motes.ecs.errors import MotesError
from motes.replay.rerun_binary import rerun_executable
from motes.systems.record.layout import (
    DYNAMIC_FIELD,
    FRAME,
    IDS,
    IDS_FIELD,
    JOURNAL,
    JOURNAL_FIELD,
    PARTICLES,
    SCENE,
    SETTINGS,
    SIM_TIME,
    SPRINGS,
    STATE,
    STATE_FIELD,
    TOTAL,
    DynamicState,
    unpack_states,
)


class RecordingError(MotesError):
    """A file that cannot be read as a motes recording."""


@dataclass
class Recording:
    """The frames of a recording, sorted by frame number (F recorded frames, K keyframes, N
    particles).

    ``frames``: int64 (F,). ``sim_time``: float64 (F,), s. ``points``: float32, m, the viewer's
    positions: (F, N, 3) for a world that never changes, else a list of (N_f, 3) arrays (empty
    when the points were not recorded). ``ids``: per frame, the live particles' ids (int64) of a
    changing world, else None. ``keyframes``: int64 (K,), the indices into ``frames`` of the
    frames that carry the exact state (every frame in a format-1 recording). ``position`` /
    ``velocity``: float64 (K, N, 3), that exact state for a world that never changes (None for
    recordings that carry none); ``dynamic``: per keyframe, the exact state of a changing world
    (see :class:`~motes.systems.record.layout.DynamicState`), else None. ``state_time``:
    float64 (K,), s, the exact simulated time of each keyframe. ``scene_text``: the static
    scene TOML, or None. ``settings``: the effective settings, or {}; ``format``: the format
    version (1 or 2, see :data:`~motes.systems.record.layout.FORMAT_VERSION`).
    ``static_text``: every static text document, by entity path.
    ``spring_count``: the segments of the first recorded ``/world/springs`` frame (0 when there
    is none). ``journal``: frame -> the text of the changes made at that frame's boundary from
    outside the steps (format 3; see :mod:`motes.replay.journal`), empty when there were none.
    """

    path: str
    frames: np.ndarray
    sim_time: np.ndarray
    points: np.ndarray | list[np.ndarray]
    position: np.ndarray | None
    velocity: np.ndarray | None
    scene_text: str | None
    settings: dict[str, Any]
    static_text: dict[str, str] = field(default_factory=dict)
    state_time: np.ndarray | None = None
    dynamic: list[DynamicState] | None = None
    keyframes: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    ids: list[np.ndarray] | None = None
    spring_count: int = 0
    journal: dict[int, str] = field(default_factory=dict)

    @property
    def format(self) -> int:
        return int(self.settings.get("format", 1))

    def keyframe(self, index: int) -> int:
        """Which keyframe recorded frame ``index`` is (an index into ``position``, ``dynamic``
        and ``state_time``); :class:`RecordingError` if it carries no exact state."""
        at = int(np.searchsorted(self.keyframes, index))
        if at == self.keyframes.shape[0] or self.keyframes[at] != index:
            frame = int(self.frames[index])
            raise RecordingError(f"{self.path}: frame {frame} is not a keyframe (no exact state)")
        return at

    def is_keyframe(self, index: int) -> bool:
        at = int(np.searchsorted(self.keyframes, index))
        return at < self.keyframes.shape[0] and int(self.keyframes[at]) == index

    def exact_state(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Positions (m) and velocities (m/s), float64 (N, 3), of the ``index``-th recorded
        frame; :class:`RecordingError` if the recording holds no exact state for it."""
        if self.position is None or self.velocity is None:
            raise RecordingError(f"{self.path}: holds no exact state ({STATE} is missing)")
        k = self.keyframe(index)
        return self.position[k], self.velocity[k]

    def keyframe_at_or_before(self, frame: int) -> int:
        """Index into ``frames`` of the latest keyframe at or before frame number ``frame``;
        :class:`RecordingError` when there is none or ``frame`` is past the last frame."""
        if not self.keyframes.size or frame < int(self.frames[self.keyframes[0]]):
            raise RecordingError(f"{self.path}: no keyframe at or before frame {frame}")
        if frame > int(self.frames[-1]):
            last = int(self.frames[-1])
            raise RecordingError(f"{self.path}: frame {frame} is past the last frame, {last}")
        at = int(np.searchsorted(self.frames[self.keyframes], frame, side="right")) - 1
        return int(self.keyframes[at])


def read_recording(path: str | Path, verify: bool = False) -> Recording:
    """Load ``path``; :class:`RecordingError` (one line) if it is missing or unreadable.

    ``verify``: first check the file with ``rerun rrd verify`` in a process of its own (about
    0.1 s). Some damaged files (one bit flip in sixty, measured) make Rerun's reader abort the
    process it runs in, which no exception can catch; the command line verifies, so that a
    damaged file is one line and exit 2, never a crash."""
    path = existing_recording(path)
    if verify:
        _verify(path)
    try:
        with warnings.catch_warnings():  # Rerun warns about footer-less files: not ours to say
            warnings.simplefilter("ignore")
            chunks = list(rrc.RrdReader(path).stream())
    except Exception as error:  # the reader raises several types for damaged files
        raise RecordingError(
            f"{path}: cannot read as a Rerun recording: {first_line(error)}"
        ) from None
    try:
        return _recording(path, chunks)
    except (KeyError, IndexError, TypeError, ValueError, pa.ArrowException) as error:
        raise RecordingError(
            f"{path}: not laid out as motes writes it: {first_line(error)}"
        ) from None


def existing_recording(path: str | Path) -> Path:
    """``path`` as a Path if a file is there; :class:`RecordingError` in one line if not."""
    path = Path(path)
    try:
        found = path.is_file()
    except OSError as error:  # a name too long, a directory that cannot be searched
        raise RecordingError(f"{path}: cannot read: {error.strerror or error}") from None
    if not found:
        raise RecordingError(f"{path}: no such recording")
    return path


def _verify(path: Path) -> None:
    """RecordingError unless ``rerun rrd verify`` accepts ``path`` (see :func:`read_recording`)."""
    command = [rerun_executable(), "rrd", "verify", "--", str(path.absolute())]
    keep = ("PATH", "HOME", "LANG", "LC_ALL", "TMPDIR", "SYSTEMROOT")  # not what a caller set
    environment = {k: os.environ[k] for k in keep if k in os.environ} | {"RUST_LOG": "off"}
    try:
        done = subprocess.run(command, capture_output=True, text=True, env=environment, timeout=600)
    except (OSError, subprocess.TimeoutExpired) as error:
        raise RecordingError(f"{path}: cannot verify: {first_line(error)}") from None
    if done.returncode != 0:
        said = [line.strip() for line in (done.stderr + done.stdout).splitlines() if line.strip()]
        telling = [
            line for line in said if "panicked at" in line or line.lower().startswith("error")
        ]
        why = first_line(RuntimeError((telling or said or [f"exit {done.returncode}"])[0]))
        raise RecordingError(f"{path}: cannot read as a Rerun recording: damaged ({why})")


def first_line(error: BaseException, limit: int = 200) -> str:
    """The first line of an exception's message, cut to ``limit`` characters (Arrow's messages
    can span a whole schema)."""
    lines = str(error).strip().splitlines() or [type(error).__name__]
    line = lines[0]
    return line if len(line) <= limit else line[: limit - 3] + "..."


def _recording(path: Path, chunks: list[Any]) -> Recording:
    static_text: dict[str, str] = {}
    per_frame: dict[str, list[pa.RecordBatch]] = {}
    for chunk in chunks:
        batch = chunk.to_record_batch()
        if chunk.is_static:
            if "TextDocument:text" in batch.schema.names and batch.num_rows:
                # Logged again, a static text may share a chunk with its earlier rows: the last
                # row (rows go in the order they were logged) is the one that counts.
                static_text[chunk.entity_path] = batch.column("TextDocument:text")[-1].as_py()[0]
        elif FRAME in batch.schema.names:
            per_frame.setdefault(chunk.entity_path, []).append(batch)
    if not {PARTICLES, STATE} & set(per_frame):
        raise RecordingError(f"{path}: holds no {PARTICLES} frames (not a motes recording?)")
    settings = _settings(path, static_text.get(SETTINGS))
    frames, sim_time, points, ids = _picture(path, per_frame)
    _check_frames(path, frames)
    position = velocity = state_time = dynamic = None
    keyframes = np.zeros(0, dtype=np.int64)
    if STATE in per_frame:
        count = points.shape[1] if isinstance(points, np.ndarray) and points.size else -1
        state_frames, position, velocity, state_time, dynamic = _exact(
            path, per_frame[STATE], count
        )
        keyframes = np.searchsorted(frames, state_frames)
        inside = keyframes < frames.shape[0]
        if not (inside.all() and np.array_equal(frames[keyframes], state_frames)):
            raise RecordingError(f"{path}: {STATE} holds frames that {PARTICLES} does not")
        if int(settings.get("format", 1)) < 2 and keyframes.shape[0] != frames.shape[0]:
            raise RecordingError(f"{path}: {STATE} and {PARTICLES} hold different frames")
    return Recording(
        str(path), frames, sim_time, points, position, velocity, static_text.get(SCENE), settings,
        static_text, state_time, dynamic, keyframes, ids,
        _first_count(per_frame.get(SPRINGS), "LineStrips3D:strips"),
        _journal(path, per_frame.get(JOURNAL)),
    )  # fmt: skip


def _picture(
    path: Path, per_frame: dict[str, list[pa.RecordBatch]]
) -> tuple[np.ndarray, np.ndarray, np.ndarray | list[np.ndarray], list[np.ndarray] | None]:
    """Recorded frames, their sim_time (s), float32 points and (changing worlds) ids.

    The frames are those of the points, or, when the points were not recorded, of the energy
    (or, failing that, of the exact state)."""
    try:
        if PARTICLES in per_frame:
            frames, sim_time, points = _points(per_frame[PARTICLES])
        else:
            source = per_frame[TOTAL] if TOTAL in per_frame else per_frame[STATE]
            frames, sim_time = _timelines(_sorted_table(source))
            points = []
        ids = _ids(per_frame[IDS], frames) if IDS in per_frame else None
    except (KeyError, ValueError, pa.ArrowException) as error:
        raise RecordingError(
            f"{path}: {PARTICLES} is not laid out as motes writes it ({error})"
        ) from None
    return frames, sim_time, points, ids


def _exact(
    path: Path, batches: list[pa.RecordBatch], count: int
) -> tuple[np.ndarray, Any, Any, np.ndarray, list[DynamicState] | None]:
    """The keyframes' frame numbers, exact positions, velocities, times and dynamic states."""
    try:
        if DYNAMIC_FIELD in batches[0].schema.names:
            state_frames, dynamic = _dynamic(batches)
            return state_frames, None, None, np.array([d.time for d in dynamic]), dynamic
        state_frames, position, velocity, state_time = _state(batches, count)
        return state_frames, position, velocity, state_time, None
    except (KeyError, ValueError, pa.ArrowException) as error:
        raise RecordingError(
            f"{path}: {STATE} is not laid out as motes writes it ({error})"
        ) from None


def _check_frames(path: Path, frames: np.ndarray) -> None:
    """RecordingError unless the frame numbers are distinct and not negative."""
    if frames.size and frames[0] < 0:
        raise RecordingError(f"{path}: frame {int(frames[0])} is negative")
    repeated = np.flatnonzero(np.diff(frames) == 0)
    if repeated.size:
        raise RecordingError(f"{path}: frame {int(frames[repeated[0]])} is recorded twice")


def _settings(path: Path, text: str | None) -> dict[str, Any]:
    """The settings JSON object; RecordingError when it is not one."""
    if not text:
        return {}
    try:
        settings = json.loads(text)
    except (ValueError, RecursionError) as error:
        raise RecordingError(f"{path}: {SETTINGS} is not JSON: {first_line(error)}") from None
    if not isinstance(settings, dict):
        raise RecordingError(f"{path}: {SETTINGS} is not a JSON object")
    return settings


def _first_count(batches: list[pa.RecordBatch] | None, column: str) -> int:
    """How many items the first frame of ``column`` holds (0 without the entity)."""
    if not batches:
        return 0
    table = _sorted_table(batches)
    if column not in table.column_names:
        return 0
    first = table.column(column).combine_chunks()[0]
    return len(first.as_py() or [])


def _sorted_table(batches: list[pa.RecordBatch]) -> pa.Table:
    table = pa.Table.from_batches(batches)
    order = np.argsort(table.column(FRAME).to_numpy(), kind="stable")
    return table.take(pa.array(order))


def _flat(column: pa.ChunkedArray) -> np.ndarray:
    """Concatenate a column of lists (of lists) into one flat numpy array."""
    array = column.combine_chunks()
    while pa.types.is_list(array.type) or pa.types.is_fixed_size_list(array.type):
        array = array.flatten()
    return array.to_numpy(zero_copy_only=False)


def _timelines(table: pa.Table) -> tuple[np.ndarray, np.ndarray]:
    """The ``frame`` numbers (int64) and ``sim_time`` (s, float64) of a sorted table's rows."""
    frames = table.column(FRAME).to_numpy().astype(np.int64)
    if SIM_TIME in table.column_names:
        nanoseconds = table.column(SIM_TIME).cast(pa.int64()).to_numpy()
    else:
        nanoseconds = np.zeros(len(frames), dtype=np.int64)
    return frames, nanoseconds.astype(np.float64) * 1e-9


def _points(
    batches: list[pa.RecordBatch],
) -> tuple[np.ndarray, np.ndarray, np.ndarray | list[np.ndarray]]:
    table = _sorted_table(batches)
    frames, sim_time = _timelines(table)
    column = table.column("Points3D:positions").combine_chunks()
    points = _flat(table.column("Points3D:positions")).astype(np.float32).reshape(-1, 3)
    lengths = np.diff(column.offsets.to_numpy())
    per_frame: np.ndarray | list[np.ndarray]
    if lengths.size and np.all(lengths == lengths[0]):
        per_frame = points.reshape(len(frames), int(lengths[0]), 3)
    else:
        per_frame = np.split(points, np.cumsum(lengths)[:-1])
    return frames, sim_time, per_frame


def _ids(batches: list[pa.RecordBatch], frames: np.ndarray) -> list[np.ndarray]:
    """Per recorded frame, the ids (int64) beside the points; a frame without any (no particle
    was live: Rerun drops an empty batch) gets none."""
    table = _sorted_table(batches)
    logged = table.column(FRAME).to_numpy().astype(np.int64)
    column = table.column(IDS_FIELD).combine_chunks()
    values = _flat(table.column(IDS_FIELD)).astype(np.int64)
    rows = np.split(values, np.cumsum(np.diff(column.offsets.to_numpy()))[:-1])
    found = dict(zip(logged.tolist(), rows, strict=True))
    empty = np.zeros(0, dtype=np.int64)
    return [found.get(frame, empty) for frame in frames.tolist()]


def _journal(path: Path, batches: list[pa.RecordBatch] | None) -> dict[int, str]:
    """Frame -> journal text; RecordingError when a frame has two or the texts are no texts."""
    if not batches:
        return {}
    frames: list[int] = []
    texts: list[Any] = []
    try:  # batch by batch: chunks logged with other timelines have other schemas
        for batch in batches:
            frames += batch.column(FRAME).to_numpy().astype(np.int64).tolist()
            texts += [_innermost(row) for row in batch.column(JOURNAL_FIELD).to_pylist()]
    except (KeyError, ValueError, pa.ArrowException) as error:
        raise RecordingError(
            f"{path}: {JOURNAL} is not laid out as motes writes it ({error})"
        ) from None
    found: dict[int, str] = {}
    for frame, text in zip(frames, texts, strict=True):
        text = text[0] if isinstance(text, list) and len(text) == 1 else text
        if not isinstance(text, str) or frame in found or frame < 0:
            raise RecordingError(f"{path}: {JOURNAL} at frame {frame} is not one text")
        found[frame] = text
    return found


def _dynamic(batches: list[pa.RecordBatch]) -> tuple[np.ndarray, list[DynamicState]]:
    table = _sorted_table(batches)
    frames = table.column(FRAME).to_numpy().astype(np.int64)
    rows = table.column(DYNAMIC_FIELD).to_pylist()
    states = [DynamicState.unpack(np.asarray(_innermost(row), dtype=np.float64)) for row in rows]
    return frames, states


def _innermost(row: Any) -> Any:
    """The flat list of numbers in one AnyValues cell (a list wrapped in lists)."""
    while isinstance(row, list) and row and isinstance(row[0], list):
        row = row[0]
    return row


def _state(batches: list[pa.RecordBatch], n: int) -> tuple[np.ndarray, ...]:
    table = _sorted_table(batches)
    frames = table.column(FRAME).to_numpy().astype(np.int64)
    packed = _flat(table.column(STATE_FIELD)).astype(np.float64)
    position, velocity, time = unpack_states(packed.reshape(len(frames), -1), n)
    return frames, position, velocity, time
