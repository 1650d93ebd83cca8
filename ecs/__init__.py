"""motes' engine core: the world, its columns, the stages of a step and what a system implements.

``from motes.ecs import World`` and the components of :mod:`motes.components` are the API for
composing worlds in code. The core imports no system and no front-end: the built-in systems
register through an entry point (see :mod:`motes.ecs.registry`). The front-ends live in rooms of
their own: :mod:`motes.scene` (scene files), :mod:`motes.replay` (recordings as data,
replays, testing helpers), :mod:`motes.study` (the speed/accuracy study) and
:mod:`motes.cli` (the ``motes`` command).
"""

from motes.ecs.columns import Columns, State
from motes.ecs.contracts import (
    ForceEvaluator,
    ForceModel,
    Integrator,
    PostStep,
    Segments,
    WorldView,
)
from motes.ecs.errors import BlowUpError, MotesError, SceneError, UnknownEntityError
from motes.ecs.registry import register_integrator, register_system
from motes.ecs.schedule import Stage
from motes.ecs.world import DEFAULT_GRAVITY, DEFAULT_INTEGRATOR, GRAVITATIONAL_CONSTANT, World

__all__ = [
    "DEFAULT_GRAVITY",
    "DEFAULT_INTEGRATOR",
    "GRAVITATIONAL_CONSTANT",
    "BlowUpError",
    "Columns",
    "ForceEvaluator",
    "ForceModel",
    "Integrator",
    "MotesError",
    "PostStep",
    "SceneError",
    "Segments",
    "Stage",
    "State",
    "UnknownEntityError",
    "World",
    "WorldView",
    "register_integrator",
    "register_system",
]
