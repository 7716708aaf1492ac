"""Helpers for graded tests: take what a submission returns without trusting it.

A graded test converts every returned value with :func:`returned_array`
(a float copy that the submission can no longer change, with its shape and
finiteness checked) before it compares anything, and phrases each failure as
an ``AssertionError`` whose message is the feedback a student reads.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator, Mapping

import numpy as np

__all__ = [
    "Prerequisite",
    "difference_quotient",
    "fmt",
    "graded_with",
    "prerequisite",
    "returned_array",
    "untouched",
]


def _shape_text(shape: tuple[int | None, ...]) -> str:
    inner = ", ".join("n" if s is None else str(s) for s in shape)
    return f"({inner},)" if len(shape) == 1 else f"({inner})"


def returned_array(
    value, what: str, shape: tuple[int | None, ...] | None = None, finite: bool = True
) -> np.ndarray:
    """``value`` as a new float array, or an ``AssertionError`` that says what is wrong.

    ``what`` names the function (``"panda_fk"``); ``shape`` may hold ``None``
    for any length. The messages read like "panda_fk must return a (4, 4)
    array, got shape (3,)" and "the result of panda_fk contains NaN".
    """
    if value is None:
        raise AssertionError(f"{what} returned None — is a return statement missing?")
    try:
        array = np.array(value, dtype=float, copy=True)
    except (TypeError, ValueError, OverflowError):
        raise AssertionError(
            f"{what} must return an array of numbers, got a {type(value).__name__} that is not one"
        ) from None
    if shape is not None and (
        array.ndim != len(shape)
        or any(s is not None and s != a for s, a in zip(shape, array.shape, strict=False))
    ):
        raise AssertionError(
            f"{what} must return a {_shape_text(shape)} array, got shape {array.shape}"
        )
    if finite and not np.all(np.isfinite(array)):
        kind = "NaN" if np.any(np.isnan(array)) else "inf"
        raise AssertionError(f"the result of {what} contains {kind}")
    return array


def fmt(values, digits: int = 4) -> str:
    """A short, readable rendering of numbers for feedback: ``[0.1, -0.25, 1.0]``."""
    array = np.asarray(values, dtype=float)
    if array.ndim > 1:  # one line, not numpy's line per row: feedback is a sentence
        return "[" + ", ".join(fmt(row, digits) for row in array) + "]"
    return np.array2string(
        array, precision=digits, suppress_small=True, separator=", ", max_line_width=200
    )


class Prerequisite:
    """Grade a test that needs another function of the submission, naming it when it is wrong.

    ``with prerequisite("steer", "test_steer"):`` around the use of a helper
    function turns any failure inside the block — an assertion of the test or
    an exception of the submission — into "fix steer first (test_steer
    fails): …", so a wrong helper costs its dependants with a message that
    points at the cause instead of at the function under test. Call
    :meth:`check` on a small case before the real work; use the block only
    around the helper's own checks, never around the function under test.
    """

    def __init__(self, function: str, test: str):
        self.function, self.test = function, test

    def __enter__(self) -> Prerequisite:
        return self

    def __exit__(self, kind, error, traceback) -> bool:
        if error is None or not isinstance(error, Exception):
            return False  # time limits and other interrupts pass through unchanged
        from labkit.grading.feedback import describe

        detail = describe(error)
        raise AssertionError(f"fix {self.function} first ({self.test} fails): {detail}") from None


def prerequisite(function: str, test: str) -> Prerequisite:
    """See :class:`Prerequisite`."""
    return Prerequisite(function, test)


_ABSENT = object()


def untouched(module, topic: str, name: str, *args, **kwargs):
    """``module.<name>(*args, **kwargs)``, and the feedback "changed its argument … in place"
    when the call wrote into an array it was given.

    The grader keeps its own copy of every array it passes and computes its expectations from
    its own data; what a call does to an array argument comes back from the student's process
    (isolation applies it to the grader's array), so the copy shows it. Without this a
    function that overwrites its input while returning the right values is told its values
    are wrong (a reward_to_go that accumulates into its rewards: the grader would sum the
    overwritten rewards), or keeps its points while the caller's data is gone. ``topic``
    names the exercise file, whose signatures give the arguments' names.
    """
    from labkit.grading.interface import expected_interface

    names = [parameter[0] for parameter in expected_interface(topic).get(name, [])]
    kept = [
        (slot, value, value.copy())
        for slot, value in (*enumerate(args), *kwargs.items())
        if isinstance(value, np.ndarray)
    ]
    result = getattr(module, name)(*args, **kwargs)
    for slot, value, copy in kept:
        if value.shape == copy.shape and np.array_equal(value, copy, equal_nan=True):
            continue
        label = names[slot] if isinstance(slot, int) and slot < len(names) else slot
        moved = (
            np.abs(np.asarray(value, dtype=float) - copy).max()
            if value.shape == copy.shape
            else np.inf
        )
        raise AssertionError(
            f"{name} changed its argument {label} in place: after the call it differs from "
            f"what the grader passed by up to {moved:.3g}. The caller still needs its data — "
            "np.asarray of a float array and slicing give views of the caller's array, and +=, "
            "-= or assigning into them writes there: work on a copy and return a new array"
        )
    return result


@contextlib.contextmanager
def graded_with(
    module, checks: Mapping[str, Callable] | None = None, **functions: Callable
) -> Iterator[None]:
    """Grade the block with the grader's own versions of exercise functions: inside it, every
    call the submission's module makes to one of ``functions``' names reaches the grader's
    function instead of the submission's own.

    So a mistake costs its own function: a controller graded ``with graded_with(pf,
    attractive_force=grader_force)`` is judged on what it does with a right force, whatever
    the submission's ``attractive_force`` does. Isolated, the grader's functions stay in the
    grader and the worker calls them back (their code never reaches the submission); in
    process, the module's names are swapped and put back. A failed check inside the block
    says which functions were the grader's.

    ``checks`` (name → the grader's check of the submission's function, which raises when it
    is wrong) keeps the submission's own function where its check passes: a callback costs a
    round trip between the processes (62 µs, measured on 2 loaded cores; the reference's RRT
    tests took 3.7 s more with every ``steer`` a callback), so a right submission runs at its
    own speed and only a wrong helper is replaced.
    """
    checks = checks or {}
    replaced = {}
    for name, function in functions.items():
        check = checks.get(name)
        if check is not None:
            try:
                check(module)
                continue  # the submission's own is right: it stays
            except Exception:  # noqa: BLE001 - any failure of the check means "replace it"
                pass
        replaced[name] = function
    session = getattr(module, "_session", None)
    if not replaced:

        def restore() -> None:
            pass

    elif session is not None:  # a ProxyModule: the submission runs in the student worker
        topic = module._topic
        previous = dict(session.substitutes.get(topic, {}))
        session.substitute(topic, {**previous, **replaced})

        def restore() -> None:
            session.substitute(topic, previous)

    else:
        saved = {name: vars(module).get(name, _ABSENT) for name in replaced}
        for name, function in replaced.items():
            setattr(module, name, function)

        def restore() -> None:
            for name, value in saved.items():
                if value is _ABSENT:
                    vars(module).pop(name, None)
                else:
                    setattr(module, name, value)

    try:
        yield
    except AssertionError as error:
        if not replaced:
            raise
        names = ", ".join(sorted(replaced))
        raise AssertionError(
            f"{error} (graded with the grader's own {names}, since yours does not pass its own "
            "test: the mistake is in the function this test is about)"
        ) from None
    finally:
        restore()


def difference_quotient(f, x, eps: float = 1e-6, direction: int = 0) -> np.ndarray:
    """The grader's own derivative of ``f`` at ``x`` by differences, one per coordinate of ``x``.

    Along each coordinate ``f`` is sampled at ``x − ε e_j``, ``x``, ``x + ε e_j`` and
    ``np.gradient`` differentiates the samples: at the middle sample that is the central
    difference (error O(ε²)); ``direction`` +1 or −1 takes the one-sided difference ahead or
    behind instead (error O(ε)), which the warm-up's feedback recognises. The result has
    shape ``f(x).shape + x.shape`` (a gradient for a scalar ``f``, a Jacobian with one column
    per coordinate for a vector ``f``); ``f`` always gets a fresh array.
    """
    if direction not in (-1, 0, 1):
        raise ValueError(f"direction must be -1, 0 or 1, got {direction!r}")
    x = np.asarray(x, dtype=float)
    centre = np.asarray(f(x.copy()), dtype=float)
    columns = []
    for j in range(x.size):
        shift = np.zeros_like(x)
        shift.flat[j] = eps
        if direction == 0:
            samples = [f(x - shift), centre, f(x + shift)]
        elif direction > 0:
            samples = [centre, f(x + shift)]
        else:
            samples = [f(x - shift), centre]
        values = np.stack([np.asarray(v, dtype=float) for v in samples])
        slope = np.gradient(values, eps, axis=0, edge_order=1)
        columns.append(slope[1] if direction == 0 else slope[0 if direction > 0 else 1])
    return np.stack(columns, axis=-1)
