"""A batch of replays as tasks on a pool: each recording re-simulated and compared on a worker
(see :mod:`motes.replay.replay`), the outcomes in the order the files were given."""

from __future__ import annotations

from dataclasses import dataclass

from motes.ecs.errors import MotesError
from motes.replay.reader import read_recording
from motes.replay.replay import ReplayResult, replay
from motes.study.pool import Call, Chain, Pool, Progress, drive


@dataclass(frozen=True)
class ReplayOutcome:
    """One file's replay: its result, or the one-line reason it could not be replayed."""

    path: str
    result: ReplayResult | None
    error: str | None = None

    @property
    def reproduces(self) -> bool:
        return self.result is not None and self.result.identical


def replay_file(path: str, from_frame: int | None) -> ReplayOutcome:
    """Task: replay ``path`` (from ``from_frame``, if given); a bad file is an outcome."""
    try:
        return ReplayOutcome(path, replay(read_recording(path, verify=True), from_frame))
    except MotesError as error:
        return ReplayOutcome(path, None, str(error))


def replay_chain(path: str, from_frame: int | None) -> Chain:
    return (yield Call(replay_file, (path, from_frame)))


def replay_all(
    paths: list[str], from_frame: int | None, pool: Pool, progress: Progress | None = None
) -> list[ReplayOutcome]:
    """Replay every file of ``paths`` on ``pool``; the outcomes in the order given."""
    return drive(pool, [replay_chain(path, from_frame) for path in paths], progress)
