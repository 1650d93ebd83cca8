"""The recorder's worker side: draw snapshots with the kernels and log them in chunks.

:class:`FrameWriter` turns each :class:`~motes.systems.record.snapshot.Snapshot` into the rows of
the layers asked for (float32 points, strain-coloured springs, energies, the exact state on
keyframes), written by :mod:`motes.systems.record.kernels` straight into a
:class:`~motes.systems.record.columns.Chunk`, and sends the chunk when it holds
:data:`CHUNK_FRAMES` frames, about :data:`CHUNK_BYTES` bytes, or frames older than
:data:`CHUNK_AGE_S` (so a live viewer lags by a fraction of a second at most).
"""

from __future__ import annotations

import math
import time as clock
from dataclasses import dataclass

import numpy as np
import rerun as rr

from motes.systems.record import layout
from motes.systems.record.columns import (
    COLOURS,
    FLOATS,
    INTEGERS,
    POINTS,
    POSITIONS,
    SCALARS,
    STRIP_COLOURS,
    STRIPS,
    STRIPS_DESCRIPTOR,
    Chunk,
    any_value,
    nanoseconds,
)
from motes.systems.record.contacts import ContactFrame
from motes.systems.record.figure import SegmentSet
from motes.systems.record.kernels import draw_particles, draw_segments
from motes.systems.record.layers import body_colours
from motes.systems.record.snapshot import Snapshot

CHUNK_FRAMES = 256
"""Frames per chunk at most: small frames share a chunk's fixed cost (its framing in the file
and a send) with many others; large ones meet :data:`CHUNK_BYTES` after a few."""
CHUNK_BYTES = 4 * 2**20
"""Bytes per chunk at most (one frame more than fits is never held back): Rerun's cost per
frame grows again with chunks of several megabytes (docs/recording.md)."""
CHUNK_AGE_S = 0.25
"""A chunk whose first frame was drawn this long ago (wall time, s) is sent as it is."""

LAYERS = ("points", "springs", "energy", "state")
"""What a recording can hold; ``state`` (the exact state at keyframes) is always recorded."""


@dataclass(frozen=True)
class Strain:
    """How link colours are scaled: full red (tension) or blue (compression) from a relative
    strain of ``full`` on (> 0)."""

    full: float


class FrameWriter:
    """Draws and logs snapshots on ``stream``: the ``layers`` of :data:`LAYERS` asked for, and
    with ``trails`` the gravitating bodies' trails."""

    def __init__(
        self, stream: rr.RecordingStream, layers: frozenset[str], strain: Strain,
        trails: bool = False,
    ) -> None:  # fmt: skip
        self.stream = stream
        self.trails = trails  # draw the gravitating bodies' trails (the recorder decides)
        self.layers = layers
        self.strain = strain
        self.chunk = Chunk()
        self.started = 0.0  # wall time of the chunk's first frame
        self.frames_written = 0
        self.bounds = np.array([[np.inf] * 3, [-np.inf] * 3])
        """Lower and upper corner (m) of every particle drawn so far, float64 (2, 3)."""
        self._scratch: dict[str, np.ndarray] = {}  # for layers drawn but not logged
        self._bodies: np.ndarray | None = None  # the bodies' last recorded positions, (B, 3)

    def scratch(self, name: str, shape: tuple[int, ...], dtype: type) -> np.ndarray:
        """A reused buffer for values computed but not logged (never handed to Rerun)."""
        count = int(np.prod(shape))
        buffer = self._scratch.get(name)
        if buffer is None or buffer.shape[0] < count:
            buffer = self._scratch[name] = np.empty(max(count, 1), dtype=dtype)
        return buffer[:count].reshape(shape)

    def write(self, snapshot: Snapshot, keyframe_only: bool = False) -> None:
        """Add ``snapshot``'s rows to the chunk (only its exact state with ``keyframe_only``)
        and send the chunk if it is full or old."""
        ns = nanoseconds(snapshot.time)
        if snapshot.keyframe or keyframe_only:
            self._state(snapshot, ns)
        if not keyframe_only:
            self._picture(snapshot, ns)
            if self.chunk.frames == 0:
                self.started = clock.perf_counter()
            self.chunk.frames += 1
            self.frames_written += 1
        chunk = self.chunk
        full = chunk.frames >= CHUNK_FRAMES or chunk.nbytes >= CHUNK_BYTES
        if full or (chunk.frames and clock.perf_counter() - self.started >= CHUNK_AGE_S):
            self.flush()

    def flush(self) -> None:
        """Send whatever the chunk holds."""
        if self.chunk.entities:
            self.chunk.send(self.stream)
        self.chunk.frames = 0

    def _picture(self, snapshot: Snapshot, ns: int) -> None:
        figure = snapshot.figure
        assert figure is not None  # the recorder sets it on every snapshot
        position, velocity = snapshot.state()
        live = snapshot.live
        order = figure.order if live is None else live.order
        frame, count = snapshot.frame, order.shape[0]
        expect = CHUNK_FRAMES * count
        if "points" in self.layers:
            points = self.chunk.row(
                layout.PARTICLES, frame, ns, {POSITIONS: (POINTS, count, expect)}
            )
            drawn = points[POSITIONS]
        else:
            drawn = self.scratch("points", (count, 3), np.float32)
        kinetic, potential = draw_particles(
            position, velocity, figure.mass, order, figure.gravity, drawn, self.bounds
        )
        if live is not None and "points" in self.layers and count:
            ids = any_value(layout.IDS_FIELD)
            row = self.chunk.row(layout.IDS, frame, ns, {ids: (INTEGERS, count, expect)})
            row[ids][:] = live.ids
        if self.trails and live is None and figure.bodies.size:
            self._trails(position[figure.bodies], frame, ns)
        potential += self._segments(layout.SPRINGS, figure.springs, position, frame, ns)
        potential += self._segments(layout.ANCHOR_SPRINGS, figure.anchors, position, frame, ns)
        potential += snapshot.other_energy
        if "energy" in self.layers:
            self._energies(frame, ns, kinetic, potential)
        if snapshot.contacts is not None:
            self._contacts(snapshot.contacts, frame, ns)

    def _trails(self, bodies: np.ndarray, frame: int, ns: int) -> None:
        """One segment per body (float64 (B, 3) positions, m) from where it was at the previous
        recorded frame, in its colour; none on the first frame or after the bodies changed."""
        last = self._bodies
        self._bodies = bodies.copy()
        count = bodies.shape[0]
        if last is None or last.shape[0] != count:
            return
        parts = {STRIPS_DESCRIPTOR: (STRIPS, count, CHUNK_FRAMES * count),
                 STRIP_COLOURS: (COLOURS, count, CHUNK_FRAMES * count)}  # fmt: skip
        row = self.chunk.row(layout.TRAILS, frame, ns, parts)
        pairs = row[STRIPS_DESCRIPTOR].reshape(count, 2, 3)
        pairs[:, 0], pairs[:, 1] = last, bodies
        row[STRIP_COLOURS][:] = body_colours(count)

    def _contacts(self, contacts: ContactFrame, frame: int, ns: int) -> None:
        """Log the constraint solver's figures and links (a few small rows a frame, so logged
        at once rather than through the chunk)."""
        stream = self.stream
        stream.set_time(layout.FRAME, sequence=frame)
        stream.set_time(layout.SIM_TIME, duration=np.timedelta64(ns, "ns"))
        contacts.log(stream)

    def _energies(self, frame: int, ns: int, kinetic: float, potential: float) -> None:
        """The three energies (J); one that overflowed float64 (a state float32 holds can
        still have an energy beyond it) is left out of its frame, never logged as inf."""
        total = kinetic + potential
        for path, value in ((layout.KINETIC, kinetic), (layout.POTENTIAL, potential),
                            (layout.TOTAL, total)):  # fmt: skip
            if math.isfinite(value):
                row = self.chunk.row(path, frame, ns, {SCALARS: (FLOATS, 1, CHUNK_FRAMES)})
                row[SCALARS][0] = value

    def _segments(
        self, path: str, segments: SegmentSet, position: np.ndarray, frame: int, ns: int
    ) -> float:
        """Draw ``segments`` into the chunk (if springs are recorded); their energy, J."""
        count = segments.count
        if not count:
            return 0.0
        if "springs" in self.layers:
            expect = CHUNK_FRAMES * count
            parts = {
                STRIPS_DESCRIPTOR: (STRIPS, count, expect),
                STRIP_COLOURS: (COLOURS, count, expect),
            }
            row = self.chunk.row(path, frame, ns, parts)
            pairs = row[STRIPS_DESCRIPTOR].reshape(count, 2, 3)
            colours = row[STRIP_COLOURS]
        else:
            pairs = self.scratch("pairs", (count, 2, 3), np.float32)
            colours = self.scratch("colours", (count,), np.uint32)
        per_full = 1.0 / self.strain.full
        return float(draw_segments(position, segments.arrays(), per_full, pairs, colours))

    def _state(self, snapshot: Snapshot, ns: int) -> None:
        exact = snapshot.exact()
        name = layout.STATE_FIELD if snapshot.live is None else layout.DYNAMIC_FIELD
        descriptor = any_value(name)
        row = self.chunk.row(
            layout.STATE, snapshot.frame, ns, {descriptor: (FLOATS, exact.shape[0], exact.shape[0])}
        )
        row[descriptor][:] = exact
