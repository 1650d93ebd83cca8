"""What a component's field holds and allows: :class:`Field`, the one place values are checked.

Every value that enters a world, through the API one at a time, in bulk, or from a scene file,
is checked by its component's :class:`Field`, so each rule (a unit, a bound, its words) is stated
once. A value a field does not allow raises :class:`FieldError`: ``what`` names the field as the
caller spelled it (``Mass.kg``, ``masses[3]``), ``reason`` says why in words a scene file's error
repeats after its file, entry and key (``must be > 0 or inf, got -0.5``).

Bounds follow from what a run can hold: positions, velocities and every other point or height a
recording draws within float32 (:data:`FLOAT32_MAX`, where the blow-up guard stops a run),
masses whose inverse is finite (:data:`MIN_MASS`), integers within int64.
"""

from __future__ import annotations

import functools
import math
import reprlib
from dataclasses import dataclass
from typing import Any

import numpy as np

FLOAT_MAX = float(np.finfo(np.float64).max)
FLOAT32_MAX = float(np.finfo(np.float32).max)
"""The largest magnitude a recording's float32 holds (3.4e38)."""
INT64_MAX = int(np.iinfo(np.int64).max)
_SMALLEST = 5e-324  # the smallest float above 0: x >= it is x > 0
_PLAIN = (float, int)
F64 = np.dtype(np.float64)


class FieldError(ValueError):
    """A value a field does not allow: ``what`` names the field, ``reason`` why (one line)."""

    def __init__(self, what: str, reason: str) -> None:
        self.what = what
        self.reason = reason
        super().__init__(f"{what}: {reason}")


_SHORT = reprlib.Repr()
_SHORT.maxlevel, _SHORT.maxlist, _SHORT.maxdict = 3, 6, 4
_SHORT.maxstring, _SHORT.maxlong, _SHORT.maxother = 60, 40, 60


def quote(value: Any) -> str:
    """``value`` as a message quotes it: its ``repr`` cut short (numpy values as Python's), an
    integer of more than 128 bits by its size."""
    if isinstance(value, np.ndarray | np.generic):
        value = value.tolist()
    if isinstance(value, int) and not isinstance(value, bool) and value.bit_length() > 128:
        return f"an integer of about {int(value.bit_length() * math.log10(2)) + 1} digits"
    try:
        return _SHORT.repr(value)
    except (RecursionError, ValueError):  # nested deeply, or an integer too long to print
        return f"a {type(value).__name__}"


def as_float(value: int | float) -> float:
    """``float(value)``; inf for an integer beyond float64 (Python's raises OverflowError)."""
    try:
        return float(value)
    except OverflowError:
        return math.inf if value > 0 else -math.inf


@dataclass(frozen=True)
class Field:
    """One field of a component: numpy ``dtype``, ``shape`` per entity, ``unit``, ``default``
    (None: required) and what values it allows.

    Float numbers must be finite unless ``allow_inf`` (then +inf is allowed too); ``within``
    bounds their magnitude, ``positive`` asks for > 0, ``minimum`` and ``maximum`` bound them
    (inclusive; ``note`` says why the minimum, ``maximum_name`` how messages spell the maximum);
    an ``ordered`` pair is a (min, max) range. Integers (int64) must be integers within
    ``minimum`` and ``maximum`` and int64. Booleans are always allowed.
    """

    dtype: Any = np.float64
    shape: tuple[int, ...] = ()
    unit: str = ""
    default: Any = None
    minimum: float | None = None
    maximum: float | None = None
    positive: bool = False
    allow_inf: bool = False
    within: float | None = None
    note: str = ""
    maximum_name: str = ""
    ordered: bool = False

    # --- one value ----------------------------------------------------------------------------

    def one(self, value: Any, what: str) -> Any:
        """One entity's value, checked: a plain float or int of a scalar float field, or a
        float64 (3,) array of a vector field (returned as a copy), against
        :attr:`bounds` without numpy (the common case: components made one at a time, or one
        number for a whole column), anything else coerced and checked by :meth:`problem`."""
        kind = type(value)
        if (kind is float or kind is int) and self.scalar_float:
            number = value if kind is float else as_float(value)
            low, high = self.bounds
            if low <= number <= high and (kind is float or number != math.inf):
                return number
            if kind is int and math.isinf(number):  # an integer is never inf
                raise FieldError(what, self._finite(quote(value)))
            raise FieldError(what, self.reason([number], number))
        if type(value) is np.ndarray and value.shape == (3,) == self.shape and value.dtype == F64:
            x, y, z = value.tolist()  # three plain comparisons: a spawn's cost, not numpy's
            low, high = self.bounds
            if low <= x <= high and low <= y <= high and low <= z <= high:
                return value.copy()
            raise FieldError(what, self.reason([x, y, z], value))
        return self.column(value, 1, what, indexed=False)[0]

    def column(self, values: Any, count: int, what: str, *, indexed: bool = True) -> np.ndarray:
        """``values`` (one value for all, or one per entity) as a fresh checked array of shape
        (count, *shape); a bad entity is named ``what[i]`` (``indexed``) or ``what``."""
        if type(values) in _PLAIN and self.scalar_float:
            number = self.one(values, what)  # one plain number for all: checked once
            column = np.empty(count)
            column.fill(number)
            return column
        array = self.coerce(values, count, what)
        problem = self.problem(array)
        if problem is not None:
            index, reason = problem
            raise FieldError(f"{what}[{index}]" if indexed else what, reason)
        return array

    def coerce(self, values: Any, count: int, what: str) -> np.ndarray:
        """``values`` (one value, or one per entity) as a fresh array of shape (count, *shape),
        unchecked; ``FieldError`` if they are no numbers of that shape."""
        array = self._array(values, what)
        shape = (count, *self.shape)
        if array.shape == self.shape or array.ndim == 0:
            return np.broadcast_to(array, shape).copy()
        if array.shape != shape:
            expected = " or ".join(str(s) for s in (self.shape or "a scalar", shape))
            raise FieldError(what, f"expected shape {expected}, got {array.shape}")
        return array.copy()

    def _array(self, values: Any, what: str) -> np.ndarray:
        if self.dtype is np.bool_:
            return np.asarray(values, dtype=np.bool_)
        if self.dtype is np.int64 and type(values) is int:  # (beyond int64 numpy makes it
            # uint64 or an object)
            if values > INT64_MAX:
                raise FieldError(what, f"must be <= {INT64_MAX} (int64), got {quote(values)}")
            if values < -INT64_MAX - 1:
                low = -INT64_MAX - 1 if self.minimum is None else int(self.minimum)
                raise FieldError(what, f"must be >= {low}, got {quote(values)}")
        try:
            array = np.asarray(values)
            if array.dtype.kind == "O":  # integers beyond int64 (and anything else)
                array = np.asarray(values, dtype=np.float64)
        except OverflowError:  # an integer beyond float64
            raise FieldError(what, self._finite(quote(values))) from None
        except (TypeError, ValueError):
            raise FieldError(what, f"must be numbers, got {quote(values)}") from None
        if self.dtype is np.int64:
            if array.dtype.kind not in "iu" or array.dtype == np.uint64:
                raise FieldError(what, f"must be an integer, got {quote(values)}")
        elif array.dtype.kind not in "iuf":
            raise FieldError(what, f"must be a number, got {quote(values)}")
        return array.astype(self.dtype, copy=False)

    # --- many values --------------------------------------------------------------------------

    def problem(self, values: np.ndarray) -> tuple[int, str] | None:
        """The first entity whose value is not allowed, and why; None if all are.

        ``values``: shape (count, *shape) of the field's dtype. Booleans are always allowed.
        """
        if self.dtype is np.bool_ or values.shape[0] == 0:
            return None
        flat = values.reshape(values.shape[0], -1)
        low, high = self.bounds
        inside = (flat >= low) & (flat <= high)  # NaN fails both: one pass for all bounds
        if self.ordered:
            inside &= flat[:, :1] <= flat[:, -1:]
        if bool(np.all(inside)):
            return None
        index = int(np.flatnonzero(~inside.all(axis=1))[0])
        return index, self.reason(flat[index].tolist(), values[index])

    def reason(self, numbers: list[float], shown: Any) -> str:
        """Why the entity whose value is ``numbers`` (flat) is not allowed, quoting ``shown``:
        the first rule it breaks, in the order finite, within, interval or sign, minimum."""
        got = f", got {quote(shown)}"
        if self.dtype is np.int64:
            if self.minimum is not None and min(numbers) < self.minimum:
                return f"must be >= {int(self.minimum)}{got}"
            return f"must be <= {int(self.maximum or INT64_MAX)}{got}"
        each = " each" if self.shape else ""
        if self.ordered:
            return f"must be finite with {self.minimum:g} <= min <= max{got}"
        if not all(math.isfinite(x) or (self.allow_inf and x == math.inf) for x in numbers):
            return self._finite(quote(shown))
        if self.within is not None and not all(abs(x) <= self.within for x in numbers):
            return f"must be within +-{self.within:.3g}{each}{got}"
        if self.maximum is not None:
            return f"must be {self._interval()}{each}{got}"
        if self.positive and not all(x > 0.0 for x in numbers):
            return f"must be > 0{' or inf' if self.allow_inf else ''}{each}{got}"
        if self.minimum is None:  # (no rule broken: not called so)
            return self._finite(quote(shown))
        note = f" ({self.note})" if self.note else ""
        return f"must be >= {self.minimum:.3g}{note}{each}{got}"

    def _finite(self, shown: str) -> str:
        return f"must be finite{' or inf' if self.allow_inf else ''}, got {shown}"

    def _interval(self) -> str:
        """``in (0, 1]``-style words for a field with a maximum (``<= max`` if no lower end)."""
        top = self.maximum_name or f"{self.maximum:g}"
        if self.positive:
            return f"in (0, {top}]"
        if self.minimum is not None:
            return f"in [{self.minimum:g}, {top}]"
        return f"<= {top}"

    @functools.cached_property
    def scalar_float(self) -> bool:
        """Whether the field holds one float64 number per entity."""
        return self.dtype is np.float64 and not self.shape

    @functools.cached_property
    def bounds(self) -> tuple[float, float]:
        """The closed interval the field's numbers must lie in: every check at once."""
        if self.dtype is np.int64:
            low = -INT64_MAX - 1 if self.minimum is None else self.minimum
            return low, INT64_MAX if self.maximum is None else self.maximum
        low, high = -FLOAT_MAX, (math.inf if self.allow_inf else FLOAT_MAX)
        if self.within is not None:
            low, high = max(low, -self.within), min(high, self.within)
        if self.positive:
            low = max(low, _SMALLEST)
        if self.minimum is not None:
            low = max(low, self.minimum)
        if self.maximum is not None:
            high = min(high, self.maximum)
        return low, high


UNIT_TOLERANCE = 4 * float(np.finfo(np.float64).eps)
"""A direction this close to unit length is taken as normalised already (dividing a normalised
vector by its computed length changes a third of them by an ulp): written out and read back, a
normalised direction keeps its bits."""
DIRECTION = Field(np.float64, shape=(3,))
"""A direction (a plane's normal, an emitter's aim): any finite non-zero vector."""


def direction(value: Any, what: str) -> np.ndarray:
    """``value`` as a float64 (3,) direction: finite, non-zero and of a length whose square
    float64 holds (so dividing by it normalises); else ``FieldError``."""
    vector: np.ndarray = DIRECTION.one(value, what)
    if not vector.any():
        raise FieldError(what, f"must be non-zero, got {quote(vector)}")
    if not math.isfinite(float(vector @ vector)):
        raise FieldError(what, f"must have a length below 1e154, got {quote(vector)}")
    return vector
