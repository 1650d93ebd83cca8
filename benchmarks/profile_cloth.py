#!/usr/bin/env python3
"""Profile motes' step on the G = 100 cloth with pyinstrument (``pip install pyinstrument``).

    python benchmarks/profile_cloth.py [--steps N] [--size G] [--interval S] [--flat] [--html FILE]

Builds the cloth (not profiled), takes one warm-up step, then profiles ``world.run(N, 1/600)``
and prints pyinstrument's call tree (``--flat``: functions by self time, percent of total).
``--interval`` is the sampling interval in s. Time inside numba kernels is sampled at the
kernel's first line and may show outside the call tree.
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Sequence
from pathlib import Path

import motes_runner
from scenes import cloth


def main(argv: Sequence[str] | None = None) -> int:
    """Profile and print; exit status 2 if pyinstrument is not installed."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=3000, help="steps to profile (default 3000)")
    parser.add_argument("--size", type=int, default=100, help="cloth size G (default 100)")
    parser.add_argument("--interval", type=float, default=1e-4, help="sampling interval, s")
    parser.add_argument("--flat", action="store_true", help="functions by self time instead")
    parser.add_argument("--html", type=Path, help="also write pyinstrument's HTML report")
    args = parser.parse_args(argv)
    try:
        from pyinstrument import Profiler
    except ImportError:
        print("pyinstrument is not installed: pip install pyinstrument", file=sys.stderr)
        return 2
    scene = cloth(args.size)
    runner = motes_runner.build(scene)
    runner.run(1, scene.dt)
    runner.reset()
    profiler = Profiler(interval=args.interval)
    start = time.perf_counter()
    profiler.start()
    runner.run(args.steps, scene.dt)
    profiler.stop()
    elapsed = time.perf_counter() - start
    print(
        f"{scene.name}: {args.steps} steps in {elapsed:.3f} s under the profiler, "
        f"{elapsed / args.steps * 1e6:.1f} us/step"
    )
    if args.flat:
        print(profiler.output_text(flat=True, time="percent_of_total", show_all=True))
    else:
        print(profiler.output_text(unicode=False, color=False, show_all=True))
    if args.html is not None:
        args.html.write_text(profiler.output_html())
    return 0


if __name__ == "__main__":
    sys.exit(main())
