"""The layout of a motes recording, defined once: entity paths, timelines and the exact state.

The recorder writes with these names and the reader (:mod:`motes.ecs.replay.reader`) reads with
them; ``docs/recording.md`` describes them for users.

Timelines: :data:`FRAME` (sequence: steps taken, 0 is the initial state) and :data:`SIM_TIME`
(duration, s). The exact state of a recorded frame is one float64 array of 6 N + 1 values: the
positions (N, 3) flattened, the velocities (N, 3) flattened, then the simulated time (s), logged
as the ``AnyValues`` field :data:`STATE_FIELD` of :data:`STATE`; one array is a third cheaper to
log than three fields, and it is everything a replay compares and restarts from.
"""

from __future__ import annotations

import numpy as np

FRAME = "frame"
SIM_TIME = "sim_time"
MAX_SIM_TIME_S = (2**63 - 1) * 1e-9 * (1.0 - 1e-9)
"""The largest simulated time (s) the ``sim_time`` timeline holds: Rerun stores durations as
int64 nanoseconds (9.22e9 s, 292 years); the margin covers dt summed in floating point."""
MAX_FRAME = 2**63 - 1
"""The largest frame number the ``frame`` timeline (int64) holds."""
FLOAT32_MAX = float(np.finfo(np.float32).max)
"""The largest magnitude the float32 geometry of a recording holds (points, segments, radii)."""

SCENE = "/scene"
"""Static ``TextDocument``: the scene's TOML text, as given."""
SETTINGS = "/settings"
"""Static ``TextDocument``: JSON of the effective settings (see ``effective_settings``)."""
WORLD = "/world"
"""Static ``ViewCoordinates``: right-handed, Z up. Everything drawn lives under it."""
PARTICLES = "/world/particles"
"""``Points3D``: one float32 position per particle in row order; static radii and colours."""
SPRINGS = "/world/springs"
"""``LineStrips3D``: one segment per spring, coloured by strain."""
ANCHOR_POINTS = "/world/anchors/points"
"""Static ``Points3D``: the anchor points."""
ANCHOR_SPRINGS = "/world/anchors/springs"
"""``LineStrips3D``: one segment per anchored spring, coloured by strain."""
LIQUID = "/world/liquid"
"""Static ``Boxes3D``: the liquid surface under buoyant particles."""
STATE = "/world/state"
STATE_FIELD = "state"
ENERGY = "/energy"
KINETIC = "/energy/kinetic"
POTENTIAL = "/energy/potential"
TOTAL = "/energy/total"
"""``Scalars``, J."""
LOG = "/log"
"""``TextLog``: warnings (stability, blow-up, interruption)."""


def state_size(count: int) -> int:
    """Length of the packed exact state of ``count`` particles."""
    return 6 * count + 1


def pack_state(position: np.ndarray, velocity: np.ndarray, time: float) -> np.ndarray:
    """One frame's exact state, float64 (6 N + 1,), from (N, 3) positions (m) and velocities
    (m/s) and the simulated time (s); a new array."""
    n = position.shape[0]
    packed = np.empty(state_size(n))
    packed[: 3 * n] = position.reshape(-1)
    packed[3 * n : 6 * n] = velocity.reshape(-1)
    packed[-1] = time
    return packed


def unpack_states(packed: np.ndarray, count: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Positions and velocities, float64 (F, N, 3), and times (F,) of F packed states (F, 6N+1).

    ``ValueError`` when the array does not hold F states of ``count`` particles.
    """
    frames = packed.shape[0]
    if packed.ndim != 2 or packed.shape[1] != state_size(count):
        raise ValueError(
            f"expected {frames} states of {state_size(count)} values ({count} particles), "
            f"got shape {packed.shape}"
        )
    position = packed[:, : 3 * count].reshape(frames, count, 3)
    velocity = packed[:, 3 * count : 6 * count].reshape(frames, count, 3)
    return position, velocity, packed[:, -1].copy()
