"""The journal's ops (:mod:`motes.ecs.journal`) as text and back, exactly.

One recorded entry is the JSON of a list of ops, each a list ``[name, argument...]``. Values:
``null``, booleans, integers, strings and lists as JSON has them; a float as JSON's shortest
repr (which reads back to the same float64; ``Infinity`` and ``NaN`` as Python writes them);
the other kinds tagged in a one-key object:

- ``{"a": [dtype, shape, base64]}``: a numpy array or scalar, its bytes as they are (float64
  bits, int64 ids: little-endian ``<f8``, ``<i8``, or ``|b1``);
- ``{"t": [...]}`` a tuple; ``{"d": [[key, value], ...]}`` a dict (keys of any kind);
- ``{"k": "Anchor"}`` a component type, ``{"p": ["Anchor", {field: value}]}`` a parameter
  component, ``{"v": ["Position", array]}`` a state vector, ``{"n": text}`` a Name,
  ``{"c": ["Rod", {field: value}]}`` a frozen dataclass component.

Types are looked up among motes' own components only (:data:`KINDS`), never imported by the
name a file gives: a recording is data from anywhere. Anything else is a ``ValueError``.
"""

from __future__ import annotations

import base64
import dataclasses
import json
from typing import Any

import numpy as np

import motes.components as components
from motes.components import Name
from motes.components.base import Parameters, StateVector
from motes.ecs.journal import Snapshot

KINDS: dict[str, type] = {name: getattr(components, name) for name in components.__all__}
"""The component types a journal may name, by class name."""
DTYPES = frozenset({"<f8", "<i8", "|b1"})


def encode(ops: list[tuple[Any, ...]]) -> str:
    """One entry's text: the JSON of ``ops``."""
    return json.dumps([[_value(part) for part in op] for op in ops], separators=(",", ":"))


def decode(text: str) -> list[list[Any]]:
    """The ops of an entry's ``text``; ``ValueError`` naming what is not as :func:`encode`
    writes it."""
    ops = json.loads(text)
    if not isinstance(ops, list) or not all(isinstance(op, list) and op for op in ops):
        raise ValueError("an entry is a list of ops, each a non-empty list")
    return [[_read(part) for part in op] for op in ops]


def _value(value: Any) -> Any:
    if value is None or isinstance(value, bool | int | float | str):
        return value.item() if isinstance(value, np.generic) else value
    if isinstance(value, np.ndarray | np.generic):
        array = np.asarray(value)
        if array.dtype.str not in DTYPES:
            array = array.astype(np.int64 if array.dtype.kind in "iu" else np.float64)
        data = base64.b64encode(np.ascontiguousarray(array).tobytes()).decode("ascii")
        return {"a": [array.dtype.str, list(array.shape), data]}
    if isinstance(value, Snapshot):
        return _snapshot(value)
    if isinstance(value, tuple):
        return {"t": [_value(v) for v in value]}
    if isinstance(value, list):
        return [_value(v) for v in value]
    if isinstance(value, dict):
        return {"d": [[_value(k), _value(v)] for k, v in value.items()]}
    if isinstance(value, type):
        return {"k": _kind_name(value)}
    if isinstance(value, Name):
        return {"n": value.text}
    if isinstance(value, Parameters):
        return _snapshot(Snapshot(type(value), value.field_values()))
    if dataclasses.is_dataclass(value):
        fields = {f.name: _value(getattr(value, f.name)) for f in dataclasses.fields(value)}
        return {"c": [_kind_name(type(value)), fields]}
    raise ValueError(f"the journal cannot keep a {type(value).__name__}")


def _snapshot(kept: Snapshot) -> Any:
    """A component as :func:`motes.ecs.journal.snapshot` keeps it."""
    kind, values = kept
    if issubclass(kind, StateVector):
        return {"v": [_kind_name(kind), _value(values)]}
    return {"p": [_kind_name(kind), {name: _value(v) for name, v in values.items()}]}


def _kind_name(kind: type) -> str:
    name = kind.__name__
    if KINDS.get(name) is not kind:
        raise ValueError(f"the journal keeps motes' own components only, not {name}")
    return name


def _read(value: Any) -> Any:
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, list):
        return [_read(v) for v in value]
    if not (isinstance(value, dict) and len(value) == 1):
        raise ValueError(f"not a journal value: {str(value)[:60]}")
    ((tag, body),) = value.items()
    reader = _READERS.get(tag)
    if reader is None:
        raise ValueError(f"not a journal value: tag {tag!r}")
    return reader(body)


def _array(body: Any) -> np.ndarray:
    dtype, shape, data = body
    if dtype not in DTYPES or not all(isinstance(n, int) and n >= 0 for n in shape):
        raise ValueError(f"an array of {dtype} {shape} is not one the journal writes")
    array = np.frombuffer(base64.b64decode(data, validate=True), dtype=np.dtype(dtype))
    return array.reshape(shape).copy()


def _kind(name: Any) -> type:
    kind = KINDS.get(name) if isinstance(name, str) else None
    if kind is None:
        raise ValueError(f"{str(name)[:40]!r} is no motes component")
    return kind


def _parameters(body: Any) -> Parameters:
    name, fields = body
    kind = _kind(name)
    if not issubclass(kind, Parameters) or not isinstance(fields, dict):
        raise ValueError(f"{name} is no parameter component")
    values = {k: _read(v) for k, v in fields.items()}
    payload = values.pop("payload", None)
    component = kind.__new__(kind)
    component._init(**values)  # checked by its fields
    if "payload" in kind.__slots__:  # an emitter's (Payload or None)
        if payload is not None and not isinstance(payload, components.Payload):
            raise ValueError(f"{name}.payload is no Payload")
        object.__setattr__(component, "payload", payload)
    return component


def _vector(body: Any) -> StateVector:
    name, value = body
    kind = _kind(name)
    if not issubclass(kind, StateVector):
        raise ValueError(f"{name} is no state vector")
    return kind(_read(value))


def _dataclass(body: Any) -> Any:
    name, fields = body
    kind = _kind(name)
    if not dataclasses.is_dataclass(kind) or not isinstance(fields, dict):
        raise ValueError(f"{name} is no dataclass component")
    made = object.__new__(kind)  # as recorded: its checks and normalisation ran when it was made
    names = {f.name for f in dataclasses.fields(kind)}
    if set(fields) != names:
        raise ValueError(f"{name}: fields {sorted(fields)}, expected {sorted(names)}")
    for key, raw in fields.items():
        object.__setattr__(made, key, _read(raw))
    return made


_READERS = {
    "a": _array,
    "t": lambda body: tuple(_read(v) for v in body),
    "d": lambda body: {_hashable(_read(k)): _read(v) for k, v in body},
    "k": _kind,
    "p": _parameters,
    "v": _vector,
    "n": lambda body: Name(str(body)),
    "c": _dataclass,
}


def _hashable(key: Any) -> Any:
    if isinstance(key, np.ndarray | list | dict):
        raise ValueError("a dict key that is no type, number or text")
    return key
