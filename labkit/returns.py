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
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

__all__ = ["ReturnType", "by_tag", "by_value", "register_return_type", "registered"]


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
