"""Return types: the library classes a student's function may return, as plain data.

A graded function runs in the student worker and its result reaches the
grader only as plain values and numeric arrays (see
:mod:`labkit.grading.wire`). A library class that students return — a
planner's :class:`~labkit.planning.Path`, later a trajectory, a policy's
parameters, a contact plan — registers here, next to its definition, how it
becomes plain data (``to_plain``: the object → a tuple of arrays, numbers,
strings, lists and dicts) and how it is rebuilt from them (``from_plain``,
which must check what it gets and raise ``TypeError`` or ``ValueError``
otherwise). The grader then knows no topic's classes, only this registry::

    register_return_type(Path, "path", lambda p: (p.waypoints, p.stats), rebuild_path)

A robot is passed to a student's function far more often than it is returned, and it is
too big to send every time (a compiled scene is megabytes). Its class registers here as a
**simulated type** (:func:`register_simulated_type`): what a copy is built from, once per
worker (``build``: how it was loaded, or its model; ``rebuild`` makes the copy), and its
state, which is all that travels after that (``state``, ``apply_state``, ``same_state``:
the simulation state and the model fields a test may change), with the attributes set on
it since it was loaded (``extras``). :mod:`labkit.robots.base` registers its ``Robot``, so
every robot class crosses the same way; the grader reaches robots only through
:func:`simulated_type`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = [
    "ReturnType",
    "SimulatedType",
    "by_tag",
    "by_value",
    "register_return_type",
    "register_simulated_type",
    "registered",
    "simulated_type",
]


@dataclass(frozen=True)
class ReturnType:
    """How instances of ``cls`` travel: ``to_plain(obj)`` → tuple, ``from_plain(*parts)`` → obj."""

    tag: str
    cls: type
    to_plain: Callable[[Any], tuple]
    from_plain: Callable[..., Any]


_by_tag: dict[str, ReturnType] = {}
_by_class: dict[type, ReturnType] = {}


def register_return_type(
    cls: type, tag: str, to_plain: Callable[[Any], tuple], from_plain: Callable[..., Any]
) -> None:
    """Register ``cls`` under ``tag`` (a short unique name); registering again replaces it."""
    if not isinstance(cls, type):
        raise TypeError(f"register_return_type takes a class, got {cls!r}")
    if not isinstance(tag, str) or not tag.isidentifier():
        raise ValueError(f"a return type's tag must be an identifier, got {tag!r}")
    known = _by_tag.get(tag)
    if known is not None and known.cls is not cls:
        raise ValueError(
            f"the tag {tag!r} is taken by {known.cls.__qualname__}; registered tags: "
            f"{', '.join(sorted(_by_tag))}"
        )
    entry = ReturnType(tag, cls, to_plain, from_plain)
    _by_tag[tag] = _by_class[cls] = entry


def by_value(value: Any) -> ReturnType | None:
    """The registration of ``value``'s class (exact class first, then a registered base)."""
    entry = _by_class.get(type(value))
    if entry is not None:
        return entry
    for cls, entry in _by_class.items():
        if isinstance(value, cls):
            return entry
    return None


def by_tag(tag: str) -> ReturnType | None:
    """The registration under ``tag``, or None."""
    return _by_tag.get(tag)


def registered() -> list[str]:
    """The registered tags (sorted)."""
    return sorted(_by_tag)


@dataclass(frozen=True)
class SimulatedType:
    """How instances of ``cls`` (and of its subclasses) cross when they are passed: built once
    from ``build(obj)`` → ``(recipe, model)`` by ``rebuild(cls, recipe, model, state, extras)``,
    then sent as ``state(obj)`` (a dict of plain values and arrays), put back with
    ``apply_state(obj, state)`` and compared with ``same_state(a, b)``; ``extras(obj)`` is a
    dict of the attributes set on ``obj`` since it was built."""

    cls: type
    build: Callable[[Any], tuple]
    rebuild: Callable[..., Any]
    state: Callable[[Any], dict]
    apply_state: Callable[[Any, dict], None]
    same_state: Callable[[dict | None, dict | None], bool]
    extras: Callable[[Any], dict]


_simulated: dict[type, SimulatedType] = {}
#: class → its registration (or None), found once per class along its MRO
_simulated_by_class: dict[type, SimulatedType | None] = {}


def register_simulated_type(
    cls: type,
    *,
    build: Callable[[Any], tuple],
    rebuild: Callable[..., Any],
    state: Callable[[Any], dict],
    apply_state: Callable[[Any, dict], None],
    same_state: Callable[[dict | None, dict | None], bool],
    extras: Callable[[Any], dict],
) -> None:
    """Register ``cls`` (and so its subclasses) as a simulated type; again replaces it."""
    if not isinstance(cls, type):
        raise TypeError(f"register_simulated_type takes a class, got {cls!r}")
    _simulated[cls] = SimulatedType(cls, build, rebuild, state, apply_state, same_state, extras)
    _simulated_by_class.clear()


def simulated_type(cls: type) -> SimulatedType | None:
    """The registration that ``cls`` crosses by (its own or a base class's), or None."""
    try:
        return _simulated_by_class[cls]
    except KeyError:
        pass
    except TypeError:  # an unhashable "class"
        return None
    entry = next((_simulated[c] for c in getattr(cls, "__mro__", ()) if c in _simulated), None)
    _simulated_by_class[cls] = entry
    return entry
