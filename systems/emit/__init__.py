"""Changing worlds: particles that expire (:class:`~motes.components.Lifetime`) and emitters that
spawn them (:class:`~motes.components.Emitter`), bursting into payloads."""

from motes.systems.emit import system

__all__ = ["system"]
