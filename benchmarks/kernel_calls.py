"""What passing a kernel its arrays costs per call: loose, as a tuple, as a named tuple.

A changing frame's fixed cost is mostly kernel calls, and numba types every argument of every
call. This times a compiled function that does nothing with its arguments, called with the six
arrays of a spring table and two more, three ways: loose (8 arguments), the six as one plain
tuple (3 arguments), the six as one ``typing.NamedTuple`` (3 arguments). Interleaved rounds,
best round of each, microseconds a call.

    python benchmarks/kernel_calls.py [--calls 20000] [--rounds 15]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable
from typing import NamedTuple

import numba
import numpy as np
from numba import njit


class SpringArrays(NamedTuple):
    a: np.ndarray
    b: np.ndarray
    stiffness: np.ndarray
    rest_length: np.ndarray
    bungee: np.ndarray
    alive: np.ndarray


@njit(nogil=True)
def loose(position, a, b, stiffness, rest_length, bungee, alive, force):
    return a.shape[0]


@njit(nogil=True)
def grouped(position, springs, force):
    return springs[0].shape[0]


def best(call: Callable[[], object], calls: int) -> float:
    """Seconds per call of the fastest of one round of ``calls`` calls."""
    started = time.perf_counter()
    for _ in range(calls):
        call()
    return (time.perf_counter() - started) / calls


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=20_000, help="calls per round")
    parser.add_argument("--rounds", type=int, default=15, help="interleaved rounds (best)")
    args = parser.parse_args()
    n = 100
    position, force = np.zeros((n, 3)), np.zeros((n, 3))
    arrays = (
        np.zeros(n, np.int64), np.zeros(n, np.int64), np.zeros(n), np.zeros(n),
        np.zeros(n, np.bool_), np.zeros(n, np.bool_),
    )  # fmt: skip
    named = SpringArrays(*arrays)
    ways = {
        "loose arrays (8 arguments)": lambda: loose(position, *arrays, force),
        "one plain tuple (3 arguments)": lambda: grouped(position, arrays, force),
        "one named tuple (3 arguments)": lambda: grouped(position, named, force),
    }
    for call in ways.values():
        call()  # compile
    times: dict[str, list[float]] = {name: [] for name in ways}
    for _ in range(args.rounds):
        for name, call in ways.items():
            times[name].append(best(call, args.calls))
    load = " ".join(f"{x:.2f}" for x in os.getloadavg())
    print(f"numba {numba.__version__}; load {load}; best of {args.rounds} rounds of {args.calls}")
    for name, spent in times.items():
        print(f"{name:<32} {1e6 * min(spent):6.2f} us a call")


if __name__ == "__main__":
    main()
