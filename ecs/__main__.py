"""``python -m ecs`` is the ``motes`` command."""

from ecs.cli import entry_point

entry_point()
