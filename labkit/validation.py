"""Input checks shared by the library: configurations, arrays of them, arrays of a given
shape, positive numbers, whole numbers, the type of an argument; and read-only copies of
arrays.

Student code hands these functions whatever it has: lists, arrays of the
wrong shape, NaNs. Each check returns a float array or raises a ``ValueError``
that says what was expected and what arrived.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = [
    "as_array",
    "as_configuration",
    "as_configurations",
    "format_q",
    "frozen",
    "instance",
    "positive",
    "whole",
]


def as_configuration(value, dof: int, name: str = "q") -> np.ndarray:
    """``value`` as a new finite float array of shape (dof,)."""
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be {dof} numbers, got {value!r}") from error
    if array.shape != (dof,):
        raise ValueError(f"{name} must have shape ({dof},), got shape {array.shape}")
    # A NaN or inf anywhere makes the sum non-finite; cheaper than np.isfinite().all().
    if not math.isfinite(array.sum()):
        raise ValueError(f"{name} must be finite, got {np.array2string(array, precision=4)}")
    return array


def as_configurations(values, dof: int, name: str = "qs") -> np.ndarray:
    """``values`` as a finite float array of shape (N, dof)."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be an (N, {dof}) array of numbers") from error
    if array.ndim != 2 or array.shape[1] != dof:
        raise ValueError(f"{name} must have shape (N, {dof}), got shape {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name} must be finite")
    return array


def _spec(shape: tuple) -> str:
    """``(None, 2)`` → ``"(N, 2)"``, ``(..., 3)`` → ``"(..., 3)"``, ``(3,)`` → ``"(3,)"``."""
    letters = iter("NMK")
    parts = ["..." if s is Ellipsis else next(letters) if s is None else str(s) for s in shape]
    return f"({parts[0]},)" if len(parts) == 1 else f"({', '.join(parts)})"


def as_array(value, name: str, shape: tuple, *, finite: bool = True) -> np.ndarray:
    """``value`` as a float array of ``shape``, else a ``ValueError`` that shows the shape
    expected and the one given.

    ``shape`` has one entry per axis: a size, or None for any size; an ``...`` first allows
    any leading axes (``(..., 3)``: one point in space or an array of them). With ``finite``
    (the default) a NaN or an infinity is refused too. No copy is made where ``value`` is
    already a float array (:func:`as_configuration` makes one).
    """
    try:
        array = np.asarray(value, dtype=float)
    except (TypeError, ValueError) as error:
        raise ValueError(
            f"{name} must be numbers of shape {_spec(shape)}, got {value!r}"
        ) from error
    if shape and shape[0] is Ellipsis:
        tail = shape[1:]
        fits = array.ndim >= max(len(tail), 1) and all(
            want is None or have == want
            for have, want in zip(array.shape[array.ndim - len(tail) :], tail, strict=True)
        )
    else:
        fits = array.ndim == len(shape) and all(
            want is None or have == want for have, want in zip(array.shape, shape, strict=True)
        )
    if not fits:
        raise ValueError(f"{name} must have shape {_spec(shape)}, got shape {array.shape}")
    # A NaN or inf anywhere makes the sum non-finite (an overflow too, which isfinite confirms).
    if finite and not math.isfinite(array.sum()) and not np.isfinite(array).all():
        shown = np.array2string(array, precision=4) if array.size <= 8 else f"shape {array.shape}"
        raise ValueError(f"{name} must be finite, got {shown}")
    return array


def whole(value, name: str, least: int = 1, *, most: int | None = None) -> int:
    """``value`` as an int in ``[least, most]`` (no upper bound where ``most`` is None), else a
    ``ValueError`` that names ``name`` and the range.

    A whole number is an int or a numpy integer; a bool is not (``True`` is no count), nor a
    float such as ``3.0`` (a count that arrives as a float is usually a computed size that was
    meant to be rounded by the caller).
    """
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool | np.bool_)
    if ok:
        ok = value >= least and (most is None or value <= most)
    if not ok:
        bound = f">= {least}" if most is None else f"in [{least}, {most}]"
        raise ValueError(f"{name} must be a whole number {bound}, got {value!r}")
    return int(value)


def positive(value, name: str, unit: str = "", *, zero: bool = False) -> float:
    """``value`` as a float ``> 0`` (``>= 0`` with ``zero``), else a ``ValueError`` that names
    ``name`` and, where given, its ``unit``.

    A number is an int, a float, a numpy scalar or a 0-d numpy array of numbers; a bool is not
    (``True`` is no gain or duration), nor a string.
    """
    number = value.item() if isinstance(value, np.ndarray) and value.ndim == 0 else value
    ok = isinstance(number, numbers.Real) and not isinstance(number, bool | np.bool_)
    if ok:
        number = float(number)
        ok = math.isfinite(number) and (number > 0 or (zero and number == 0))
    if not ok:
        what = "a number >= 0" if zero else "a positive number"
        raise ValueError(f"{name} must be {what}{f' ({unit})' if unit else ''}, got {value!r}")
    return number


def instance(value, cls: type, name: str, made_by: str):
    """``value`` where it is a ``cls``; else a ``ValueError`` that says what makes one
    (``made_by``, e.g. ``"labkit.load_arm()"``)."""
    if not isinstance(value, cls):
        raise ValueError(f"{name} must be a {cls.__name__} ({made_by}), got {type(value).__name__}")
    return value


def frozen(values, dtype=float) -> np.ndarray:
    """A read-only copy of ``values`` as an array of ``dtype``: a frozen dataclass's field
    that no caller can change in place."""
    array = np.array(values, dtype=dtype)
    array.flags.writeable = False
    return array


def format_q(q) -> str:
    """A configuration (or any short vector), short, for messages."""
    return np.array2string(np.asarray(q, dtype=float), precision=3, separator=", ")
