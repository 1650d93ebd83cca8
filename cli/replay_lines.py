"""How ``motes replay`` reports one recording: a line, identical or where it first differs."""

from __future__ import annotations

from motes.replay.replay import ReplayResult


def result_line(path: str, result: ReplayResult) -> str:
    """One line: identical or where it first differs, and what was compared."""
    span = f"frames {result.first_frame}..{result.last_frame}; the exact state of "
    span += f"{result.keyframes} keyframes, the float32 points of all"
    largest = f"largest deviation {result.max_deviation:.3g}"
    summary = f"compared {result.frames_compared} frames ({span}); {largest}"
    if result.identical:
        return f"{path}: identical: {summary}"
    m = result.mismatch
    assert m is not None
    return f"{path}: {m.describe()}; {summary}"
