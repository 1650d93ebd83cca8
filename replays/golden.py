"""Regenerate the golden recordings of the built-in scenes, ``replays/golden/NAME.rrd``.

A developer tool of this repository (not shipped with motes): a system-level test replays each
golden recording and fails when the engine no longer reproduces it. When a change is *meant* to
alter results, regenerate them and commit the new files with the change:

    python replays/golden.py            # every built-in scene
    python replays/golden.py cloth      # one

Each golden run is a shortened version of its scene (frames and record_every below), so the files
stay small (a few hundred KB at most).
"""

from __future__ import annotations

import sys
from pathlib import Path

from motes.cli.main import main as motes
from motes.scene.builtin import list_scenes

GOLDEN_DIR = Path(__file__).resolve().parent / "golden"
SHORTENED = {
    "bridge": (400, 20),
    "bungee": (600, 30),
    "buoys": (600, 30),
    "box": (300, 15),
    "cloth": (240, 20),
    "cradle": (900, 45),
    "fireworks": (300, 30),
    "fountain": (60, 6),
    "hanging-spring": (400, 20),
    "orbits": (2000, 100),
    "projectile": (200, 10),
}
"""Scene name -> (frames, record_every) of its golden run; unlisted scenes run (300, 15)."""
KEYFRAME_EVERY = 5
"""The exact state on every 5th recorded frame: keyframes in the middle of even the shortest
golden run (11 recorded frames), for the restart tests."""


def regenerate(names: list[str]) -> int:
    """Run each scene into its golden file; return 0 if all succeeded."""
    GOLDEN_DIR.mkdir(parents=True, exist_ok=True)
    status = 0
    for name in names:
        frames, every = SHORTENED.get(name, (300, 15))
        args = ["run", name, "--out", str(GOLDEN_DIR / f"{name}.rrd")]
        args += ["--keyframe-every", str(KEYFRAME_EVERY)]
        status |= motes([*args, "--frames", str(frames), "--record-every", str(every)])
    return status


if __name__ == "__main__":
    requested = sys.argv[1:] or [name for name, _ in list_scenes()]
    sys.exit(regenerate(requested))
