"""``world.record(path, ...)``: record a world composed in code as ``motes run`` records a scene.

The recording has the same layout, blueprint and keyframes, and embeds the world's scene
(:func:`motes.scene.write.scene_text`, taken when recording starts) with the settings
learned while it ran (the dt of the steps, the frames), so ``motes replay`` re-simulates it. A
world a scene cannot express (user systems, user components), or stepped with varying dt, is
still recorded; its settings say why it cannot be re-simulated, and ``motes replay`` says so
(exit 2).

The file is written beside ``path`` (its folder made if need be) under a hidden name and moved
into place when recording ends, also when the block raises (a blow-up keeps every frame recorded
before it).
"""

from __future__ import annotations

import os
import sys
import uuid
from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from functools import partial
from pathlib import Path
from typing import Any

import rerun as rr

from motes.ecs import journal
from motes.ecs.contracts import WorldView
from motes.ecs.journal import Journal
from motes.ecs.world import World
from motes.replay.journal_codec import encode
from motes.scene.write import InexpressibleError, scene_text
from motes.systems.record import layout
from motes.systems.record.recorder import DEFAULT_KEYFRAME_EVERY, LAYERS, RerunRecorder


class CodeRecorder(RerunRecorder):
    """A :class:`RerunRecorder` that also learns the run's settings: the dt of every step (a
    replay needs one) and the last frame."""

    def __init__(self, stream: rr.RecordingStream, settings: dict[str, Any], **options: Any):
        super().__init__(stream, changing=True, **options)  # spawns and despawns may come
        self.settings = settings
        self.dts: set[float] = set()
        self.journal: Journal | None = None

    def observe(self, view: WorldView) -> None:
        self.dts.add(view.last_dt)
        self.log_journal(view.frame)  # the changes before this step are complete
        super().observe(view)

    def log_journal(self, before: int | None = None) -> None:
        """Log the journal's entries of the frames below ``before`` (None: all), each at its
        frame, encoded on the worker thread."""
        taken = self.journal.take(before) if self.journal is not None else []
        for frame, ops in taken:
            self._submit(partial(self._log_entry, frame, ops))

    def _log_entry(self, frame: int, ops: list[Any]) -> None:
        self.stream.set_time(layout.FRAME, sequence=frame)
        entry: dict[str, Any] = {layout.JOURNAL_FIELD: [encode(ops)]}
        self.stream.log(layout.JOURNAL, rr.AnyValues(**entry))

    def close(self) -> None:
        self.log_journal()
        super().close()

    def finished(self, world: World) -> dict[str, Any]:
        """The settings to log at the end: the dt and frames, and why a replay is impossible."""
        settings = {**self.settings, "frames": world.frame}
        refused = self.journal.refused if self.journal is not None else None
        if refused and "not_replayable" not in settings:
            settings["not_replayable"] = f"the journal could not keep a change ({refused})"
        if len(self.dts) == 1:
            settings["dt"] = next(iter(self.dts))
        elif len(self.dts) > 1 and "not_replayable" not in settings:
            shown = ", ".join(f"{dt:g}" for dt in sorted(self.dts)[:3])
            settings["not_replayable"] = f"the steps had different dt ({shown} s)"
        return settings


@contextmanager
def record(
    world: World,
    path: str | Path,
    every: int = 1,
    keyframe_every: int = DEFAULT_KEYFRAME_EVERY,
    layers: Iterable[str] = LAYERS,
    live: bool | str = False,
) -> Iterator[RerunRecorder]:
    """Record ``world`` to ``path`` (``.rrd``) while the block steps it (see the module
    docstring). ``live``: True streams to a spawned native viewer too, a ``rerun+http://...``
    URL to a running one."""
    out = Path(path)
    if out.suffix != ".rrd":
        raise ValueError(f"{out}: a Rerun recording must end in .rrd")
    if live is True and not has_display():
        raise ValueError("live=True: no display to open the viewer on; pass a viewer's URL")
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.name}.{os.getpid()}.tmp")
    try:
        text: str | None = scene_text(world)
        settings: dict[str, Any] = {"scene": out.stem, "source": "code"}
    except InexpressibleError as error:
        text, settings = None, {"scene": out.stem, "source": "code", "not_replayable": str(error)}
    stream = _stream(str(temporary), text or repr(settings), live)
    recorder = CodeRecorder(stream, settings, every=every, keyframe_every=keyframe_every,
                            layers=layers, live=bool(live))  # fmt: skip
    world.add_system(recorder)
    try:
        settings["integrator"] = world.integrator  # the start's: the journal has the rest
        recorder.begin(world.view, text, {**settings, "dt": world.view.last_dt or None})
        recorder.journal = journal.start(world)
        yield recorder
    finally:
        try:
            recorder.close()
            recorder.log_settings(recorder.finished(world))
        finally:
            if recorder.journal is not None:
                journal.stop(world, recorder.journal)
            world.remove_system(recorder.name)
            stream.flush()
            stream.disconnect()
            os.replace(temporary, out)


def has_display() -> bool:
    """Whether a native window can open: any OS but Linux and the BSDs, or an X or Wayland
    display there."""
    if not sys.platform.startswith(("linux", "freebsd", "openbsd")):
        return True
    return bool(os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY"))


def _stream(file: str, key: str, live: bool | str) -> rr.RecordingStream:
    recording_id = uuid.uuid5(uuid.NAMESPACE_URL, "motes:" + key)
    stream = rr.RecordingStream("motes", recording_id=recording_id, send_properties=False)
    stream.set_log_time_enabled(False)
    sinks: list[Any] = [rr.FileSink(file)]
    if isinstance(live, str):
        sinks.append(rr.GrpcSink(live))
    elif live:
        stream.spawn(connect=False)
        sinks.append(rr.GrpcSink())
    stream.set_sinks(*sinks)
    return stream
