"""The recording system: logs frame 0 and every k-th frame of a world to a Rerun stream, in the
layout of :mod:`motes.systems.record.layout`.

Logging runs on a worker thread fed with copies of the state, so it overlaps the simulation on a
second core; a bounded queue makes the simulation wait rather than pile up snapshots. While a
recorder runs, the kernels of the thread that began it use one thread fewer (results do not
depend on the thread count), so that the simulation and the logging do not fight over the cores;
:meth:`RerunRecorder.close` gives the thread count back.
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import rerun as rr

from motes.components import Anchor, Emitter, Lifetime, Spark
from motes.ecs.schedule import Stage
from motes.ecs.world import World
from motes.systems.record import layout
from motes.systems.record.contacts import ContactFrame, ContactLayer
from motes.systems.record.layers import Layers, log_frame_layers, log_static


class RerunRecorder:
    """Record stage system. Call :meth:`begin` once, then step the world, then :meth:`close`."""

    name = "rerun-recorder"
    stage = Stage.RECORD
    order = 0

    def __init__(self, stream: rr.RecordingStream, every: int = 1, queue_size: int = 8) -> None:
        if every < 1:
            raise ValueError(f"record every must be >= 1, got {every}")
        self.stream = stream
        self.every = every
        self.frames_logged = 0
        self._jobs: queue.Queue[Callable[[], None] | None] = queue.Queue(maxsize=queue_size)
        self._error: BaseException | None = None
        self._worker: threading.Thread | None = None
        self._layers: Layers | None = None
        self._versions: tuple[int, ...] = ()
        self.dynamic = False
        self._contacts: ContactLayer | None = None
        self._contacts_version = -1
        self._threads: int | None = None  # the thread count to give back on close

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def begin(self, world: World, scene_text: str, settings: dict[str, Any]) -> None:
        """Log the static scene, settings and geometry, then the current state as a frame.

        A world with lifetimes or emitters is recorded as a changing one: the live particles'
        ids beside their positions, and the dynamic exact state (see
        :mod:`motes.systems.record.layout`).
        """
        stream = self.stream
        stream.log(layout.SCENE, rr.TextDocument(scene_text, media_type="text/plain"), static=True)
        text = json.dumps(settings, sort_keys=True)
        stream.log(layout.SETTINGS, rr.TextDocument(text, media_type="text/plain"), static=True)
        world.columns  # noqa: B018  (builds the world, which calls rebuild() on its systems)
        self.dynamic = world.table(Lifetime).count > 0 or bool(world.query(Emitter))
        if self._layers is None:  # not added to the world: draw it as it is now
            self.rebuild(world)
        # numba's thread count belongs to the calling thread; close() gives it back.
        self._threads = numba.get_num_threads()
        numba.set_num_threads(max(1, self._threads - 1))
        self._worker = threading.Thread(target=self._work, name="motes-recorder", daemon=True)
        self._worker.start()
        self.log_frame(world)

    def rebuild(self, world: World) -> None:
        """Refresh what is drawn after the world's model changed (called by the world)."""
        self._layers = Layers.of(world)
        self._versions = _versions(world)
        log_static(self.stream, world, self._layers, self.dynamic)
        self._contacts, self._contacts_version = ContactLayer.of(world), world.version
        if self._contacts is not None:
            self._contacts.log_static(self.stream, world)

    def observe(self, world: World) -> None:
        if world.frame % self.every == 0:
            self.log_frame(world)

    def log_frame(self, world: World) -> None:
        """Copy what the frame shows (the rows' state, the energies, the live particles' order)
        and queue the logging of it at the world's frame and time."""
        if _versions(world) != self._versions:  # springs or anchors came or went
            self._layers, self._versions = Layers.of(world), _versions(world)
        columns = world.columns
        state = columns.state
        frame, time = world.frame, world.time
        position, velocity = state.position.copy(), state.velocity.copy()
        order = world.live_rows()
        mass = np.where(columns.inverse_mass > 0, columns.mass, 0.0)
        kinetic = 0.5 * float(np.dot(mass, (velocity * velocity).sum(axis=1)))
        potential = world.potential_energy()
        exact = self._dynamic_state(world, order, position, velocity) if self.dynamic else None
        layers = self._layers
        assert layers is not None  # begin() or the world's rebuild drew them
        if self._contacts is not None and world.version != self._contacts_version:
            # rows of rod and cable ends may have moved
            self._contacts, self._contacts_version = ContactLayer.of(world), world.version
        contacts = self._contacts.snapshot(position) if self._contacts is not None else None
        self._submit(
            lambda: self._write(frame, time, position, velocity, order, layers, kinetic,
                                potential, exact, contacts)
        )  # fmt: skip
        self.frames_logged += 1

    def _dynamic_state(
        self, world: World, order: np.ndarray, position: np.ndarray, velocity: np.ndarray
    ) -> layout.DynamicState:
        sparks = world.table(Spark)
        slots = sparks.slot_of_row[order]
        made = slots >= 0
        emitter = np.zeros(order.shape[0], dtype=np.int64)
        generation = np.zeros(order.shape[0], dtype=np.int64)
        emitter[made] = sparks.field("emitter")[slots[made]]
        generation[made] = sparks.field("generation")[slots[made]]
        return layout.DynamicState(
            ids=world.columns.entity_ids[order].copy(), position=position[order],
            velocity=velocity[order], born=world.born[order].copy(), emitter=emitter,
            generation=generation, next_id=world.next_id, time=world.time,
        )  # fmt: skip

    def warn(self, text: str, level: str = "WARN") -> None:
        """Queue a ``TextLog`` line at the latest frame logged."""
        self._submit(lambda: self.stream.log(layout.LOG, rr.TextLog(text, level=level)))

    def close(self) -> None:
        """Wait for every queued frame to be logged, give back the thread count taken by
        :meth:`begin`, and re-raise a worker error."""
        if self._worker is not None:
            self._jobs.put(None)
            self._worker.join()
            self._worker = None
        if self._threads is not None:
            numba.set_num_threads(self._threads)
            self._threads = None
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    def _submit(self, job: Callable[[], None]) -> None:
        if self._error is not None:
            self.close()
        if self._worker is None:
            job()
        else:
            self._jobs.put(job)

    def _work(self) -> None:
        while (job := self._jobs.get()) is not None:
            if self._error is None:
                try:
                    job()
                except BaseException as error:  # handed to the simulating thread
                    self._error = error

    def _write(
        self,
        frame: int,
        time: float,
        position: np.ndarray,
        velocity: np.ndarray,
        order: np.ndarray,
        layers: Layers,
        kinetic: float,
        potential: float,
        exact: layout.DynamicState | None,
        contacts: ContactFrame | None = None,
    ) -> None:
        stream = self.stream
        stream.set_time(layout.FRAME, sequence=frame)
        stream.set_time(layout.SIM_TIME, duration=time)
        log_frame_layers(stream, position, order, layers)
        if contacts is not None:
            contacts.log(stream)
        stream.log(layout.KINETIC, rr.Scalars(kinetic))
        stream.log(layout.POTENTIAL, rr.Scalars(potential))
        stream.log(layout.TOTAL, rr.Scalars(kinetic + potential))
        values: dict[str, Any]  # AnyValues' keywords are its fields
        if exact is None:
            values = {layout.STATE_FIELD: layout.pack_state(position, velocity, time)}
        else:
            values = {layout.DYNAMIC_FIELD: exact.pack()}
            if exact.ids.size:  # Rerun drops an empty batch (with a warning)
                ids: dict[str, Any] = {layout.IDS_FIELD: exact.ids}
                stream.log(layout.IDS, rr.AnyValues(**ids))
        stream.log(layout.STATE, rr.AnyValues(**values))


def _versions(world: World) -> tuple[int, ...]:
    """What the drawn links depend on: the spring table's and the anchor table's versions."""
    return world.links.version, world.table(Anchor).version, world.columns.count
