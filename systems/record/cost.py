"""What each layer of a recording costs, measured on the world as it is: bytes and CPU time.

The bytes are those the layer hands Rerun per recorded frame (before Rerun's LZ4, which gains
little on float data); the time is the CPU time (all threads of the process) of drawing and
logging a few frames of the current state to an in-memory recording, Rerun's encoding included.
The exact state is logged on one recorded frame in ``keyframe_every``, so its share per frame is
its cost on a keyframe divided by that.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import rerun as rr

from motes.ecs.contracts import WorldView
from motes.systems.record.figure import Figure
from motes.systems.record.layers import strain_scale
from motes.systems.record.snapshot import Live, Ring
from motes.systems.record.writer import LAYERS, FrameWriter, Strain

FRAMES = 10
"""Frames logged per layer to time it: one chunk's worth (writer.CHUNK_FRAMES)."""


@dataclass(frozen=True)
class LayerCost:
    """One layer's bytes (B) and CPU time (s) per recorded frame; ``per_keyframe``: the state's
    bytes on each keyframe (0 for the other layers)."""

    layer: str
    bytes: float
    seconds: float
    per_keyframe: float = 0.0


def layer_costs(world: WorldView, keyframe_every: int, changing: bool = False) -> list[LayerCost]:
    """Measure every layer of :data:`LAYERS` on ``world``'s current state (it is not stepped)."""
    figure = Figure.of(world)
    ring = Ring(1)
    snapshot = ring.take(world)
    snapshot.figure = figure
    snapshot.live = Live.of(world) if changing else None
    strain = Strain(strain_scale(world, figure))
    costs = []
    for layer in LAYERS:
        stream = rr.RecordingStream("motes-cost")
        memory = stream.memory_recording()
        writer = FrameWriter(stream, frozenset({layer}), strain)
        snapshot.keyframe = layer == "state"
        writer.write(snapshot, keyframe_only=layer == "state")  # loads the kernels: not timed
        nbytes = writer.chunk.nbytes
        writer.flush()
        stream.flush()
        started = time.process_time()
        for frame in range(1, FRAMES + 1):
            snapshot.frame = frame
            writer.write(snapshot, keyframe_only=layer == "state")
        writer.flush()
        stream.flush()
        seconds = (time.process_time() - started) / FRAMES
        memory.drain_as_bytes()
        stream.disconnect()
        if layer == "state":
            costs.append(
                LayerCost(layer, nbytes / keyframe_every, seconds / keyframe_every, nbytes)
            )
        else:
            costs.append(LayerCost(layer, float(nbytes), seconds))
    return costs
