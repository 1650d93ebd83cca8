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

Checks are declared with the fields (:meth:`Field.problem`) and run vectorized on whole columns,
so a million particles spawned in bulk are checked as fast as one.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import Any, ClassVar, Protocol

import numpy as np

FLOAT_MAX = float(np.finfo(np.float64).max)


def vector3(value: Any, what: str) -> np.ndarray:
    """Return ``value`` as a fresh float64 array of shape (3,), or raise ``ValueError``."""
    array = np.array(value, dtype=np.float64)
    if array.shape != (3,):
        raise ValueError(f"{what}: expected 3 numbers, got shape {array.shape}")
    return array


@dataclass(frozen=True)
class Field:
    """One field of a component: numpy ``dtype``, ``shape`` per entity, ``unit``, ``default``
    (None: required) and what values it allows.

    Numbers must be finite unless ``allow_inf`` (then +inf is allowed too); ``minimum`` and
    ``maximum`` bound them (inclusive), ``positive`` asks for > 0.
    """

    dtype: Any = np.float64
    shape: tuple[int, ...] = ()
    unit: str = ""
    default: Any = None
    minimum: float | None = None
    maximum: float | None = None
    positive: bool = False
    allow_inf: bool = False

    def coerce(self, values: Any, count: int, name: str) -> np.ndarray:
        """``values`` (one value, or one per entity) as a fresh array of shape (count, *shape)."""
        array = np.asarray(values, dtype=self.dtype)
        shape = (count, *self.shape)
        if array.shape == self.shape or array.ndim == 0:
            return np.broadcast_to(array, shape).copy()
        if array.shape != shape:
            expected = " or ".join(str(s) for s in (self.shape or "a scalar", shape))
            raise ValueError(f"{name}: expected shape {expected}, got {array.shape}")
        return array.copy()

    def problem(self, values: np.ndarray) -> tuple[int, str] | None:
        """The first entity whose value is not allowed, and why; None if all are.

        ``values``: shape (count, *shape). Booleans and integers are always allowed.
        """
        if self.dtype is not np.float64 or values.shape[0] == 0:
            return None
        flat = values.reshape(values.shape[0], -1)
        low, high = self._bounds_cached
        if bool(np.all((flat >= low) & (flat <= high))):  # NaN fails both: one pass for all checks
            return None
        finite = np.isfinite(flat)
        ok = finite | (np.isposinf(flat) if self.allow_inf else False)
        if self.positive:
            ok &= flat > 0.0
        if self.minimum is not None:
            ok &= flat >= self.minimum
        if self.maximum is not None:
            ok &= flat <= self.maximum
        bad = np.flatnonzero(~ok.all(axis=1))
        if not bad.size:
            return None
        index = int(bad[0])
        value = values[index].tolist()
        return index, f"must be {self.allowed()}, got {value}"

    def scalar(self, value: float | int, what: str) -> np.float64:
        """One plain number of a scalar float field, checked like :meth:`problem` checks."""
        number = float(value)
        low, high = self._bounds_cached
        if not low <= number <= high:
            raise ValueError(f"{what} must be {self.allowed()}, got {number}")
        return np.float64(number)

    @functools.cached_property
    def _bounds_cached(self) -> tuple[float, float]:
        return self._bounds()

    def _bounds(self) -> tuple[float, float]:
        """The closed interval the field's values must lie in: every check at once."""
        top = math.inf if self.allow_inf else FLOAT_MAX
        low = -FLOAT_MAX
        if self.positive:
            low = max(low, 5e-324)  # the smallest float above 0: x >= it is x > 0
        if self.minimum is not None:
            low = max(low, self.minimum)
        high = top if self.maximum is None else min(top, self.maximum)
        return low, high

    def allowed(self) -> str:
        """What values are allowed, in words."""
        parts = ["finite" + (" or inf" if self.allow_inf else "")]
        if self.positive:
            parts.append("> 0")
        if self.minimum is not None:
            parts.append(f">= {self.minimum:g}")
        if self.maximum is not None:
            parts.append(f"<= {self.maximum:g}")
        return " and ".join(parts)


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
        # (name, low, high) of each field if every one is a float64 number: the bounds a plain
        # value is checked against in _init, looked up once per class, not per component.
        plain = all(f.dtype is np.float64 and not f.shape for f in cls.FIELDS.values())
        cls._plain_bounds = (
            tuple((name, *f._bounds_cached) for name, f in cls.FIELDS.items()) if plain else None
        )

    _plain_bounds: ClassVar[tuple[tuple[str, float, float], ...] | None] = None

    def _init(self, **values: Any) -> None:
        self._binding = None
        own: dict[str, Any] = {}
        bounds = self._plain_bounds
        if bounds is not None:
            # Every field a float64 number: plain numbers checked without numpy, as one-at-a-time
            # spawns make many (Mass, Drag); the first value that is not a plain number in
            # bounds sends them all the general way (which makes the error message).
            for name, low, high in bounds:
                value = values[name]
                if type(value) is not float and type(value) is not int:
                    break
                number = float(value)
                if not low <= number <= high:
                    break
                own[name] = number
            else:
                self._values = own
                return
            own = {}
        for name, field in self.FIELDS.items():
            value = values[name]
            plain = _plain_number(field, value, self, name)
            if plain is not None:
                own[name] = plain
                continue
            array = field.coerce(value, 1, f"{type(self).__name__}.{name}")
            own[name] = self.check(name, array)[0]
        self._values = own

    @classmethod
    def check(cls, name: str, values: np.ndarray) -> np.ndarray:
        """``values`` (count, *shape) of field ``name`` if all are allowed, else ``ValueError``."""
        problem = cls.FIELDS[name].problem(values)
        if problem is not None:
            raise ValueError(f"{cls.__name__.lower()} {name} {problem[1]}")
        return values

    @classmethod
    def columns(cls, count: int, values: dict[str, Any]) -> dict[str, np.ndarray]:
        """Every field as a checked column of ``count`` entries, from one value or one per
        entity; missing fields take their default (``ValueError`` if they have none)."""
        out = {}
        for name, field in cls.FIELDS.items():
            value = values.get(name, field.default)
            if value is None:
                raise ValueError(f"{cls.__name__.lower()} {name}: missing")
            if isinstance(value, float | int) and field.dtype is np.float64 and not field.shape:
                # One plain number for all: checked once, not per entity (a bulk spawn's common
                # case, where the column checks cost more than the spawn itself).
                number = field.scalar(value, f"{cls.__name__.lower()} {name}")
                out[name] = np.full(count, number)
                continue
            out[name] = cls.check(name, field.coerce(value, count, f"{cls.__name__}.{name}"))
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


def _plain_number(field: Field, value: Any, owner: Parameters, name: str) -> np.float64 | None:
    """``value`` as the field's number when it is a plain float or int of a scalar float field
    (checked by Field.scalar's bounds test, inline: its message is made only when it fails);
    None when it is anything else (then numpy coerces and checks it)."""
    if type(value) not in (float, int) or field.dtype is not np.float64 or field.shape:
        return None
    number = float(value)
    low, high = field._bounds_cached
    if not low <= number <= high:
        field.scalar(number, f"{type(owner).__name__.lower()} {name}")  # raises
    return np.float64(number)


def _field_property(name: str, field: Field) -> property:
    def get(self: Parameters) -> Any:
        binding = self._binding
        value = self._values[name] if binding is None else binding.get(name)
        return value.item() if isinstance(value, np.generic) else value

    def put(self: Parameters, value: Any) -> None:
        field = self.FIELDS[name]
        array = _plain_number(field, value, self, name)
        if array is None:
            array = self.check(name, field.coerce(value, 1, f"{type(self).__name__}.{name}"))[0]
        if self._binding is None:
            self._values[name] = array
        else:
            self._binding.set(name, array)

    return property(get, put, doc=f"{name}, {field.unit}" if field.unit else name)


class StateHandle(Protocol):
    """Where a bound state component's vector lives: a row of a world column."""

    def view(self) -> np.ndarray: ...


class StateVector:
    """A 3-vector of changing state: position (m), velocity (m/s) or force (N); float64 (3,)."""

    __slots__ = ("_handle", "_value")

    def __init__(self, x: Any = 0.0, y: float = 0.0, z: float = 0.0) -> None:
        if type(x) is np.ndarray and x.shape == (3,):  # a row of an array: the common case
            self._value = x.astype(np.float64)  # (a copy, as vector3 makes)
        else:
            source = x if np.ndim(x) == 1 else (x, y, z)
            self._value = vector3(source, type(self).__name__)
        self._handle: StateHandle | None = None

    @property
    def value(self) -> np.ndarray:
        """float64 (3,): once in a world, a view of the entity's row in the world's column."""
        return self._value if self._handle is None else self._handle.view()

    @value.setter
    def value(self, new: Any) -> None:
        vector = vector3(new, type(self).__name__)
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
