#!/usr/bin/env python3
"""Side-by-side speed benchmark of motes against baselines and peers.

    python benchmarks/bench.py [--quick] [--json FILE] [--only NAME ...] [--repeats R]

``--only contacts`` runs the contact scene against Warp's XPBD and pymunk (``contacts.py``).

Scenes (see :mod:`scenes`): the hanging cloth at G = 32 and G = 100, 100,000 free particles, a
1,000-particle chain, and pairwise gravity among 4,000 bodies. Backends: motes (its World API), the
per-entity esper baseline, the numpy struct-of-arrays baseline, and the peers Warp (CPU) and pymunk
when they are installed.

Every backend is built (not timed), takes one warm-up step (so numba / Warp compilation is not
timed), is put back to the initial state, then is timed over its steps; the repeats are interleaved
across backends and the median of R (3) is reported, so the ratios compare runs made under the same
load. Rates are particle-steps per second (pairwise: pair interactions, N(N-1)/2 per step, per
second). The final positions of each backend are compared with motes' after the same number of
steps, and the G = 32 cloth is run 1,000 steps under tracemalloc to check that a step allocates
nothing that stays.
"""

from __future__ import annotations

import argparse
import gc
import json
import os
import platform
import statistics
import subprocess
import sys
import time
import tracemalloc
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import dynamic
import esper_baseline
import motes_runner
import numpy as np
import numpy_baseline
import peers
from scenes import SCENES, Runner, Scene, UnsupportedError, cloth

HERE = Path(__file__).resolve().parent
REPO = HERE.parent

REPEATS = 3
"""Timed runs per backend and scene; the median is reported."""
QUICK_STEPS = 60
"""Steps of the cloth, free-particle and chain scenes under ``--quick``."""
QUICK_PAIRWISE_STEPS = 2
"""Steps of the pairwise-gravity scene under ``--quick``."""
ESPER_STEPS = {"cloth-100": (60, 6), "free-100k": (10, 2)}
"""(full, quick) steps of the per-entity esper baseline where the scene's own would take minutes."""
DEVIATION_TOLERANCE = 1e-9
"""m: largest allowed difference from motes' final positions for the float64 backends."""
CHECKED = ("esper", "numpy", "warp")
"""Backends held to :data:`DEVIATION_TOLERANCE` (pymunk's deviation is reported, not held)."""
MEMORY_STEPS = 1000
"""Steps of the G = 32 cloth run under tracemalloc."""
GROWTH_REPORT_BYTES = 4096
"""Net growth (B) above which the memory check names the allocating lines."""

BACKENDS: dict[str, Callable[[Scene], Runner]] = {
    "motes": motes_runner.build,
    "esper": esper_baseline.build,
    "numpy": numpy_baseline.build,
    "warp": peers.build_warp,
    "pymunk": peers.build_pymunk,
}
OTHERS = ("esper", "numpy", "warp", "pymunk")


@dataclass
class Timing:
    """One backend on one scene: steps, the timed runs (s) and the deviation from motes (m)."""

    backend: str
    steps: int = 0
    times_s: list[float] = field(default_factory=list)
    build_s: float = 0.0
    warmup_s: float = 0.0
    note: str = ""
    deviation_m: float | None = None
    reference_steps: int | None = None
    final: np.ndarray | None = None
    repeats_identical: bool | None = None

    @property
    def ran(self) -> bool:
        """Whether the backend ran (else :attr:`note` says why not)."""
        return bool(self.times_s)

    @property
    def median_s(self) -> float:
        """Median wall time of the timed runs, s."""
        return statistics.median(self.times_s)

    def rate(self, work_per_step: int) -> float:
        """Work units per second: ``work_per_step`` * steps / median time."""
        return work_per_step * self.steps / self.median_s


def steps_for(scene: Scene, backend: str, quick: bool) -> int:
    """Steps that ``backend`` is timed over on ``scene`` (the full run's, or ``--quick``'s)."""
    if backend == "esper" and scene.name in ESPER_STEPS:
        full, short = ESPER_STEPS[scene.name]
        return short if quick else full
    if scene.gravitating:
        return QUICK_PAIRWISE_STEPS if quick else scene.steps
    return QUICK_STEPS if quick else scene.steps


def _build(name: str, scene: Scene) -> tuple[Runner | None, Timing]:
    timing = Timing(name)
    start = time.perf_counter()
    try:
        runner = BACKENDS[name](scene)
    except UnsupportedError as why:
        timing.note = str(why)
        return None, timing
    timing.build_s = time.perf_counter() - start
    start = time.perf_counter()
    runner.run(1, scene.dt)  # warm-up: compiles numba / Warp kernels, fills caches
    timing.warmup_s = time.perf_counter() - start
    runner.reset()
    return runner, timing


def measure_scene(
    scene: Scene, quick: bool, repeats: int = REPEATS, log: Callable[[str], None] = print
) -> tuple[dict[str, Timing], list[str]]:
    """Build every backend for ``scene``, time them interleaved, and compare with motes.

    Returns the timings by backend and motes' schedule (the systems a step runs).
    """
    runners: dict[str, Runner] = {}
    timings: dict[str, Timing] = {}
    for name in BACKENDS:
        runner, timing = _build(name, scene)
        timings[name] = timing
        if runner is not None:
            runners[name] = runner
            timing.steps = steps_for(scene, name, quick)
    if "motes" not in runners:
        raise RuntimeError(f"motes cannot run {scene.name}: {timings['motes'].note}")
    log(f"  {scene.name}: built {', '.join(runners)}; timing {repeats} interleaved repeats")
    finals: dict[str, list[np.ndarray]] = {name: [] for name in runners}
    for _ in range(repeats):
        for name, runner in runners.items():
            timing = timings[name]
            runner.reset()
            gc.collect()
            start = time.perf_counter()
            runner.run(timing.steps, scene.dt)
            timing.times_s.append(time.perf_counter() - start)
            finals[name].append(runner.positions())
    for name, runs in finals.items():
        timings[name].final = runs[0]
        if len(runs) > 1:  # one run has nothing to be identical to: None, shown as '-'
            timings[name].repeats_identical = all(np.array_equal(runs[0], r) for r in runs[1:])
    # Deviation from motes after the same number of steps (pymunk lags one step, see peers).
    motes = runners["motes"]
    references = {timings["motes"].steps: timings["motes"].final}
    for name in runners:
        if name == "motes":
            continue
        timing = timings[name]
        k = timing.steps - getattr(runners[name], "position_lag", 0)
        if k not in references:
            motes.reset()
            motes.run(k, scene.dt)
            references[k] = motes.positions()
        timing.reference_steps = k
        timing.deviation_m = float(np.max(np.abs(timing.final - references[k])))
    schedule = motes.describe()  # type: ignore[attr-defined]
    for runner in runners.values():
        runner.close()
    return timings, schedule


def memory_check(steps: int = MEMORY_STEPS) -> dict[str, Any]:
    """Net bytes that ``steps`` motes steps of the G = 32 cloth leave allocated (tracemalloc).

    Flat means a step allocates nothing that outlives it: the net figure after 100 steps and after
    ``steps`` steps should both be about zero, and ``bytes_per_step`` (their difference over the
    steps between) zero. ``peak_bytes`` is the largest transient use above the start. If the net
    figure exceeds :data:`GROWTH_REPORT_BYTES`, a second run with snapshots names the lines.
    """
    scene = cloth(32)
    runner = motes_runner.build(scene)
    runner.run(1, scene.dt)  # warm-up (compilation, caches)
    runner.reset()
    gc.collect()
    tracemalloc.start()
    try:
        runner.run(10, scene.dt)  # objects made once, lazily, are not growth
        gc.collect()
        tracemalloc.reset_peak()
        start, _ = tracemalloc.get_traced_memory()
        runner.run(100, scene.dt)
        after_100 = tracemalloc.get_traced_memory()[0] - start
        runner.run(steps - 100, scene.dt)
        gc.collect()
        current, peak = tracemalloc.get_traced_memory()
        growth: list[str] = []
        if current - start > GROWTH_REPORT_BYTES:
            ignore = [tracemalloc.Filter(False, tracemalloc.__file__)]
            before = tracemalloc.take_snapshot().filter_traces(ignore)
            runner.run(steps, scene.dt)
            after = tracemalloc.take_snapshot().filter_traces(ignore)
            growth = [
                f"{stat.size_diff:+,} B {stat.traceback}"
                for stat in after.compare_to(before, "lineno")[:5]
                if stat.size_diff > 0
            ]
    finally:
        tracemalloc.stop()
    runner.close()
    net = current - start
    return {
        "scene": scene.name,
        "steps": steps,
        "net_bytes_after_100_steps": after_100,
        "net_bytes": net,
        "bytes_per_step": (net - after_100) / (steps - 100),
        "peak_bytes": peak - start,
        "top_growth": growth,
    }


def machine_info() -> dict[str, Any]:
    """Platform, CPU model, core counts, load and the versions of what is measured."""
    import esper
    import numba

    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        available = len(os.sched_getaffinity(0))
    except AttributeError:
        available = os.cpu_count()
    try:
        commit = subprocess.run(
            ["git", "-C", str(REPO), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = bool(
            subprocess.run(
                ["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                capture_output=True,
                text=True,
                check=True,
            ).stdout.strip()
        )
    except (OSError, subprocess.CalledProcessError):
        commit, dirty = "unknown", False
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cores": os.cpu_count(),
        "cores_available": available,
        "load_average": list(os.getloadavg()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "esper": esper.__version__,
        "warp": peers.warp_version(),
        "pymunk": peers.pymunk_version(),
        "motes_commit": commit,
        "motes_tree_dirty": dirty,
    }


# --- output ------------------------------------------------------------------------------------


def _mega(value: float) -> str:
    if value >= 100:
        return f"{value / 1e6:.1f}" if value >= 1e8 else f"{value / 1e6:.2f}"
    return f"{value / 1e6:.2g}"


def _ratio(a: float | None, b: float | None) -> str:
    if a is None or b is None or b == 0.0:
        return "-"
    r = a / b
    return f"{r:.0f}x" if r >= 100 else f"{r:.3g}x"


def _table(header: Sequence[str], rows: list[Sequence[str]], left: int = 1) -> str:
    widths = [max(len(str(c)) for c in col) for col in zip(header, *rows, strict=True)]
    lines = []
    for row in [header, *rows]:
        cells = [
            str(c).ljust(w) if i < left else str(c).rjust(w)
            for i, (c, w) in enumerate(zip(row, widths, strict=True))
        ]
        lines.append("  ".join(cells).rstrip())
    lines.insert(1, "  ".join("-" * w for w in widths))
    return "\n".join(lines)


def report(results: dict[str, tuple[Scene, dict[str, Timing]]]) -> str:
    """The rate, ratio and detail tables, as printed."""
    rates: dict[str, dict[str, float | None]] = {}
    rate_rows = []
    for name, (scene, timings) in results.items():
        rates[name] = {
            b: t.rate(scene.work_per_step) if t.ran else None for b, t in timings.items()
        }
        unit = "M pairs/s" if scene.gravitating else "M p-steps/s"
        rate_rows.append(
            [
                name,
                f"{scene.count:,}",
                f"{scene.spring_count:,}",
                unit,
                *(_mega(r) if (r := rates[name][b]) is not None else "-" for b in BACKENDS),
            ]
        )
    out = [
        "rates (median of repeats; M p-steps/s = 10^6 particle-steps per second, "
        "M pairs/s = 10^6 pair interactions per second)",
        _table(["scene", "N", "springs", "unit", *BACKENDS], rate_rows, left=1),
        "",
        "ratios (motes rate / other rate, same run; > 1: motes is faster)",
        _table(
            ["scene", *(f"motes/{b}" for b in OTHERS)],
            [[name, *(_ratio(r["motes"], r[b]) for b in OTHERS)] for name, r in rates.items()],
        ),
        "",
        f"details (times in s; max|dp|: largest |position - motes'| in m after 'vs' motes steps; "
        f"check: <= {DEVIATION_TOLERANCE:g} m)",
    ]
    detail_rows = []
    notes = []
    for name, (_, timings) in results.items():
        for backend, t in timings.items():
            if not t.ran:
                notes.append(f"  {name} / {backend}: {t.note}")
                continue
            if t.deviation_m is None:
                check = "reference"
            elif backend in CHECKED:
                check = "ok" if t.deviation_m <= DEVIATION_TOLERANCE else "FAIL"
            else:
                check = "info"
            detail_rows.append(
                [
                    name,
                    backend,
                    str(t.steps),
                    f"{t.median_s:.4g}",
                    f"{min(t.times_s):.4g}",
                    f"{max(t.times_s):.4g}",
                    f"{t.build_s:.3g}",
                    f"{t.warmup_s:.3g}",
                    "-" if t.deviation_m is None else f"{t.deviation_m:.2e}",
                    "-" if t.reference_steps is None else str(t.reference_steps),
                    check,
                    {None: "-", True: "yes", False: "NO"}[t.repeats_identical],
                ]
            )
    out.append(
        _table(
            [
                "scene",
                "backend",
                "steps",
                "median",
                "min",
                "max",
                "build",
                "warm-up",
                "max|dp|",
                "vs",
                "check",
                "repeatable",
            ],
            detail_rows,
            left=2,
        )
    )
    if notes:
        out += ["", "not run:", *notes]
    return "\n".join(out)


def failed_checks(results: dict[str, tuple[Scene, dict[str, Timing]]]) -> list[str]:
    """``scene/backend`` of every checked backend whose deviation exceeds the tolerance."""
    return [
        f"{name}/{backend}"
        for name, (_, timings) in results.items()
        for backend, t in timings.items()
        if backend in CHECKED
        and t.deviation_m is not None
        and not t.deviation_m <= DEVIATION_TOLERANCE
    ]


def to_json(
    machine: dict[str, Any],
    args: argparse.Namespace,
    results: dict[str, tuple[Scene, dict[str, Timing]]],
    memory: dict[str, Any] | None,
    schedules: dict[str, list[str]],
    elapsed_s: float,
) -> dict[str, Any]:
    """Every figure of the run, for ``--json``."""
    scenes: dict[str, Any] = {}
    for name, (scene, timings) in results.items():
        backends = {}
        for backend, t in timings.items():
            entry: dict[str, Any] = {"ran": t.ran}
            if t.ran:
                entry |= {
                    "steps": t.steps,
                    "times_s": t.times_s,
                    "median_s": t.median_s,
                    "rate_per_s": t.rate(scene.work_per_step),
                    "build_s": t.build_s,
                    "warmup_s": t.warmup_s,
                    "max_deviation_m": t.deviation_m,
                    "deviation_reference_motes_steps": t.reference_steps,
                    "repeats_bit_identical": t.repeats_identical,
                }
            else:
                entry["note"] = t.note
            backends[backend] = entry
        motes_rate = backends["motes"]["rate_per_s"]
        scenes[name] = {
            "description": scene.description,
            "particles": scene.count,
            "springs": scene.spring_count,
            "metric": scene.metric,
            "work_per_step": scene.work_per_step,
            "dt_s": scene.dt,
            "motes_schedule": schedules.get(name, []),
            "backends": backends,
            "ratios_motes_over": {
                b: motes_rate / backends[b]["rate_per_s"] for b in OTHERS if backends[b]["ran"]
            },
        }
    return {
        "machine": machine,
        "settings": {
            "quick": args.quick,
            "only": args.only,
            "repeats": args.repeats,
            "deviation_tolerance_m": DEVIATION_TOLERANCE,
        },
        "scenes": scenes,
        "memory": memory,
        "elapsed_s": elapsed_s,
    }


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark; exit status 1 if a float64 backend disagrees with motes."""
    names = [*SCENES, "memory", "dynamic", "contacts"]
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer steps (well under a minute)")
    parser.add_argument("--json", metavar="FILE", type=Path, help="write every figure as JSON")
    parser.add_argument(
        "--only", nargs="+", metavar="NAME", choices=names, help=f"run only: {', '.join(names)}"
    )
    parser.add_argument(
        "--repeats", type=int, default=REPEATS, help=f"timed runs per backend (default {REPEATS})"
    )
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error(f"--repeats must be >= 1, got {args.repeats}")
    selected = args.only or names
    began = time.perf_counter()
    machine = machine_info()
    mode = "quick" if args.quick else "full"
    print(f"motes benchmark, {mode} run, median of {args.repeats} interleaved repeats")
    print(
        f"machine: {machine['platform']}; {machine['cpu']}; {machine['cores']} cores; "
        f"load {', '.join(f'{x:.2f}' for x in machine['load_average'])}"
    )
    print(
        f"python {machine['python']}, numpy {machine['numpy']}, numba {machine['numba']}, "
        f"esper {machine['esper']}, warp {machine['warp'] or '-'}, "
        f"pymunk {machine['pymunk'] or '-'}; motes {machine['motes_commit'][:12]}"
        f"{' (modified tree)' if machine['motes_tree_dirty'] else ''}"
    )
    results: dict[str, tuple[Scene, dict[str, Timing]]] = {}
    schedules: dict[str, list[str]] = {}
    for name, make in SCENES.items():
        if name not in selected:
            continue
        scene = make()
        timings, schedules[name] = measure_scene(scene, args.quick, args.repeats)
        results[name] = (scene, timings)
    if "contacts" in selected:  # the contact scene has its own script and table
        import contacts

        contacts.main(
            ["--repeats", str(max(args.repeats, 5))] + (["--settle", "0.2"] if args.quick else [])
        )
    memory = None
    if "memory" in selected:
        print(f"  memory: {MEMORY_STEPS} motes steps of cloth-32 under tracemalloc")
        memory = memory_check()
    churn = None
    if "dynamic" in selected:
        print("  dynamic: the 10,000-spark fountain, 100 spawns + 100 despawns a frame (bulk)")
        churn = dynamic.churn_ratio(10_000, 100, 3 if args.quick else 7, 60, single=False)
    print()
    if results:
        print(report(results))
    if churn is not None:
        print(
            f"\ndynamic (benchmarks/dynamic.py, fountain, 10,000 live, 100 + 100 a frame, bulk): "
            f"{1e3 * churn['cpu']:.3f} ms CPU a frame against {1e3 * churn['still_cpu']:.3f} ms "
            f"unchanged: {churn['ratio']:.2f}x (spread {churn['ratio_min']:.2f}-"
            f"{churn['ratio_max']:.2f}), {churn['per_change_us']:.2f} us a change"
        )
    if memory is not None:
        print()
        print(
            f"memory (tracemalloc, motes, {memory['scene']}): net {memory['net_bytes']:+,} B "
            f"after {memory['steps']} steps, {memory['net_bytes_after_100_steps']:+,} B after "
            f"100, {memory['bytes_per_step']:+.2f} B/step between (flat = not growing with "
            f"steps); transient peak {memory['peak_bytes']:,} B"
        )
        for line in memory["top_growth"]:
            print(f"  grew: {line}")
    elapsed = time.perf_counter() - began
    machine["load_average_end"] = list(os.getloadavg())
    print(f"\nelapsed {elapsed:.1f} s")
    if args.json is not None:
        document = to_json(machine, args, results, memory, schedules, elapsed)
        args.json.write_text(json.dumps(document, indent=2) + "\n")
        print(f"wrote {args.json}")
    failed = failed_checks(results)
    if failed:
        print(f"physics check FAILED (> {DEVIATION_TOLERANCE:g} m): {', '.join(failed)}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
