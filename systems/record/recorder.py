"""The recording system: logs frame 0 and every k-th frame of a world to a Rerun stream, in the
layout of :mod:`motes.systems.record.layout`, with the exact state on keyframes.

Per recorded frame the simulation thread only copies the state into a slot of a ring
(:mod:`motes.systems.record.snapshot`); a worker thread draws it with compiled kernels and logs
it in chunks of several frames (:mod:`motes.systems.record.writer`). When the worker falls
behind, the simulation waits for a free slot rather than hold more memory. While a recorder
runs, the kernels of the thread that began it use one thread fewer (results do not depend on the
thread count), so that the simulation and the logging do not fight over the cores;
:meth:`RerunRecorder.close` gives the thread count back.

A live viewer is sent the blueprint at :meth:`~RerunRecorder.begin`, framing the first frame and
what is fixed (planes, anchors, emitters), and again whenever the particles drawn leave the box
framed last, then framing a box :data:`REFRAME_MARGIN` wider, so a scene that grows (fireworks
from an empty sky, a falling cloth) stays in view while it runs; a file is sent its blueprint at
:meth:`~RerunRecorder.close`, framing every frame drawn.

Keyframes carry the exact float64 state: frame 0, every ``keyframe_every``-th recorded frame
after it, and the last frame recorded before :meth:`~RerunRecorder.close` (the run's end, a
blow-up or an interruption alike), so a replay can check and restart from the end.
"""

from __future__ import annotations

import json
import queue
import threading
from collections.abc import Callable, Iterable
from typing import Any

import numba
import numpy as np
import rerun as rr

from motes.components import Radius
from motes.ecs.contracts import WorldView
from motes.ecs.schedule import Stage
from motes.systems.emit.system import Emit
from motes.systems.guard import check_initial_state
from motes.systems.record import blueprint, layout
from motes.systems.record.contacts import ContactLayer
from motes.systems.record.figure import Figure, structure_key
from motes.systems.record.layers import legend, log_static, scene_bounds, strain_scale
from motes.systems.record.snapshot import Live, Ring, Snapshot
from motes.systems.record.writer import LAYERS, FrameWriter, Strain

REFRAME_MARGIN = 0.25
"""When the particles leave the framed box, a live viewer's camera frames their bounds widened
by this fraction of their extent on each side (at least :data:`REFRAME_MIN` m), so that a scene
growing steadily is framed again a few times (geometrically wider), not every frame."""
REFRAME_MIN = 0.1
DEFAULT_KEYFRAME_EVERY = 10
"""Exact state on every 10th recorded frame: the state of a frame costs about as much to log as
its picture, so this adds a tenth (docs/recording.md has the measurement)."""


def checked_layers(layers: Iterable[str]) -> frozenset[str]:
    """The layers to record: ``layers`` (names of :data:`LAYERS`) plus ``state``, which a replay
    needs; ``ValueError`` naming an unknown one."""
    chosen = frozenset(layers)
    unknown = sorted(chosen - set(LAYERS))
    if unknown:
        raise ValueError(f"unknown layer {unknown[0]!r} (known: {', '.join(LAYERS)})")
    return chosen | {"state"}


class RerunRecorder:
    """Record stage system. Call :meth:`begin` once, then step the world, then :meth:`close`.

    ``every``: record frame 0 and every ``every``-th frame after it; ``keyframe_every``: the
    exact state on every such recorded frame (1: all); ``layers``: of :data:`LAYERS`;
    ``changing``: record ids and the dynamic exact state (None: when the world has lifetimes or
    emitters at :meth:`begin`); ``live``: a viewer watches while it runs, so the blueprint is
    sent at :meth:`begin` as well as at :meth:`close` (a blueprint is a sizeable part of a
    small file).
    """

    name = "rerun-recorder"
    stage = Stage.RECORD
    order = 0

    def __init__(
        self,
        stream: rr.RecordingStream,
        every: int = 1,
        keyframe_every: int = DEFAULT_KEYFRAME_EVERY,
        layers: Iterable[str] = LAYERS,
        changing: bool | None = None,
        live: bool = False,
    ) -> None:
        if every < 1:
            raise ValueError(f"record every must be >= 1, got {every}")
        if keyframe_every < 1:
            raise ValueError(f"keyframe every must be >= 1, got {keyframe_every}")
        self.stream = stream
        self.every = every
        self.keyframe_every = keyframe_every
        self.layers = checked_layers(layers)
        self.dynamic = bool(changing)
        self._changing = changing
        self.live = live
        self.frames_logged = 0
        self.last_frame: int | None = None
        self.writer: FrameWriter | None = None
        self._figure: Figure | None = None
        self._key: tuple[int, ...] = ()
        self._ring: Ring | None = None
        self._jobs: queue.Queue[Snapshot | Callable[[], None] | None] = queue.Queue()
        self._error: BaseException | None = None
        self._worker: threading.Thread | None = None
        self._contacts: ContactLayer | None = None
        self._contacts_version = -1  # the world version the contact layer was gathered at
        self._collides = False  # the world has had spheres or planes (the contact plots)
        self._threads: int | None = None  # the thread count to give back on close
        self._fixed_bounds: np.ndarray | None = None  # of anchor points, emitters, planes...
        self._drawn: np.ndarray | None = None  # of the planes and fixed ends of rods, cables
        self._framed: np.ndarray | None = None  # what a live viewer's camera frames now
        self.reframed = 0  # blueprints sent to a live viewer after the first, as it grew
        self._trail: tuple[int, float | None] | None = None  # (steps, s) trails show
        self._upless = False  # no uniform gravity: a flat scene is looked at from above

    def __enter__(self) -> RerunRecorder:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def begin(self, world: WorldView, scene_text: str | None, settings: dict[str, Any]) -> None:
        """Log the static scene (when there is one), the settings, the geometry, the legend and
        the blueprint, then the current state as a keyframe."""
        check_initial_state(world)  # a recording never holds a non-finite value
        stream = self.stream
        if scene_text is not None:
            stream.log(
                layout.SCENE, rr.TextDocument(scene_text, media_type="text/plain"), static=True
            )
        self.log_settings(settings)
        world.columns  # noqa: B018  (builds the world, which calls rebuild() on its systems)
        if self._changing is None:
            self.dynamic = Emit.wanted(world)  # emitters or lifetimes: particles come and go
        figure = self._refresh(world)
        self._upless = not np.any(figure.gravity)
        if trails_wanted(figure, self.dynamic, self.layers):
            dt = settings.get("dt")
            seconds = dt * self.every * blueprint.TRAIL_FRAMES if isinstance(dt, float) else None
            self._trail = (self.every * blueprint.TRAIL_FRAMES, seconds)
        strain = strain_scale(world, figure)
        self.writer = FrameWriter(stream, self.layers, Strain(strain), self._trail is not None)
        log_static(stream, world, figure, self.dynamic)
        self._refresh_contacts(world, static=True)
        self._fixed_bounds = union(scene_bounds(world, figure, particles=False), self._drawn)
        blueprint.log_legend(stream, legend(world, figure, strain, self.dynamic))
        if "energy" in self.layers:
            blueprint.log_series_styles(stream)
        self._ring = Ring.for_rows(world.columns.count)
        # numba's thread count belongs to the calling thread; close() gives it back.
        self._threads = numba.get_num_threads()
        numba.set_num_threads(max(1, self._threads - 1))
        self._worker = threading.Thread(target=self._work, name="motes-recorder", daemon=True)
        self._worker.start()
        self.log_frame(world)
        if self.live:  # a file gets its blueprint at close(), framing every frame drawn
            self._framed = union(scene_bounds(world, figure), self._fixed_bounds)
            self._send_blueprint(self._framed)

    def log_settings(self, settings: dict[str, Any]) -> None:
        """Log (again: the last one logged counts) the settings, with the recording's format."""
        full = {
            **settings, "format": layout.FORMAT_VERSION, "keyframe_every": self.keyframe_every,
            "record_every": self.every, "layers": sorted(self.layers),
        }  # fmt: skip
        text = json.dumps(full, sort_keys=True)
        self.stream.log(
            layout.SETTINGS, rr.TextDocument(text, media_type="text/plain"), static=True
        )

    def rebuild(self, world: WorldView) -> None:
        """Refresh what is drawn after the world's model changed (called by the world)."""
        if self.writer is not None:
            figure = self._refresh(world)
            log_static(self.stream, world, figure, self.dynamic)
            self._refresh_contacts(world, static=True)
            self._fixed_bounds = union(scene_bounds(world, figure, particles=False), self._drawn)

    def observe(self, world: WorldView) -> None:
        if world.frame % self.every == 0:
            self.log_frame(world)

    def log_frame(self, world: WorldView) -> None:
        """Copy the frame's state into a free slot of the ring (waiting for one) and queue it."""
        if self._error is not None:
            self.close()
        assert self._ring is not None, "begin() first"
        frame, time = world.frame, world.time
        if not (0 <= frame <= layout.MAX_FRAME and abs(time) <= layout.MAX_SIM_TIME_S):
            raise ValueError(
                f"cannot record frame {frame} at t = {time:g} s: beyond the recording's "
                f"timelines (frames <= {layout.MAX_FRAME}, |t| <= {layout.MAX_SIM_TIME_S:.3g} s)"
            )
        figure = self._refresh(world)
        slot = self._ring.take(world)
        slot.keyframe = self.frames_logged % self.keyframe_every == 0
        slot.figure = figure
        slot.other_energy = figure.other_energy(slot.state()[0]) if figure.others else 0.0
        slot.live = Live.of(world) if self.dynamic else None
        contacts = self._refresh_contacts(world)
        if contacts is not None:
            slot.contacts = contacts.snapshot(slot.state()[0], "springs" in self.layers)
        self._jobs.put(slot)
        self.frames_logged += 1
        self.last_frame = world.frame

    def warn(self, text: str, level: str = "WARN") -> None:
        """Queue a ``TextLog`` line at the latest frame logged."""
        frame = self.last_frame
        self._submit(lambda: self._log_text(text, level, frame))

    def close(self) -> None:
        """Log the last frame's exact state if it is no keyframe yet, wait for every queued
        frame to be logged, send the blueprint framing every frame drawn, give back the thread
        count taken by :meth:`begin`, and re-raise a worker error."""
        if self._worker is not None:
            self._jobs.put(None)
            self._worker.join()
            self._worker = None
            writer = self.writer
            if self._error is None and writer is not None and writer.frames_written:
                self._send_blueprint(writer.bounds, self._fixed_bounds)
        if self._threads is not None:
            numba.set_num_threads(self._threads)
            self._threads = None
        if self._error is not None:
            error, self._error = self._error, None
            raise error

    # --- the worker ----------------------------------------------------------------------------

    def _refresh_contacts(self, world: WorldView, static: bool = False) -> ContactLayer | None:
        """The contact layer, gathered again after a structural change (rows of rod and cable
        ends may have moved); with ``static``, its planes are logged too."""
        if static or world.version != self._contacts_version:
            self._contacts, self._contacts_version = ContactLayer.of(world), world.version
            if self._contacts is not None and not self._collides:  # spheres or planes yet?
                planes = self._contacts.system.gathered.planes(world)  # (gathered already)
                spheres = world.table(Radius).field("metres")
                self._collides = bool(planes.offset.shape[0]) or bool((spheres > 0.0).any())
            if static and self._contacts is not None:
                self._drawn = self._contacts.log_static(self.stream, world)
        return self._contacts

    def _refresh(self, world: WorldView) -> Figure:
        key = structure_key(world)
        if self._figure is None or key != self._key:
            self._figure, self._key = Figure.of(world), key
        return self._figure

    def _submit(self, job: Callable[[], None]) -> None:
        if self._error is not None:
            self.close()
        if self._worker is None:
            job()
        else:
            self._jobs.put(job)

    def _work(self) -> None:
        """Log queued snapshots and jobs in order. The latest snapshot is held (not given back
        to the ring) until the next arrives: at the end it becomes a keyframe if it is not one."""
        writer, ring = self.writer, self._ring
        assert writer is not None and ring is not None
        latest: Snapshot | None = None
        while (job := self._jobs.get()) is not None:
            try:
                if self._error is not None:
                    pass  # drain: the simulation thread re-raises the error
                elif isinstance(job, Snapshot):
                    writer.write(job)
                    if self.live:
                        self._follow(writer.bounds)
                else:
                    writer.flush()  # a text line goes after the frames before it
                    job()
            except BaseException as error:  # handed to the simulating thread
                self._error = error
            if isinstance(job, Snapshot):
                if latest is not None:
                    ring.give_back(latest)
                latest = job
        try:
            if self._error is None and latest is not None and not latest.keyframe:
                writer.write(latest, keyframe_only=True)
            if self._error is None:
                writer.flush()
        except BaseException as error:
            self._error = error

    def _follow(self, drawn: np.ndarray) -> None:
        """Frame a live viewer's camera again (wider) when the particles ``drawn`` so far (lower
        and upper corner, m) have left the box it frames."""
        framed = self._framed
        if not np.all(np.isfinite(drawn)):
            return  # nothing drawn yet
        if framed is not None and np.all(drawn[0] >= framed[0]) and np.all(drawn[1] <= framed[1]):
            return
        grown = union(drawn, self._fixed_bounds)  # not the framed box: margins would compound
        assert grown is not None
        margin = np.maximum(REFRAME_MARGIN * (grown[1] - grown[0]), REFRAME_MIN)
        self._framed = np.array([grown[0] - margin, grown[1] + margin])
        self._send_blueprint(self._framed)
        self.reframed += 1

    def _log_text(self, text: str, level: str, frame: int | None) -> None:
        if frame is not None:
            self.stream.set_time(layout.FRAME, sequence=frame)
        self.stream.log(layout.LOG, rr.TextLog(text, level=level))

    def _send_blueprint(self, bounds: np.ndarray | None, also: np.ndarray | None = None) -> None:
        """Send the blueprint framing ``bounds`` and ``also`` ((2, 3) lower and upper corners, m;
        None or non-finite ones are left out)."""
        framed = union(bounds, also)
        # contact plots for a world where contacts can happen (rods and cables alone: none)
        energy, contacts = "energy" in self.layers, self._contacts is not None and self._collides
        trail = None if self._trail is None else blueprint.trail_ranges(*self._trail)
        chosen = blueprint.default_blueprint(framed, energy, contacts, trail, self._upless)
        blueprint.send(self.stream, chosen)


def trails_wanted(figure: Figure, dynamic: bool, layers: Iterable[str]) -> bool:
    """Whether bodies get trails: a world that never changes, with points recorded, of 1 to
    :data:`~motes.systems.record.blueprint.TRAIL_BODIES` gravitating bodies."""
    bodies = figure.bodies.size
    return 0 < bodies <= blueprint.TRAIL_BODIES and not dynamic and "points" in layers


def union(*bounds: np.ndarray | None) -> np.ndarray | None:
    """The lower and upper corner (float64 (2, 3), m) holding every finite one of ``bounds``
    (each (2, 3) or None); None when there is none."""
    boxes = [b for b in bounds if b is not None and np.all(np.isfinite(b))]
    if not boxes:
        return None
    return np.array([np.min([b[0] for b in boxes], 0), np.max([b[1] for b in boxes], 0)])


STATIC_BYTES = 60_000
"""About what a recording holds before its first frame, besides the scene text: the blueprint,
settings, legend, view and static geometry, and the footer."""


def estimated_frame_bytes(
    world: WorldView, layers: Iterable[str] = LAYERS, keyframe_every: int = DEFAULT_KEYFRAME_EVERY
) -> int:
    """About how many bytes one recorded frame of ``world`` adds to a recording.

    From the layout: float32 points (12 B a particle) and, in a changing world, int64 ids (8 B),
    with a trail segment a body (28 B) where bodies get trails;
    a float32 segment and a colour per spring and anchor (28 B); the float64 exact state (48 B a
    particle, 80 B in a changing world) on one frame in ``keyframe_every``; the energies; plus
    Rerun's framing, shared by the frames of a chunk. Rerun's LZ4 compresses some of it
    (colours, ids), so this errs high; ``tests/system/test_run_output.py`` checks it against
    what the built-in scenes write.
    """
    chosen = checked_layers(layers)
    figure = Figure.of(world)
    particles = world.particle_count()
    changing = Emit.wanted(world)
    size = 64  # the energies and the chunk framing a frame shares
    if "points" in chosen:
        size += (20 if changing else 12) * particles
        if trails_wanted(figure, changing, chosen):
            size += 28 * figure.bodies.size  # a float32 segment and a colour a body
    if "springs" in chosen:
        size += 28 * (figure.springs.count + figure.anchors.count)
    size += ((80 if changing else 48) * particles + 8) // max(keyframe_every, 1)
    return size


__all__ = [
    "DEFAULT_KEYFRAME_EVERY", "LAYERS", "STATIC_BYTES", "RerunRecorder", "checked_layers",
    "estimated_frame_bytes",
]  # fmt: skip
