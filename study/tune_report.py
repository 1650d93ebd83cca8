"""What ``motes tune`` says: the choice, the best of every other integrator, the reference, and
the ``[world]`` lines to paste, as text or as one JSON-ready object."""

from __future__ import annotations

import math
from typing import Any

from motes.study.scene_study import CONVERGENCE_RATIO
from motes.study.tune import Candidate, Search, TuneResult, TuneSetup


def world_keys(setup: TuneSetup, candidate: Candidate) -> dict[str, Any]:
    """The ``[world]`` keys that run the scene as ``candidate`` did: dt, integrator,
    record_every (the recorded frame rate unchanged), frames (the run's duration unchanged,
    to the nearest step) and, for dopri5, tolerance."""
    settings = setup.scene.settings
    n = candidate.substeps
    keys: dict[str, Any] = {
        "dt": setup.interval / n,
        "integrator": candidate.method.integrator,
        "record_every": n,
        "frames": round(settings.frames * n / settings.record_every),
    }
    if candidate.method.tolerance is not None:
        keys["tolerance"] = candidate.method.tolerance
    return keys


def toml_value(value: Any) -> str:
    """A TOML literal: strings quoted, floats exact (repr round-trips)."""
    if isinstance(value, str):
        return f'"{value}"'
    return repr(value)


def candidate_fields(setup: TuneSetup, candidate: Candidate) -> dict[str, Any]:
    """integrator, dt, record_every, tolerance, error, evaluations_per_second,
    seconds_per_second, world (and energy_drift, substeps)."""
    horizon = setup.horizon
    return {
        "integrator": candidate.method.integrator,
        "dt": setup.interval / candidate.substeps,
        "record_every": candidate.substeps,
        "tolerance": candidate.method.tolerance,
        "error": candidate.error,
        "evaluations_per_second": candidate.stats.force_evaluations / horizon,
        "seconds_per_second": candidate.stats.seconds / horizon,
        "energy_drift": candidate.stats.energy_drift,
        "substeps": candidate.stats.substeps,
        "world": world_keys(setup, candidate),
    }


def best_of(searches: list[Search]) -> tuple[Candidate | None, bool]:
    """The best candidate of one integrator's searches (dopri5 has one per tolerance): its
    cheapest verified one, else its closest; and whether it meets the target."""
    found = [s.found for s in searches if s.found is not None]
    if found:
        return min(found, key=Candidate.cost), True
    closest = [s.closest for s in searches if s.closest is not None]
    return (min(closest, key=lambda c: c.error) if closest else None), False


def by_integrator(result: TuneResult) -> dict[str, list[Search]]:
    """The searches grouped by integrator name, in the search's order."""
    groups: dict[str, list[Search]] = {}
    for search in result.searches:
        groups.setdefault(search.method.integrator, []).append(search)
    return groups


def others(result: TuneResult) -> list[dict[str, Any]]:
    """The best of every integrator but the chosen one (every one, when there is no choice)."""
    chosen = result.choice.method.integrator if result.choice is not None else None
    entries = []
    for name, searches in by_integrator(result).items():
        if name == chosen:
            continue
        best, meets = best_of(searches)
        if best is None:
            entries.append({"integrator": name, "dt": None, "record_every": None,
                            "tolerance": None, "error": None, "evaluations_per_second": None,
                            "seconds_per_second": None, "world": None, "meets_tolerance": False,
                            "note": "predicted unstable at every candidate dt"})  # fmt: skip
            continue
        fields = candidate_fields(result.setup, best)
        note = None if meets else f"none within {result.setup.target:g} m; this came closest"
        entries.append({**fields, "meets_tolerance": meets, "note": note})
    return entries


def reference_fields(setup: TuneSetup, candidate: Candidate | None) -> dict[str, Any] | None:
    """The reference that judged ``candidate``: RK4's dt, its check's dt and move (m)."""
    if candidate is None:
        return None
    moved = candidate.moved
    required = setup.target / CONVERGENCE_RATIO
    return {
        "integrator": "rk4",
        "dt": setup.interval / candidate.level,
        "check_dt": setup.interval / (2 * candidate.level),
        "change": moved,
        "required_below": required,
        "converged": moved is not None and moved < required,
    }


def as_json(result: TuneResult) -> dict[str, Any]:
    """The whole answer as one object (the choice's fields null when there is none; inf and NaN
    as null)."""
    setup = result.setup
    empty = dict.fromkeys(("integrator", "dt", "record_every", "tolerance", "error",
                           "evaluations_per_second", "seconds_per_second", "world"))  # fmt: skip
    choice = candidate_fields(setup, result.choice) if result.choice is not None else empty
    return json_safe(
        {
            "scene": setup.scene.name,
            "target": {"error": setup.target, "energy": setup.energy},
            "horizon": setup.horizon,
            **choice,
            "others": others(result),
            "reference": reference_fields(setup, result.choice),
            "failure": result.failure,
            "seconds": result.seconds,
        }
    )


def candidate_line(setup: TuneSetup, fields: dict[str, Any]) -> str:
    """One candidate in a line: method, dt, error and cost per simulated second."""
    name = fields["integrator"]
    if fields["tolerance"] is not None:
        name += f" (tolerance {fields['tolerance']:g})"
    return (
        f"{name} at dt = {fields['dt']:.6g} s ({fields['record_every']} a frame): error "
        f"{fields['error']:.3g} m, {fields['evaluations_per_second']:.6g} force evaluations and "
        f"{fields['seconds_per_second']:.3g} s of wall time per simulated second"
    )


def text(result: TuneResult) -> list[str]:
    """The human answer, line by line."""
    setup, data = result.setup, as_json(result)
    energy = f" and an energy drift within {setup.energy:g}" if setup.energy is not None else ""
    lines = [
        f"{setup.scene.name}: the cheapest within {setup.target:g} m{energy} over "
        f"{setup.horizon:g} s ({setup.frames} recorded frames, every {setup.interval:g} s), "
        f"searched in {result.seconds:.1f} s:"
    ]
    lines.append(f"  {candidate_line(setup, data)}" if result.choice else "  none")
    lines.append("the best of every other integrator:")
    for entry in data["others"]:
        if entry["dt"] is None:
            lines.append(f"  {entry['integrator']}: {entry['note']}")
        else:
            note = f"  [{entry['note']}]" if entry["note"] else ""
            lines.append(f"  {candidate_line(setup, entry)}{note}")
    reference = data["reference"]
    if reference is not None:
        lines.append(
            f"reference: RK4 at dt = {reference['dt']:.4g} s; halving its dt moves it by "
            f"{reference['change']:.2e} m (must be under {reference['required_below']:.2e} m): "
            + ("converged" if reference["converged"] else "NOT converged")
        )
    if result.choice is not None:
        lines.append("paste into [world]:")
        lines += [f"  {key} = {toml_value(value)}" for key, value in data["world"].items()]
    return lines


def json_safe(value: Any) -> Any:
    """``value`` with every inf or NaN float replaced by None (JSON has neither)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {key: json_safe(item) for key, item in value.items()}
    if isinstance(value, list):
        return [json_safe(item) for item in value]
    return value
