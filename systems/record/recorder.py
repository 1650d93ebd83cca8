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
import math
import queue
import threading
from collections.abc import Callable
from typing import Any

import numba
import numpy as np
import rerun as rr

from motes.ecs.schedule import Stage
from motes.ecs.world import World
from motes.systems.guard import check_initial_state
from motes.systems.record import layout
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
        self._models: list[Any] = []
        self._mass = np.zeros(0)
        self._threads: int | None = None  # the thread count to give back on close

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def begin(self, world: World, scene_text: str, settings: dict[str, Any]) -> None:
        """Log the static scene, settings and geometry, then the current state as a frame.

        The current state is guarded like every later frame
        (:func:`~motes.systems.guard.check_initial_state`): a recording never holds a
        non-finite value.
        """
        check_initial_state(world)
        stream = self.stream
        stream.log(layout.SCENE, rr.TextDocument(scene_text, media_type="text/plain"), static=True)
        text = json.dumps(settings, sort_keys=True)
        stream.log(layout.SETTINGS, rr.TextDocument(text, media_type="text/plain"), static=True)
        world.columns  # noqa: B018  (builds the world, which calls rebuild() on its systems)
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
        self._models = world.force_models()
        columns = world.columns
        self._mass = np.where(columns.inverse_mass > 0, columns.mass, 0.0)
        log_static(self.stream, world, self._layers)

    def observe(self, world: World) -> None:
        if world.frame % self.every == 0:
            self.log_frame(world)

    def log_frame(self, world: World) -> None:
        """Queue the world's current state (copied) for logging at its frame and time."""
        state = world.columns.state
        frame, time = world.frame, world.time
        if not (0 <= frame <= layout.MAX_FRAME and abs(time) <= layout.MAX_SIM_TIME_S):
            raise ValueError(
                f"cannot record frame {frame} at t = {time:g} s: beyond the recording's "
                f"timelines (frames <= {layout.MAX_FRAME}, |t| <= {layout.MAX_SIM_TIME_S:.3g} s)"
            )
        position, velocity = state.position.copy(), state.velocity.copy()
        layers, models, mass = self._layers, self._models, self._mass
        assert layers is not None  # begin() or the world's rebuild drew them
        self._submit(lambda: self._write(frame, time, position, velocity, layers, models, mass))
        self.frames_logged += 1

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
        layers: Layers,
        models: list[Any],
        mass: np.ndarray,
    ) -> None:
        stream = self.stream
        stream.set_time(layout.FRAME, sequence=frame)
        stream.set_time(layout.SIM_TIME, duration=time)
        log_frame_layers(stream, position, layers)
        # A state float32 holds can still have an energy float64 does not (a mass of 1e300 kg
        # moving): an energy that overflows is left out of its frame, never logged as inf.
        with np.errstate(over="ignore", invalid="ignore"):
            kinetic = 0.5 * float(np.dot(mass, (velocity * velocity).sum(axis=1)))
            potential = float(sum(model.potential_energy(position) for model in models))
            total = kinetic + potential
        for path, energy in ((layout.KINETIC, kinetic), (layout.POTENTIAL, potential),
                             (layout.TOTAL, total)):  # fmt: skip
            if math.isfinite(energy):
                stream.log(path, rr.Scalars(energy))
        packed = layout.pack_state(position, velocity, time)
        values: dict[str, Any] = {layout.STATE_FIELD: packed}
        stream.log(layout.STATE, rr.AnyValues(**values))


STATIC_BYTES = 60_000
"""About what a recording holds before its first frame, besides the scene text: the blueprint,
settings, view and static geometry, and the footer (55-65 kB for the built-in scenes)."""


def estimated_frame_bytes(world: World) -> int:
    """About how many bytes one recorded frame of ``world`` adds to a recording.

    From the layout: float32 points (12 B a particle), the float64 exact state (48 B a particle
    and 8 for the time), a float32 segment and a colour per spring and anchor (28 B), plus about
    20 B per logged entity (Rerun batches rows into chunks, so its framing is shared). Rerun
    compresses a little, so this is from 1.05 to 1.9 times what it writes for the built-in
    scenes (``tests/system/test_run_output.py`` checks the factor of two).
    """
    layers = Layers.of(world)
    pairs, anchored = layers.pairs.start_rows.size, layers.anchored.start_rows.size
    entities = 5 + (pairs > 0) + (anchored > 0)  # particles, state, three energies, links
    return 60 * world.particle_count() + 8 + 28 * (pairs + anchored) + 20 * entities
