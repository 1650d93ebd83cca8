"""Frames gathered into Rerun chunks: one ``send_columns`` call per entity for several frames.

Logging a frame at a time costs Rerun a chunk per entity per frame; a chunk of several frames
shares that cost, while a chunk of several megabytes costs more per frame again (see
docs/recording.md). :class:`Chunk` holds, per entity, the rows of the frames gathered so far in
flat buffers that the recorder's kernels write into directly, and hands them to Rerun as Arrow
arrays without a copy.

Rerun keeps the arrays it is given until it has written them, so a buffer, once sent, is never
written again while Rerun holds it: every chunk takes buffers from a :class:`Recycler`, which
hands a buffer out again only once nothing but itself refers to it.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from itertools import accumulate
from typing import Any

import numpy as np
import pyarrow as pa
import rerun as rr
from rerun._baseclasses import ComponentDescriptor
from rerun.components import LineStrip3DBatch, Position3DBatch

from motes.systems.record import layout

POINT = Position3DBatch([(0.0, 0.0, 0.0)]).as_arrow_array().type
"""Arrow type of one ``Points3D`` position: fixed_size_list<float32>[3]."""
STRIP = LineStrip3DBatch([[(0.0, 0.0, 0.0), (1.0, 1.0, 1.0)]]).as_arrow_array().type
"""Arrow type of one ``LineStrips3D`` strip: list<fixed_size_list<float32>[3]>."""


@dataclass(frozen=True)
class Kind:
    """How one component's values are stored: numpy ``dtype``, ``width`` values per item (3 for
    a point, 6 for a two-point strip) and how an item becomes Arrow (``as_items``)."""

    dtype: Any
    width: int
    as_items: str  # "flat" | "points" | "strips"


FLOATS = Kind(np.float64, 1, "flat")
INTEGERS = Kind(np.int64, 1, "flat")
COLOURS = Kind(np.uint32, 1, "flat")
POINTS = Kind(np.float32, 3, "points")
STRIPS = Kind(np.float32, 6, "strips")

POSITIONS = rr.Points3D.descriptor_positions()
STRIPS_DESCRIPTOR = rr.LineStrips3D.descriptor_strips()
STRIP_COLOURS = rr.LineStrips3D.descriptor_colors()
SCALARS = rr.Scalars.descriptor_scalars()


def any_value(name: str) -> ComponentDescriptor:
    """The descriptor ``rr.AnyValues(name=...)`` logs under (no archetype, no component type)."""
    return ComponentDescriptor(name)


class Recycler:
    """Buffers handed to Rerun, taken again only once nothing else refers to them (at most
    ``keep_bytes`` of them are kept: the resident memory the recorder holds on to).

    Rerun releases an array it was given when it has written it; until then its reference keeps
    the buffer's count up, so a buffer whose only reference is this pool's is free for a new
    chunk. Reusing memory spares the zeroing of fresh pages (docs/speed.md has what it saves).
    """

    def __init__(self, keep_bytes: int = 64 * 2**20) -> None:
        self.keep_bytes = keep_bytes
        self.buffers: list[np.ndarray] = []

    def take(self, count: int, dtype: Any) -> np.ndarray:
        """A writable array of ``count`` ``dtype`` values: a free buffer's, else a new one."""
        dtype = np.dtype(dtype)
        buffers = self.buffers
        for i in range(len(buffers)):
            fits = buffers[i].dtype == dtype and buffers[i].shape[0] >= count
            # Two references mean free: this list's and getrefcount's own argument.
            if fits and sys.getrefcount(buffers[i]) == 2:
                buffer = buffers.pop(i)
                buffers.append(buffer)  # the most recently used last
                return buffer[:count]
        buffer = np.empty(max(count, 1), dtype=dtype)
        self.buffers.append(buffer)
        held = sum(b.nbytes for b in self.buffers)
        while held > self.keep_bytes and len(self.buffers) > 1:  # forget the least recent
            held -= self.buffers.pop(0).nbytes
        return buffer[:count]


BUFFERS = Recycler()


def fresh(count: int, dtype: Any) -> np.ndarray:
    """A writable array of ``count`` ``dtype`` values that no one else refers to."""
    return BUFFERS.take(count, dtype)


HINT_BYTES = 8 * 2**20
"""A component's buffer starts at most this large (it grows if a chunk needs more)."""


class Values:
    """One component's values over the rows of a chunk: a flat buffer and each row's length."""

    def __init__(self, kind: Kind, capacity: int) -> None:
        """``capacity``: the items the chunk is expected to hold (a hint, within 8 MB)."""
        self.kind = kind
        item = kind.width * np.dtype(kind.dtype).itemsize
        self.buffer = fresh(min(capacity, max(1, HINT_BYTES // item)) * kind.width, kind.dtype)
        self.used = 0  # values written
        self.lengths: list[int] = []  # items per row

    def reserve(self, items: int) -> np.ndarray:
        """The next row's ``items`` items to write into: (items,) or (items, width) values."""
        width = self.kind.width
        need = self.used + items * width
        if need > self.buffer.shape[0]:  # beyond the hint: a bigger buffer, the rows copied
            grown = fresh(max(need, 2 * self.buffer.shape[0]), self.kind.dtype)
            grown[: self.used] = self.buffer[: self.used]
            self.buffer = grown
        view = self.buffer[self.used : need]
        self.used = need
        self.lengths.append(items)
        return view if width == 1 else view.reshape(items, width)

    def arrow(self) -> pa.Array:
        """The rows as a list array of items (no copy of the values)."""
        flat = pa.array(self.buffer[: self.used])
        if self.kind.as_items == "points":
            flat = pa.FixedSizeListArray.from_arrays(flat, type=POINT)
        elif self.kind.as_items == "strips":
            points = pa.FixedSizeListArray.from_arrays(flat, type=STRIP.value_type)
            offsets = np.arange(0, 2 * (self.used // 6) + 1, 2, dtype=np.int32)
            flat = pa.ListArray.from_arrays(pa.array(offsets), points, type=STRIP)
        offsets = pa.array(list(accumulate(self.lengths, initial=0)), pa.int32())
        return pa.ListArray.from_arrays(offsets, flat)


@dataclass
class Entity:
    """The rows one entity has in a chunk: their frames, times and component values."""

    path: str
    frames: list[int] = field(default_factory=list)
    nanoseconds: list[int] = field(default_factory=list)
    values: dict[ComponentDescriptor, Values] = field(default_factory=dict)


class _Ready:
    """A column ``send_columns`` takes as it is: a descriptor and a ready Arrow array."""

    def __init__(self, name: Any, array: pa.Array) -> None:
        self.name, self.array = name, array

    def timeline_name(self) -> str:
        return str(self.name)

    def component_descriptor(self) -> Any:
        return self.name

    def as_arrow_array(self) -> pa.Array:
        return self.array


class Chunk:
    """Rows of several frames for several entities, sent to Rerun in one call per entity."""

    def __init__(self) -> None:
        self.entities: dict[str, Entity] = {}
        self.frames = 0
        self.nbytes = 0

    def row(
        self, path: str, frame: int, nanoseconds: int, parts: dict[Any, tuple[Kind, int, int]]
    ) -> dict[Any, np.ndarray]:
        """Start a row of ``path`` at ``frame``; ``parts`` maps each component to (kind, items
        now, items per row expected): the buffers to write the row into, by component."""
        entity = self.entities.get(path)
        if entity is None:
            entity = self.entities[path] = Entity(path)
        entity.frames.append(frame)
        entity.nanoseconds.append(nanoseconds)
        views = {}
        for descriptor, (kind, items, expected) in parts.items():
            values = entity.values.get(descriptor)
            if values is None:
                values = entity.values[descriptor] = Values(kind, expected)
            views[descriptor] = values.reserve(items)
            self.nbytes += items * kind.width * np.dtype(kind.dtype).itemsize
        return views

    def send(self, stream: rr.RecordingStream) -> None:
        """Hand every entity's rows to ``stream``; the chunk is then empty (fresh buffers)."""
        for entity in self.entities.values():
            times = [
                _Ready(layout.FRAME, pa.array(entity.frames, pa.int64())),
                _Ready(layout.SIM_TIME, pa.array(entity.nanoseconds, pa.duration("ns"))),
            ]
            columns: list[Any] = [_Ready(d, v.arrow()) for d, v in entity.values.items()]
            rr.send_columns(
                entity.path, indexes=times, columns=columns, recording=stream, strict=True
            )
        self.entities = {}
        self.frames = 0
        self.nbytes = 0


def nanoseconds(time: float) -> int:
    """``time`` (s) as whole nanoseconds, rounded as ``set_time(duration=...)`` rounds."""
    return round(1e9 * float(time))
