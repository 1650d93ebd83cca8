"""The layout of a motes recording, defined once: entity paths, timelines and the exact state.

The recorder writes with these names and the reader (:mod:`motes.replay.reader`) reads with
them; ``docs/recording.md`` describes them for users.

Timelines: :data:`FRAME` (sequence: steps taken, 0 is the initial state) and :data:`SIM_TIME`
(duration, s). The exact state of a recorded frame is one float64 array, logged as an
``AnyValues`` field of :data:`STATE`, everything a replay compares and restarts from:

- a world whose particles never change: field :data:`STATE_FIELD`, 6 N + 1 values: the positions
  (N, 3) flattened, the velocities (N, 3) flattened, then the simulated time (s); one array is a
  third cheaper to log than three fields;
- a changing world (lifetimes, emitters): field :data:`DYNAMIC_FIELD`, 3 + 10 N values: N, the
  next entity id, the time (s), then per live particle in id order its id, position (3),
  velocity (3), birth time (s), emitter (the entity that spawned it, 0 for none) and generation
  (0 a spark, 1 a payload's child). Ids are integers below 2^53, exact in float64.
  :data:`IDS` holds the same ids as an ``AnyValues`` ``ids`` int64 array for viewers.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

FORMAT_VERSION = 3
"""The recording format this release writes, in the settings' ``format``: 3 adds the journal
(:data:`JOURNAL`, the changes made from outside the steps); 2 carries the exact state on
keyframes only (frame 0, every ``keyframe_every``-th recorded frame, the last); 1 (no
``format`` key) carried it on every recorded frame. The reader reads all three."""

FRAME = "frame"
SIM_TIME = "sim_time"
MAX_SIM_TIME_S = (2**63 - 1) * 1e-9 * (1.0 - 1e-9)
"""The largest simulated time (s) the ``sim_time`` timeline holds: Rerun stores durations as
int64 nanoseconds (9.22e9 s, 292 years); the margin covers dt summed in floating point."""
MAX_FRAME = 2**63 - 1
"""The largest frame number the ``frame`` timeline (int64) holds."""

SCENE = "/scene"
"""Static ``TextDocument``: the scene's TOML text, as given."""
SETTINGS = "/settings"
"""Static ``TextDocument``: JSON of the effective settings (see ``effective_settings``)."""
WORLD = "/world"
"""Static ``ViewCoordinates``: right-handed, Z up. Everything drawn lives under it."""
PARTICLES = "/world/particles"
"""``Points3D``: one float32 position per live particle in entity-id order."""
IDS = "/world/ids"
"""``AnyValues`` ``ids``: the live particles' entity ids (int64), changing worlds only."""
IDS_FIELD = "ids"
SPRINGS = "/world/springs"
"""``LineStrips3D``: one segment per spring, coloured by strain."""
ANCHOR_POINTS = "/world/anchors/points"
"""Static ``Points3D``: the anchor points."""
ANCHOR_SPRINGS = "/world/anchors/springs"
"""``LineStrips3D``: one segment per anchored spring, coloured by strain."""
EMITTERS = "/world/emitters"
"""Static ``Points3D``: the emitters' positions."""
LIQUID = "/world/liquid"
"""Static ``Boxes3D``: the liquid surface under buoyant particles."""
PLANES = "/world/planes"
"""Static ``Boxes3D``: one thin box per plane of the contact solver."""
RODS = "/world/rods"
CABLES = "/world/cables"
"""``LineStrips3D``: one segment per rod (grey) or cable (green slack, orange taut)."""
TRAILS = "/world/trails"
"""``LineStrips3D``: worlds of gravitating bodies, per recorded frame one segment per body from
its previous recorded position, in its colour; the blueprint shows the last
:data:`~motes.systems.record.blueprint.TRAIL_FRAMES` recorded frames of them."""
FIXED_ENDS = "/world/fixed_ends"
"""Static ``Points3D``: the fixed points that rods and cables hold particles to."""
CONTACT_COUNT = "/contacts/count"
MAX_PENETRATION = "/contacts/max_penetration"
"""``Scalars``: contacts solved in the step, and the deepest overlap left (m)."""
STATE = "/world/state"
STATE_FIELD = "state"
DYNAMIC_FIELD = "dynamic_state"
JOURNAL = "/journal"
"""``AnyValues`` ``journal``: one text per frame at whose boundary the world was changed from
outside its steps, the JSON of that frame's ops (:mod:`motes.replay.journal_codec`), logged
at that frame; nothing for frames without changes."""
JOURNAL_FIELD = "journal"
ENERGY = "/energy"
KINETIC = "/energy/kinetic"
POTENTIAL = "/energy/potential"
TOTAL = "/energy/total"
"""``Scalars``, J."""
LOG = "/log"
"""``TextLog``: warnings (stability, blow-up, interruption)."""


def state_size(count: int) -> int:
    """Length of the packed exact state of ``count`` particles (a world that never changes)."""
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


@dataclass(frozen=True)
class DynamicState:
    """One frame of a changing world: ``ids`` int64 (N,) ascending, ``position`` and
    ``velocity`` float64 (N, 3), ``born`` (N,) s, ``emitter`` and ``generation`` int64 (N,),
    ``next_id`` and ``time`` (s)."""

    ids: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    born: np.ndarray
    emitter: np.ndarray
    generation: np.ndarray
    next_id: int
    time: float

    def pack(self) -> np.ndarray:
        """float64 (3 + 10 N,): see the module docstring."""
        n = self.ids.shape[0]
        columns = [
            self.ids[:, None], self.position, self.velocity, self.born[:, None],
            self.emitter[:, None], self.generation[:, None],
        ]  # fmt: skip
        head = np.array([n, self.next_id, self.time], dtype=np.float64)
        return np.concatenate([head, np.hstack(columns).astype(np.float64).reshape(-1)])

    @classmethod
    def unpack(cls, packed: np.ndarray) -> DynamicState:
        """The inverse of :meth:`pack`; ``ValueError`` if the array is not one."""
        if packed.ndim != 1 or packed.shape[0] < 3:
            raise ValueError(f"a dynamic state has at least 3 values, got shape {packed.shape}")
        n = int(packed[0])
        if packed[0] != n or n < 0 or packed.shape[0] != 3 + 10 * n:
            raise ValueError(f"a dynamic state of {packed[0]} particles has {3 + 10 * max(n, 0)} "
                             f"values, got {packed.shape[0]}")  # fmt: skip
        table = packed[3:].reshape(n, 10)
        return cls(
            ids=table[:, 0].astype(np.int64), position=table[:, 1:4].copy(),
            velocity=table[:, 4:7].copy(), born=table[:, 7].copy(),
            emitter=table[:, 8].astype(np.int64), generation=table[:, 9].astype(np.int64),
            next_id=int(packed[1]), time=float(packed[2]),
        )  # fmt: skip
