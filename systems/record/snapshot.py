"""What the simulation thread does for a recorded frame: copy the state into a slot of a ring.

A :class:`Ring` holds a few preallocated :class:`Snapshot` slots. The simulation thread takes a
free one, copies the rows' positions and velocities into it (and, for a changing world, which
particles are live), and hands it to the recorder's worker, which draws and logs it and gives
the slot back. When every slot is in use the simulation waits for one: memory stays bounded,
and a recording is never lossy.
"""

from __future__ import annotations

import queue
from dataclasses import dataclass, field

import numpy as np

from motes.components import Spark
from motes.ecs.contracts import WorldView
from motes.systems.record import layout
from motes.systems.record.contacts import ContactFrame
from motes.systems.record.figure import Figure

SLOT_BYTES = 256 * 2**20
"""The ring holds at most about this many bytes of state (but at least 3 slots)."""
MAX_SLOTS = 8


@dataclass
class Snapshot:
    """One recorded frame: float64 ``position`` (m) and ``velocity`` (m/s) of ``rows`` rows (the
    arrays may be longer), its ``frame`` number and ``time`` (s), whether it is a ``keyframe``
    (its exact state is logged), the :class:`Figure` it is drawn with, and the potential energy
    (J) of the models the kernels leave out. A changing world also fills ``live``, a world with
    a contact solver ``contacts``."""

    position: np.ndarray
    velocity: np.ndarray
    rows: int = 0
    frame: int = 0
    time: float = 0.0
    keyframe: bool = False
    figure: Figure | None = None
    other_energy: float = 0.0
    live: Live | None = None
    contacts: ContactFrame | None = None

    def state(self) -> tuple[np.ndarray, np.ndarray]:
        """Views of the rows' positions and velocities, float64 (rows, 3)."""
        return self.position[: self.rows], self.velocity[: self.rows]

    def exact(self) -> np.ndarray:
        """The exact state as the layout packs it: float64 (6 N + 1,) or (3 + 10 N,)."""
        position, velocity = self.state()
        if self.live is None:
            return layout.pack_state(position, velocity, self.time)
        return self.live.dynamic_state(position, velocity, self.time).pack()


@dataclass
class Live:
    """Which particles a changing world's frame holds: ``order`` (their rows in entity-id
    order), ``ids``, ``born`` (s), ``emitter`` and ``generation`` (all (N,)), ``next_id``."""

    order: np.ndarray
    ids: np.ndarray
    born: np.ndarray
    emitter: np.ndarray
    generation: np.ndarray
    next_id: int = 0

    @classmethod
    def of(cls, world: WorldView) -> Live:
        order = world.live_rows()
        sparks = world.table(Spark)
        slots = sparks.slot_of_row[order]
        made = slots >= 0
        emitter = np.zeros(order.shape[0], dtype=np.int64)
        generation = np.zeros(order.shape[0], dtype=np.int64)
        emitter[made] = sparks.field("emitter")[slots[made]]
        generation[made] = sparks.field("generation")[slots[made]]
        columns = world.columns
        return cls(
            order, columns.entity_ids[order], world.born[order], emitter, generation,
            world.next_id,
        )  # fmt: skip

    def dynamic_state(
        self, position: np.ndarray, velocity: np.ndarray, time: float
    ) -> layout.DynamicState:
        return layout.DynamicState(
            ids=self.ids, position=position[self.order], velocity=velocity[self.order],
            born=self.born, emitter=self.emitter, generation=self.generation,
            next_id=self.next_id, time=time,
        )  # fmt: skip


@dataclass
class Ring:
    """Free slots for snapshots; :meth:`take` waits while none is free."""

    slots: int
    free: queue.Queue[Snapshot] = field(init=False)

    def __post_init__(self) -> None:
        self.free = queue.Queue()
        for _ in range(self.slots):
            self.free.put(Snapshot(np.zeros((0, 3)), np.zeros((0, 3))))

    @classmethod
    def for_rows(cls, rows: int) -> Ring:
        """A ring of as many slots of ``rows`` rows as :data:`SLOT_BYTES` allows (3 to 8)."""
        per_slot = max(48 * rows, 1)
        return cls(int(np.clip(SLOT_BYTES // per_slot, 3, MAX_SLOTS)))

    def take(self, world: WorldView) -> Snapshot:
        """A free slot holding a copy of ``world``'s rows (waiting for one if need be)."""
        slot = self.free.get()
        state = world.columns.state
        rows = state.position.shape[0]
        if slot.position.shape[0] < rows:  # the world grew: this slot grows with it
            slot.position = np.empty((max(rows, 2 * slot.position.shape[0]), 3))
            slot.velocity = np.empty_like(slot.position)
        np.copyto(slot.position[:rows], state.position)
        np.copyto(slot.velocity[:rows], state.velocity)
        slot.rows, slot.frame, slot.time = rows, world.frame, world.time
        return slot

    def give_back(self, slot: Snapshot) -> None:
        slot.figure, slot.live, slot.contacts = None, None, None
        self.free.put(slot)
