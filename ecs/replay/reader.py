"""Read a motes recording (``.rrd``) back into numpy arrays, through ``rerun.chunk.RrdReader``.

The layout written by :mod:`motes.systems.record.recorder` is documented there and in the README.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import rerun.chunk as rrc

from motes.ecs.errors import MotesError
from motes.systems.record.layout import (
    DYNAMIC_FIELD,
    FRAME,
    PARTICLES,
    SCENE,
    SETTINGS,
    SIM_TIME,
    STATE,
    STATE_FIELD,
    DynamicState,
    unpack_states,
)


class RecordingError(MotesError):
    """A file that cannot be read as a motes recording."""


@dataclass
class Recording:
    """The frames of a recording, sorted by frame number (F recorded frames, N particles).

    ``frames``: int64 (F,). ``sim_time``: float64 (F,), s. ``points``: float32, m, the viewer's
    positions: (F, N, 3) for a world that never changes, else a list of (N_f, 3) arrays.
    ``position`` / ``velocity``: float64 (F, N, 3), the exact state of a world that never
    changes (absent from recordings that carry none); ``dynamic``: per frame, the exact state of
    a changing world (see :class:`~motes.systems.record.layout.DynamicState`), else None.
    ``scene_text``: the static scene TOML, or None. ``settings``: the effective settings, or {}.
    ``state_time``: float64 (F,), s, the exact simulated time of each frame (None when not
    recorded). ``static_text``: every static text document, by entity path.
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
    if not path.is_file():
        raise RecordingError(f"{path}: no such recording")
    try:
        chunks = list(rrc.RrdReader(path).stream())
    except Exception as error:  # the reader raises several types for damaged files
        raise RecordingError(f"{path}: cannot read as a Rerun recording: {error}") from None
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
    try:
        frames, sim_time, points = _points(per_frame[PARTICLES])
    except (KeyError, ValueError, pa.ArrowException) as error:
        raise RecordingError(
            f"{path}: {PARTICLES} is not laid out as motes writes it ({error})"
        ) from None
    position = velocity = state_time = dynamic = None
    if STATE in per_frame:
        try:
            if DYNAMIC_FIELD in per_frame[STATE][0].schema.names:
                state_frames, dynamic = _dynamic(per_frame[STATE])
                state_time = np.array([d.time for d in dynamic])
            else:
                count = points.shape[1] if isinstance(points, np.ndarray) else -1
                state_frames, position, velocity, state_time = _state(per_frame[STATE], count)
        except (KeyError, ValueError, pa.ArrowException) as error:
            raise RecordingError(
                f"{path}: {STATE} is not laid out as motes writes it ({error})"
            ) from None
        if not np.array_equal(state_frames, frames):
            raise RecordingError(f"{path}: {STATE} and {PARTICLES} hold different frames")
    settings_text = static_text.get(SETTINGS)
    settings = json.loads(settings_text) if settings_text else {}
    return Recording(
        str(path), frames, sim_time, points, position, velocity, static_text.get(SCENE), settings,
        static_text, state_time, dynamic,
    )  # fmt: skip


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


def _points(
    batches: list[pa.RecordBatch],
) -> tuple[np.ndarray, np.ndarray, np.ndarray | list[np.ndarray]]:
    table = _sorted_table(batches)
    frames = table.column(FRAME).to_numpy().astype(np.int64)
    if SIM_TIME in table.column_names:
        nanoseconds = table.column(SIM_TIME).cast(pa.int64()).to_numpy()
    else:
        nanoseconds = np.zeros(len(frames), dtype=np.int64)
    column = table.column("Points3D:positions").combine_chunks()
    points = _flat(table.column("Points3D:positions")).astype(np.float32).reshape(-1, 3)
    lengths = np.diff(column.offsets.to_numpy())
    per_frame: np.ndarray | list[np.ndarray]
    if lengths.size and np.all(lengths == lengths[0]):
        per_frame = points.reshape(len(frames), int(lengths[0]), 3)
    else:
        per_frame = np.split(points, np.cumsum(lengths)[:-1])
    return frames, nanoseconds.astype(np.float64) * 1e-9, per_frame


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
