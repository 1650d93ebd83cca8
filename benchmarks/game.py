"""The example game's frame time with 10,000 sparks alive, drawing included.

Runs ``examples/fountain.py``'s loop headless (SDL's dummy video driver) at a fixed 1/60 s a
frame, 5,000 sparks a second living 2 s: about 10,000 alive from the third second on. Reports
the frame time (simulating, interpolating and drawing; no waiting) over the frames with at
least ``--alive`` sparks: median, 99th percentile and largest, against the 16.7 ms of a 60 Hz
frame.

    python benchmarks/game.py
    python benchmarks/game.py --frames 900 --rate 5000
"""

from __future__ import annotations

import argparse
import importlib.util
import os
import platform
from pathlib import Path

import numpy as np

EXAMPLE = Path(__file__).resolve().parent.parent / "examples" / "fountain.py"
BUDGET_MS = 1e3 / 60.0


def load_example():
    """The example as a module (it is a script, not part of the package)."""
    spec = importlib.util.spec_from_file_location("fountain", EXAMPLE)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=600, help="frames drawn (60 a second)")
    parser.add_argument("--rate", type=float, default=5000.0, help="sparks a second")
    parser.add_argument("--alive", type=int, default=9500, help="frames counted from this many")
    args = parser.parse_args()
    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
    os.environ.setdefault("SDL_AUDIODRIVER", "dummy")
    result = load_example().run(args.frames, True, args.rate)
    times = 1e3 * np.array(result["frame_times"])
    counted = times[np.array(result["alive"]) >= args.alive]
    if not counted.size:
        raise SystemExit(f"no frame had {args.alive} sparks alive: raise --frames or --rate")
    print(f"# python benchmarks/game.py --frames {args.frames} --rate {args.rate:g}")
    print(f"# machine: {os.cpu_count()} cores, {platform.platform()}; "
          f"load before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")  # fmt: skip
    print(
        f"example game, {counted.size} frames with >= {args.alive} sparks alive "
        f"(at the end {result['sparks']}): frame time median {np.median(counted):.2f} ms, "
        f"p99 {np.percentile(counted, 99):.2f} ms, max {counted.max():.2f} ms "
        f"(60 Hz budget {BUDGET_MS:.1f} ms)"
    )


if __name__ == "__main__":
    main()
