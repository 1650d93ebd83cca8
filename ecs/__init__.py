"""motes: an entity-component-system particle engine that records its runs to Rerun.

``from ecs import World`` and the components of :mod:`components` are the API for composing worlds
in code; :mod:`ecs.scene` loads TOML scenes and :mod:`ecs.cli` is the ``motes`` command.
"""

import systems  # noqa: F401  (registers the built-in systems; systems imports ecs' core)
from ecs.errors import BlowUpError, MotesError, SceneError
from ecs.schedule import Stage
from ecs.storage import Columns, State
from ecs.world import DEFAULT_GRAVITY, GRAVITATIONAL_CONSTANT, World

__all__ = [
    "DEFAULT_GRAVITY",
    "GRAVITATIONAL_CONSTANT",
    "BlowUpError",
    "Columns",
    "MotesError",
    "SceneError",
    "Stage",
    "State",
    "World",
]
