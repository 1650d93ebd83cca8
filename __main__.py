"""``python -m motes`` is the ``motes`` command (the repository root is the ``motes`` package)."""

from motes.cli.main import entry_point

entry_point()
