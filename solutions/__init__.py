"""Reference implementations of the lab's exercises (instructors only).

``solutions/<topic>.py`` is the single source of ``exercises/<topic>.py``:
``labkit release`` replaces every block between ``# BEGIN SOLUTION`` and
``# END SOLUTION`` with a ``NotImplementedError`` stub. This package is never
part of a student release.
"""
