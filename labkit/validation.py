"""Input checks shared by the library: configurations, arrays of them, positive numbers,
the type of an argument; and read-only copies of arrays.

Student code hands these functions whatever it has: lists, arrays of the
wrong shape, NaNs. Each check returns a float array or raises a ``ValueError``
that says what was expected and what arrived.
"""

from __future__ import annotations

import math
import numbers

import numpy as np

__all__ = ["as_configuration", "as_configurations", "format_q", "frozen", "instance", "positive"]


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
