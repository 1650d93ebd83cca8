"""Read a motes recording (``.rrd``) back into numpy arrays, through ``rerun.chunk.RrdReader``.

The layout written by :mod:`motes.systems.record.recorder` is documented there and in the README.
A file that is not laid out that way (damaged, crafted, edited) is a :class:`RecordingError`
with a one-line message, never another exception: frames numbered twice or below 0, frames of
different particle counts, a state array of the wrong length or under another name, settings
that are not a JSON object. Rerun's own warnings about the file are not printed.
"""

from __future__ import annotations

import json
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun.chunk as rrc

from motes.ecs.errors import MotesError
from motes.systems.record.layout import (
    FRAME,
    PARTICLES,
    SCENE,
    SETTINGS,
    SIM_TIME,
    SPRINGS,
    STATE,
    STATE_FIELD,
    unpack_states,
)


class RecordingError(MotesError):
    """A file that cannot be read as a motes recording."""


@dataclass
class Recording:
    """The frames of a recording, sorted by frame number (F recorded frames, N particles).

    ``frames``: int64 (F,). ``sim_time``: float64 (F,), s. ``points``: float32 (F, N, 3), m, the
    viewer's positions. ``position`` / ``velocity``: float64 (F, N, 3), the exact state (absent
    from recordings that carry none). ``scene_text``: the static scene TOML, or None.
    ``settings``: the effective settings, or {}. ``state_time``: float64 (F,), s, the exact
    simulated time of each frame (None when not recorded). ``static_text``: every static text
    document, by entity path. ``spring_count``: the segments of the first recorded
    ``/world/springs`` frame (0 when there is none).
    """

    path: str
    frames: np.ndarray
    sim_time: np.ndarray
    points: np.ndarray
    position: np.ndarray | None
    velocity: np.ndarray | None
    scene_text: str | None
    settings: dict[str, Any]
    static_text: dict[str, str] = field(default_factory=dict)
    state_time: np.ndarray | None = None
    spring_count: int = 0

    def exact_state(self, index: int) -> tuple[np.ndarray, np.ndarray]:
        """Positions (m) and velocities (m/s), float64 (N, 3), of the ``index``-th recorded
        frame; :class:`RecordingError` if the recording holds no exact state."""
        if self.position is None or self.velocity is None:
            raise RecordingError(f"{self.path}: holds no exact state ({STATE} is missing)")
        return self.position[index], self.velocity[index]

    def frame_index(self, frame: int) -> int:
        """Index into the arrays of recorded frame number ``frame``; ``KeyError`` if absent."""
        hits = np.flatnonzero(self.frames == frame)
        if not hits.size:
            raise KeyError(f"frame {frame} is not in {self.path}")
        return int(hits[0])


def read_recording(path: str | Path) -> Recording:
    """Load ``path``; :class:`RecordingError` (one line) if it is missing or unreadable."""
    path = Path(path)
    try:
        found = path.is_file()
    except OSError as error:  # a name too long, a directory that cannot be searched
        raise RecordingError(f"{path}: cannot read: {error.strerror or error}") from None
    if not found:
        raise RecordingError(f"{path}: no such recording")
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
            if "TextDocument:text" in batch.schema.names:
                static_text[chunk.entity_path] = batch.column("TextDocument:text")[0].as_py()[0]
        elif FRAME in batch.schema.names:
            per_frame.setdefault(chunk.entity_path, []).append(batch)
    if PARTICLES not in per_frame:
        raise RecordingError(f"{path}: holds no {PARTICLES} frames (not a motes recording?)")
    frames, sim_time, points = _points(per_frame[PARTICLES])
    _check_frames(path, frames)
    position = velocity = state_time = None
    if STATE in per_frame:
        state_frames, position, velocity, state_time = _state(per_frame[STATE], points.shape[1])
        if not np.array_equal(state_frames, frames):
            raise RecordingError(f"{path}: {STATE} and {PARTICLES} hold different frames")
    springs = _first_count(per_frame.get(SPRINGS), "LineStrips3D:strips")
    return Recording(
        str(path), frames, sim_time, points, position, velocity, static_text.get(SCENE),
        _settings(path, static_text.get(SETTINGS)), static_text, state_time, springs,
    )  # fmt: skip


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


def _points(batches: list[pa.RecordBatch]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    table = _sorted_table(batches)
    frames = table.column(FRAME).to_numpy().astype(np.int64)
    if SIM_TIME in table.column_names:
        nanoseconds = table.column(SIM_TIME).cast(pa.int64()).to_numpy()
    else:
        nanoseconds = np.zeros(len(frames), dtype=np.int64)
    column = table.column("Points3D:positions").combine_chunks()
    sizes = np.diff(np.asarray(column.offsets))  # points per frame: all frames the same
    if sizes.size and np.any(sizes != sizes[0]):
        frame = int(frames[np.flatnonzero(sizes != sizes[0])[0]])
        other = int(sizes[sizes != sizes[0]][0])
        raise ValueError(
            f"frame {frame} holds {other} particles, frame {int(frames[0])} {sizes[0]}"
        )
    points = _flat(table.column("Points3D:positions")).astype(np.float32)
    count = len(frames)
    return frames, nanoseconds.astype(np.float64) * 1e-9, points.reshape(count, -1, 3)


def _state(batches: list[pa.RecordBatch], n: int) -> tuple[np.ndarray, ...]:
    table = _sorted_table(batches)
    frames = table.column(FRAME).to_numpy().astype(np.int64)
    packed = _flat(table.column(STATE_FIELD)).astype(np.float64)
    position, velocity, time = unpack_states(packed.reshape(len(frames), -1), n)
    return frames, position, velocity, time
