"""Two kinds of component: state (a view into a world column) and parameters (a row of a table).

A component class declares its fields once, with dtype, shape and unit (:class:`Field`); a world
keeps one column per field, so a component is the per-entity face of those columns, not a copy.

- A *state* component (``Position``, ``Velocity``, ``Force``) holds a float64 vector. Made by the
  user it owns a private array; once its entity is in a world, ``value`` is a view of the
  entity's row in the world's column, looked up on each access (rows move when the world
  compacts, so keep the component, not the array it returned).
- A *parameter* component (``Mass``, ``Spring``, ``Drag``...) is a record of fields. Made by the
  user it holds its own values; bound to a world (what ``World.component`` returns, or the object
  given to ``spawn``), reading a field reads the world's table and assigning one writes it: a
  parameter edit costs one table entry, checked like the scene file's fields.

Checks are declared with the fields (:mod:`motes.components.fields`) and run vectorized on whole
columns, so a million particles spawned in bulk are checked as fast as one.
"""

from __future__ import annotations

from typing import Any, ClassVar, Protocol

import numpy as np

from motes.components.fields import Field, FieldError

__all__ = ["Field", "FieldError", "Parameters", "StateVector", "vector3"]


def vector3(value: Any, what: str) -> np.ndarray:
    """Return ``value`` as a fresh float64 array of shape (3,), or raise ``ValueError``."""
    array = np.array(value, dtype=np.float64)
    if array.shape != (3,):
        raise FieldError(what, f"expected 3 numbers, got shape {array.shape}")
    return array


class Binding(Protocol):
    """Where a bound component's fields live: one entity's entry of a world table."""

    def get(self, field: str) -> Any: ...

    def set(self, field: str, value: Any) -> None: ...


class Parameters:
    """Base of parameter components: a record of the fields in ``FIELDS``.

    Subclasses declare ``FIELDS`` and an ``__init__`` that passes the values to
    :meth:`_init`; a property per field is made here, which reads the bound table, or the
    component's own values before it is bound.
    """

    FIELDS: ClassVar[dict[str, Field]] = {}
    __slots__ = ("_binding", "_values")
    _binding: Binding | None
    _values: dict[str, Any]

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        for name in cls.FIELDS:
            if name not in cls.__dict__:
                setattr(cls, name, _field_property(name, cls.FIELDS[name]))
        cls._checks = tuple((name, f, f"{cls.__name__}.{name}") for name, f in cls.FIELDS.items())

    _checks: ClassVar[tuple[tuple[str, Field, str], ...]] = ()
    """(name, field, how messages name it) of each field, made once per class."""

    def _init(self, **values: Any) -> None:
        self._binding = None
        own = {}
        for name, field, what in self._checks:  # (a loop: cheaper than a comprehension's frame)
            own[name] = field.one(values[name], what)
        self._values = own

    @classmethod
    def columns(cls, count: int, values: dict[str, Any]) -> dict[str, np.ndarray]:
        """Every field as a checked column of ``count`` entries, from one value or one per
        entity; missing fields take their default (``FieldError`` if they have none, or for a
        name that is no field)."""
        unknown = set(values) - set(cls.FIELDS)
        if unknown:
            known = ", ".join(cls.FIELDS)
            raise FieldError(f"{cls.__name__}.{min(unknown)}", f"no such field (fields: {known})")
        out = {}
        for name, field, what in cls._checks:
            value = values.get(name, field.default)
            if value is None:
                raise FieldError(what, "missing")
            out[name] = field.column(value, count, what)
        return out

    def field_values(self) -> dict[str, Any]:
        """The current value of every field, by name."""
        return {name: getattr(self, name) for name in self.FIELDS}

    def _bind(self, binding: Binding | None) -> None:
        """Make the fields live in ``binding`` (a world table) from now on."""
        object.__setattr__(self, "_binding", binding)

    def __repr__(self) -> str:
        fields = ", ".join(f"{k}={_plain(v)!r}" for k, v in self.field_values().items())
        return f"{type(self).__name__}({fields})"

    def __eq__(self, other: object) -> bool:
        if type(other) is not type(self):
            return NotImplemented
        mine, theirs = self.field_values(), other.field_values()
        return all(np.array_equal(mine[k], theirs[k]) for k in mine)

    __hash__ = object.__hash__


def _plain(value: Any) -> Any:
    """numpy scalars and arrays as plain Python numbers and lists, for reprs."""
    return value.tolist() if isinstance(value, np.ndarray | np.generic) else value


def _field_property(name: str, field: Field) -> property:
    def get(self: Parameters) -> Any:
        binding = self._binding
        value = self._values[name] if binding is None else binding.get(name)
        return value.item() if isinstance(value, np.generic) else value

    def put(self: Parameters, value: Any) -> None:
        array = field.one(value, f"{type(self).__name__}.{name}")
        if self._binding is None:
            self._values[name] = array
        else:
            self._binding.set(name, array)

    return property(get, put, doc=f"{name}, {field.unit}" if field.unit else name)


class StateHandle(Protocol):
    """Where a bound state component's vector lives: a row of a world column."""

    def view(self) -> np.ndarray: ...


class StateVector:
    """A 3-vector of changing state: position (m), velocity (m/s) or force (N); float64 (3,),
    checked by the subclass's ``FIELD``."""

    __slots__ = ("_handle", "_value")
    FIELD: ClassVar[Field] = Field(np.float64, shape=(3,))

    def __init__(self, x: Any = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        if not (type(x) is np.ndarray and x.shape == (3,)):  # (a row of an array: the common
            x = self._vector(x if np.ndim(x) == 1 else (x, y, z))  # case, copied by the check)
        self._value = self.FIELD.one(x, type(self).__name__)
        self._handle: StateHandle | None = None

    @classmethod
    def _vector(cls, value: Any) -> np.ndarray:
        """``value`` as a fresh float64 (3,) array, unchecked."""
        return cls.FIELD.coerce(value, 1, cls.__name__)[0]

    @property
    def value(self) -> np.ndarray:
        """float64 (3,): once in a world, a view of the entity's row in the world's column."""
        return self._value if self._handle is None else self._handle.view()

    @value.setter
    def value(self, new: Any) -> None:
        vector = self.FIELD.one(self._vector(new), type(self).__name__)
        if self._handle is None:
            self._value = vector
        else:
            self._handle.view()[:] = vector

    def _bind(self, handle: StateHandle | None) -> None:
        """Make ``value`` a view of ``handle``'s row from now on."""
        self._handle = handle

    def __repr__(self) -> str:
        x, y, z = (float(c) for c in self.value)
        return f"{type(self).__name__}({x!r}, {y!r}, {z!r})"
