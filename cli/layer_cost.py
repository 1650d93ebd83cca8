"""``motes run --explain``'s account of the recording: what each layer costs a recorded frame,
measured on the scene's first frame (:mod:`motes.systems.record.cost`), and the whole run's."""

from __future__ import annotations

from motes.ecs.world import World
from motes.scene.schema import Scene
from motes.systems.record.cost import FRAMES, layer_costs


def layer_report(world: World, scene: Scene) -> str:
    """Lines: per layer the world has, KB and ms per recorded frame, whether it is recorded;
    the total."""
    s = scene.settings
    recorded = s.frames // s.record_every + 1
    costs = layer_costs(world.view, s.keyframe_every, changing=scene.changes)
    chosen = set(s.record_layers) | {"state"}
    lines = [
        f"recording: cost per recorded frame ({recorded} recorded frames; measured on "
        f"{FRAMES} frames of the initial state, CPU time of all threads):"
    ]
    total_bytes = total_seconds = 0.0
    for cost in costs:
        if cost.layer == "springs" and not cost.bytes:
            continue  # no links to draw
        kept = cost.layer in chosen
        note = "" if kept else "  (not recorded: --layers)"
        if cost.layer == "state":
            note = f"  ({cost.per_keyframe / 1e3:.1f} KB on each keyframe, 1 in {s.keyframe_every})"
        lines.append(
            f"  {cost.layer:<8} {cost.bytes / 1e3:9.1f} KB {1e3 * cost.seconds:8.3f} ms{note}"
        )
        if kept:
            total_bytes += cost.bytes
            total_seconds += cost.seconds
    lines.append(
        f"  {'total':<8} {total_bytes / 1e3:9.1f} KB {1e3 * total_seconds:8.3f} ms"
        f"  (about {total_bytes * recorded / 1e6:.1f} MB and {total_seconds * recorded:.2f} s "
        "of CPU for the run)"
    )
    return "\n".join(lines)
