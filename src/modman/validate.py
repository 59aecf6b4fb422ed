"""The one validation layer: typed checks for public entry points and file readers.

Every argument check and file reader of modman uses these, so that one rule holds everywhere:

* **numbers** are ``int``, ``float`` and numpy's integer and floating types (any
  :class:`numbers.Real`); ``bool`` (and ``np.bool_``), text, ``None`` and complex values are not;
* **integers** are ``int`` and numpy's integer types, not bools and not floats (``3.0`` is a
  number, not a count);
* **arrays** of numbers are converted to ``float64``, checked for shape and (by default)
  finiteness, and text, bools, complex values and ragged nestings are refused;
* **choices** name the valid alternatives when refused (:func:`modman.errors.one_of`);
* **poses** are ``x, y, z, qw, qx, qy, qz``: the quaternion scalar first (``w, x, y, z``), unit
  length within :data:`QUAT_TOL` and normalised after the check; in files a pose is a mapping
  with ``xyz`` and either ``quat_wxyz`` or ``rpy`` (URDF's ``Rz Ry Rx``, radians).

Validate once, at the boundary (the public call or the file reader), then pass typed values on:
the kernels inside trust what they are given.

Every check raises :class:`~modman.errors.ConfigurationError` (or the ``error`` class its caller
passes, e.g. a file reader's own :class:`~modman.errors.ModmanError` subclass) with a one-line
message that names the value and where it came from.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import numbers
from collections.abc import Callable, Iterable, Mapping
from types import EllipsisType
from typing import Any, TypeGuard, TypeVar

import numpy as np
from numpy.typing import ArrayLike, DTypeLike, NDArray

from modman.errors import ConfigurationError, ModmanError, UnknownNameError, one_of
from modman.typing import Array

__all__ = [
    "QUAT_TOL",
    "Shape",
    "array",
    "boolean",
    "check_fields",
    "choice",
    "frozen",
    "integer",
    "integer_field",
    "is_finite_real",
    "is_integer",
    "mapping",
    "number",
    "number_field",
    "pose_from_mapping",
    "pose_from_xyz_quat",
    "positive_number",
    "real_array",
    "shown",
    "unit_quaternion",
]

E = TypeVar("E", bound=ModmanError)

QUAT_TOL = 1e-3
"""How far from unit length a given quaternion may be (it is normalised after the check): loose
enough for quaternions typed with four digits (``0.7071``), tight enough to catch a wrong one."""

Shape = tuple[int | EllipsisType | None, ...]
"""An expected array shape: ints are fixed sizes, ``None`` any size, a leading ``...`` any number
of leading (batch) axes. ``(..., 7)``, ``(None, 3)``, ``(4, 4)``."""


# --- scalars ---------------------------------------------------------------------------------


def frozen(value: ArrayLike, dtype: DTypeLike = np.float64) -> NDArray[Any]:
    """A read-only C-contiguous copy of ``value`` as ``dtype``: the arrays of frozen records.

    Values already checked (this converts, it does not validate); a copy, so that nobody holding
    the original can change the record's contents.
    """
    out: NDArray[Any] = np.array(value, dtype=dtype, order="C", copy=True)
    out.setflags(write=False)
    return out


def shown(value: object, width: int = 60) -> str:
    """``repr(value)`` for an error message, at most ``width`` characters; an integer too large
    for ``repr`` (past 4300 digits Python refuses, and raises ValueError) by its size."""
    if isinstance(value, int) and not -(10**18) < value < 10**18:
        return f"an integer of {value.bit_length()} bits"
    return f"{value!r:.{width}}"


def is_finite_real(value: object) -> TypeGuard[float]:
    """True for a finite ``int``, ``float`` or numpy real scalar; False for bools and the rest.

    A 400-digit integer from a YAML or JSON file is not finite as a float: ``math.isfinite``
    raises ``OverflowError`` on it, which here means False.
    """
    if isinstance(value, bool | np.bool_) or not isinstance(value, numbers.Real):
        return False
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def is_integer(value: object) -> TypeGuard[int]:
    """True for an ``int`` or numpy integer; False for bools, floats and the rest."""
    return isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)


def number(
    value: object,
    name: str,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    error: type[E] | type[ConfigurationError] = ConfigurationError,
) -> float:
    """``value`` as a float, checked to be a finite real number in ``[low, high]``.

    Args:
        value: The value to check.
        name: What it is, for the message (``"speed"``, ``"task.yaml, goal 'pick': tol"``).
        low: Smallest allowed value (none by default).
        high: Largest allowed value (none by default).
        low_open: ``low`` itself is not allowed (``> low`` rather than ``>= low``).
        error: The exception class to raise.

    Raises:
        ConfigurationError: (or ``error``) ``value`` is not such a number.
    """
    v = float(value) if is_finite_real(value) else math.nan
    ok = not math.isnan(v)
    if ok and low is not None:
        ok = v > low if low_open else v >= low
    if ok and high is not None:
        ok = v <= high
    if not ok:
        raise error(f"{name} must be {_range_text('number', low, high, low_open)}, got {shown(value)}")
    return v


def positive_number(value: object, name: str, *, allow_zero: bool = False) -> float:
    """``value`` as a float, checked to be a finite real number > 0 (or >= 0 with ``allow_zero``).

    Any :class:`numbers.Real` is accepted (``np.float32``, ``np.int64``, ...), but not ``bool``:
    ``True`` as a speed is a mistake, not 1 m/s.

    Raises:
        ConfigurationError: ``value`` is not such a number.
    """
    if not (is_finite_real(value) and (value >= 0.0 if allow_zero else value > 0.0)):
        kind = "non-negative" if allow_zero else "positive"
        raise ConfigurationError(f"{name} must be a {kind} number, got {shown(value)}")
    return float(value)


def integer(
    value: object,
    name: str,
    *,
    low: int | None = None,
    high: int | None = None,
    error: type[E] | type[ConfigurationError] = ConfigurationError,
) -> int:
    """``value`` as an int, checked to be an integer (numpy's too, not a bool) in ``[low, high]``.

    Raises:
        ConfigurationError: (or ``error``) ``value`` is not such an integer.
    """
    v = int(value) if is_integer(value) else None
    ok = v is not None and (low is None or v >= low) and (high is None or v <= high)
    if v is None or not ok:
        raise error(f"{name} must be {_range_text('integer', low, high, False)}, got {shown(value)}")
    return v


def boolean(
    value: object, name: str, *, error: type[E] | type[ConfigurationError] = ConfigurationError
) -> bool:
    """``value`` as a bool, checked to be ``True`` or ``False`` (numpy's too): not ``0``, not ``"no"``.

    Raises:
        ConfigurationError: (or ``error``) ``value`` is not a bool.
    """
    if not isinstance(value, bool | np.bool_):
        raise error(f"{name} must be true or false, got {shown(value)}")
    return bool(value)


def choice(
    value: object,
    name: str,
    valid: Iterable[str],
    *,
    error: type[E] | type[UnknownNameError] = UnknownNameError,
) -> str:
    """``value``, checked to be one of ``valid``; the message lists the valid alternatives.

    Raises:
        UnknownNameError: (or ``error``) ``value`` is not one of them.
    """
    options = tuple(valid)
    if not isinstance(value, str) or value not in options:
        raise error(f"unknown {name} {shown(value)}, {one_of(options)}")
    return value


# --- declared fields of options values -----------------------------------------------------

_RULE = "modman.validate.rule"
_LABEL = "modman.validate.label"


def number_field(
    default: float,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    label: str | None = None,
) -> Any:
    """A dataclass field holding a number in ``[low, high]``, checked by :func:`check_fields`.

    The range is declared beside the field, as pydantic's ``Field(ge=..., le=...)``, so that an
    options value states its rules once::

        @dataclass(frozen=True, kw_only=True)
        class Options:
            step: float = number_field(1.0, low=0.0, low_open=True, high=100.0)

            def __post_init__(self) -> None:
                check_fields(self, error=MyError)

    Args:
        default: The field's default.
        low: Smallest allowed value (none by default).
        high: Largest allowed value (none by default).
        low_open: ``low`` itself is not allowed.
        label: The name in messages (default: the field's name).
    """
    rule = functools.partial(number, low=low, high=high, low_open=low_open)
    return dataclasses.field(default=default, metadata={_RULE: rule, _LABEL: label})


def integer_field(
    default: int, *, low: int | None = None, high: int | None = None, label: str | None = None
) -> Any:
    """A dataclass field holding an integer in ``[low, high]``, checked by :func:`check_fields`."""
    rule = functools.partial(integer, low=low, high=high)
    return dataclasses.field(default=default, metadata={_RULE: rule, _LABEL: label})


def check_fields(obj: object, *, error: type[E] | type[ConfigurationError] = ConfigurationError) -> None:
    """Check every field of the dataclass ``obj`` declared by :func:`number_field` or
    :func:`integer_field`, and store its value as a plain ``float`` or ``int`` (frozen records
    too: this is meant for their ``__post_init__``).

    Raises:
        ConfigurationError: (or ``error``) the first field out of its declared range.
    """
    for f in dataclasses.fields(obj):  # type: ignore[arg-type]
        rule: Callable[..., object] | None = f.metadata.get(_RULE)
        if rule is not None:
            value = rule(getattr(obj, f.name), f.metadata[_LABEL] or f.name, error=error)
            object.__setattr__(obj, f.name, value)


def _bound(v: float) -> str:
    return str(v) if isinstance(v, int) else f"{v:g}"


def _range_text(kind: str, low: float | None, high: float | None, low_open: bool) -> str:
    if low is None and high is None:
        return f"a finite {kind}" if kind == "number" else f"an {kind}"
    article = "a" if kind == "number" else "an"
    if low is not None and high is not None:
        return f"{article} {kind} {'in (' if low_open else 'in ['}{_bound(low)}, {_bound(high)}]"
    if low is not None:
        if low == 0 and low_open:
            return f"a positive {kind}"
        if low == 0:
            return f"a non-negative {kind}"
        return f"{article} {kind} {'>' if low_open else '>='} {_bound(low)}"
    assert high is not None
    return f"{article} {kind} <= {_bound(high)}"


# --- arrays ----------------------------------------------------------------------------------


def real_array(value: ArrayLike, name: str) -> Array:
    """``value`` as a float64 array of any shape, checked to hold real numbers only.

    Strings (which numpy would parse: ``"1.5"``), booleans, complex numbers, ``None`` and ragged
    nestings are rejected; shape and finiteness are left to the caller (or use :func:`array`).

    Raises:
        ConfigurationError: ``value`` is not an array of real numbers.
    """
    if type(value) is np.ndarray and value.dtype == np.float64:
        return value  # the common case: nothing to convert or check

    def bad() -> ConfigurationError:  # built only when raised: the repr of a large array is slow
        return ConfigurationError(f"{name} must be real numbers, got {shown(value)}")

    try:
        raw = np.asarray(value)
    except (TypeError, ValueError):  # ragged nesting
        raise bad() from None
    if raw.dtype.kind == "O" and all(
        isinstance(x, numbers.Real) and not isinstance(x, bool | np.bool_) for x in raw.flat
    ):  # e.g. Fraction objects: real, but numpy keeps them as objects
        try:
            raw = raw.astype(np.float64)
        except OverflowError:  # a huge integer object
            raise bad() from None
    if raw.dtype.kind not in "iuf":
        raise bad()
    if not isinstance(value, np.ndarray) and raw.ndim and _holds_a_bool(value):
        raise bad()  # numpy reads [1, True, 2] as integers: a bool among numbers is still no number
    return np.asarray(raw, dtype=np.float64)


def _holds_a_bool(value: object) -> bool:
    """True when a (nested) list or tuple holds a bool anywhere."""
    stack = [value]
    while stack:
        x = stack.pop()
        if isinstance(x, bool | np.bool_):
            return True
        if isinstance(x, list | tuple):
            stack.extend(x)
    return False


def array(
    value: ArrayLike,
    name: str,
    shape: Shape | None = None,
    *,
    finite: bool = True,
    error: type[E] | type[ConfigurationError] = ConfigurationError,
) -> Array:
    """``value`` as a float64 array, checked to be real numbers of ``shape`` (and finite).

    Args:
        value: Anything numpy reads as an array.
        name: What it is, for the message.
        shape: The expected shape (see :data:`Shape`); any shape when ``None``.
        finite: Refuse NaN and infinities.
        error: The exception class to raise.

    Raises:
        ConfigurationError: (or ``error``) not real numbers, the wrong shape, or not finite.
    """
    try:
        arr = real_array(value, name)
    except ConfigurationError as exc:
        if error is ConfigurationError:
            raise
        raise error(str(exc)) from None
    if shape is not None and not _shape_ok(arr.shape, shape):
        raise error(f"{name} must have shape {_shape_text(shape)}, got {arr.shape}")
    if finite and not np.isfinite(arr).all():
        raise error(f"{name} must be finite (no NaN or inf)")
    return arr


def _shape_ok(got: tuple[int, ...], want: Shape) -> bool:
    if want and want[0] is Ellipsis:
        tail = want[1:]
        if len(got) < len(tail):
            return False
        got = got[len(got) - len(tail) :]
        want = tail
    return len(got) == len(want) and all(w is None or g == w for g, w in zip(got, want, strict=True))


def _shape_text(shape: Shape) -> str:
    parts = ["..." if s is Ellipsis else "N" if s is None else str(s) for s in shape]
    return f"({parts[0]},)" if len(parts) == 1 else f"({', '.join(parts)})"


# --- poses -----------------------------------------------------------------------------------


def unit_quaternion(
    quat: ArrayLike, name: str, *, error: type[E] | type[ConfigurationError] = ConfigurationError
) -> Array:
    """``(..., 4)`` quaternions ``w, x, y, z``, checked to be unit length within :data:`QUAT_TOL`
    and returned normalised.

    Raises:
        ConfigurationError: (or ``error``) not ``(..., 4)`` finite numbers, or not unit length.
    """
    q = array(quat, name, (..., 4), error=error)
    norm = np.linalg.norm(q, axis=-1)
    bad = np.flatnonzero(np.abs(norm - 1.0) > QUAT_TOL)
    if len(bad):
        k = int(bad[0])
        at = f"{name}, row {k + 1}" if q.ndim > 1 else name
        raise error(
            f"{at}: the quaternion (qw, qx, qy, qz) must be unit length within {QUAT_TOL:g}, "
            f"has length {float(norm.flat[k]):.6g}"
        )
    return q / norm[..., None]  # type: ignore[no-any-return]


def pose_from_xyz_quat(
    values: ArrayLike, name: str, *, error: type[E] | type[ConfigurationError] = ConfigurationError
) -> Array:
    """``(..., 7)`` rows ``x, y, z, qw, qx, qy, qz`` as ``(..., 4, 4)`` poses.

    Raises:
        ConfigurationError: (or ``error``) not ``(..., 7)`` finite numbers, or a quaternion that
            is not unit length within :data:`QUAT_TOL`.
    """
    from modman import so3

    v = array(values, name, (..., 7), error=error)
    quat = unit_quaternion(v[..., 3:7], name, error=error)
    T = np.zeros((*v.shape[:-1], 4, 4))
    T[..., :3, :3] = so3.from_quaternion(quat)
    T[..., :3, 3] = v[..., :3]
    T[..., 3, 3] = 1.0
    return T


POSE_KEYS = ("xyz", "quat_wxyz", "rpy")
"""The keys of a pose in a file: a position and at most one of the two orientations."""


def pose_from_mapping(
    entry: object,
    where: str,
    *,
    error: type[E] | type[ConfigurationError] = ConfigurationError,
    require_orientation: bool = False,
    extra_keys: Iterable[str] = (),
) -> tuple[Array, bool]:
    """A pose from a file's mapping ``{xyz: [x, y, z], quat_wxyz: [w, x, y, z] | rpy: [r, p, y]}``.

    Args:
        entry: The mapping read from the file.
        where: Where it is (``"task.yaml, goal 'pick'"``), for the message.
        error: The exception class to raise.
        require_orientation: Refuse a mapping without ``quat_wxyz`` or ``rpy``.
        extra_keys: Other keys the caller reads from the same mapping (not refused here).

    Returns:
        ``(T (4, 4), has_orientation)``; without an orientation ``T``'s rotation is the identity.

    Raises:
        ConfigurationError: (or ``error``) not a mapping, an unknown key, a missing ``xyz``, both
            orientations, or a bad vector or quaternion.
    """
    from modman import se3, so3

    allowed = (*POSE_KEYS, *extra_keys)
    if not isinstance(entry, Mapping):
        raise error(f"{where}: must be a mapping with keys {', '.join(POSE_KEYS)}")
    unknown = sorted(str(k) for k in entry if k not in allowed)
    if unknown:
        raise error(f"{where}: unknown key {unknown[0]!r}, {one_of(allowed)}")
    if entry.get("xyz") is None:
        raise error(f"{where}: missing key 'xyz' (the position [x, y, z] in metres)")
    xyz = array(entry["xyz"], f"{where}, 'xyz'", (3,), error=error)
    has_q, has_rpy = entry.get("quat_wxyz") is not None, entry.get("rpy") is not None
    if has_q and has_rpy:
        raise error(f"{where}: give either 'quat_wxyz' or 'rpy', not both")
    if require_orientation and not (has_q or has_rpy):
        raise error(f"{where}: needs an orientation, 'quat_wxyz' or 'rpy'")
    T = np.eye(4)
    if has_q:
        T[:3, :3] = so3.from_quaternion(
            unit_quaternion(entry["quat_wxyz"], f"{where}, 'quat_wxyz'", error=error)
        )
    elif has_rpy:
        rpy = array(entry["rpy"], f"{where}, 'rpy'", (3,), error=error)
        T = se3.from_xyz_rpy(tuple(xyz), tuple(rpy))
    T[:3, 3] = xyz
    return T, has_q or has_rpy


def mapping(
    entry: object,
    where: str,
    keys: Iterable[str],
    *,
    required: Iterable[str] = (),
    error: type[E] | type[ConfigurationError] = ConfigurationError,
) -> Mapping[str, Any]:
    """``entry``, checked to be a mapping with only ``keys`` and every one of ``required``.

    Raises:
        ConfigurationError: (or ``error``) not a mapping, an unknown key (the valid ones listed),
            or a missing key.
    """
    valid = tuple(keys)
    if not isinstance(entry, Mapping):
        raise error(f"{where}: must be a mapping with keys {', '.join(valid)}")
    unknown = sorted(str(k) for k in entry if k not in valid)
    if unknown:
        raise error(f"{where}: unknown key {unknown[0]!r}, {one_of(valid)}")
    for key in required:
        if key not in entry:
            raise error(f"{where}: missing key {key!r}")
    return entry
