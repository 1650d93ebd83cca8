"""The recording system: logs every k-th frame of a world to a Rerun recording stream.

Layout of a motes recording (timelines ``frame``, a sequence: steps taken, 0 = initial state, and
``sim_time``, a duration in s):

- ``/scene`` (static): the scene file's TOML text, so a recording says what produced it.
- ``/settings`` (static): JSON of the effective settings (integrator, dt, frames, record_every,
  overrides given on the command line).
- ``/world/particles``: ``Points3D``, one position per particle in scene order (float32, m).
- ``/world/state``: ``AnyValues`` ``position`` and ``velocity``, the exact float64 state flattened
  from shape (N, 3), so a replay can compare bit for bit and restart from any recorded frame.
"""

from __future__ import annotations

import json
from typing import Any

import numpy as np
import rerun as rr

from ecs.schedule import Stage
from ecs.world import World

PARTICLES = "/world/particles"
STATE = "/world/state"
SCENE = "/scene"
SETTINGS = "/settings"


class RerunRecorder:
    """Record stage system: log frame 0 (via :meth:`begin`) and every ``every``-th frame after."""

    name = "rerun-recorder"
    stage = Stage.RECORD
    order = 0

    def __init__(self, stream: rr.RecordingStream, every: int = 1) -> None:
        if every < 1:
            raise ValueError(f"record every must be >= 1, got {every}")
        self.stream = stream
        self.every = every
        self.frames_logged = 0

    def begin(self, world: World, scene_text: str, settings: dict[str, Any]) -> None:
        """Log the static scene and settings, then the current state as a frame."""
        self.stream.log(SCENE, rr.TextDocument(scene_text, media_type="text/plain"), static=True)
        settings_json = json.dumps(settings, sort_keys=True)
        self.stream.log(
            SETTINGS, rr.TextDocument(settings_json, media_type="text/plain"), static=True
        )
        self.stream.log("/world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self.log_frame(world)

    def observe(self, world: World) -> None:
        if world.frame % self.every == 0:
            self.log_frame(world)

    def log_frame(self, world: World) -> None:
        """Log the world's current state at its frame and time."""
        state = world.columns.state
        stream = self.stream
        stream.set_time("frame", sequence=world.frame)
        stream.set_time("sim_time", duration=world.time)
        # float32 arrays are logged without a copy; astype makes a fresh one, so later steps
        # cannot change what was recorded.
        stream.log(PARTICLES, rr.Points3D(state.position.astype(np.float32)))
        stream.log(
            STATE,
            rr.AnyValues(
                position=state.position.ravel().copy(), velocity=state.velocity.ravel().copy()
            ),
        )
        self.frames_logged += 1
