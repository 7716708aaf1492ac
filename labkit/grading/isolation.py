"""Run a submission in a worker process; the grader only ever holds proxies of it.

While grading, ``labkit.exercise(topic)`` in the graded tests returns a
:class:`ProxyModule`: its functions forward every call to a **student worker**
(:mod:`labkit.grading.worker`), a separate Python process that alone imports
the submission. So the grader process (pytest, the plugin, the test code)
never runs a line of student code, and nothing the submission does —
monkeypatching pytest or labkit, writing files, exiting, crashing, hogging
memory, flooding its output — can touch how the grader scores.

- **Arguments** travel to the worker by pickle. Functions (lambdas, closures,
  bound methods) are not sent: the worker gets a stub that calls back into
  the grader. Robots (objects of a simulated type, ``labkit.returns``: the arm,
  the quadruped) are sent once per worker and from then on only as their state
  (``labkit.robots.snapshots``), so a call with an arm costs well under a
  millisecond. Objects of a class with ``_send_once`` (values that do not
  change once built: CHOMP's obstacle cost, SCP's programme) are sent once per
  worker and then by token. While the worker answers, it and the grader share
  one core (:meth:`~labkit.grading.sandbox.WorkerProcess.share_core`).
- **Results** come back in the safe encoding of :mod:`labkit.grading.wire`
  (plain values and numeric arrays, never pickle). So do side effects on the
  arguments: the new contents of array arguments changed in place and the new
  state of robot arguments are applied to the grader's own objects, so a test
  gives the same verdict isolated and in-process. (Changes inside lists,
  dicts or other objects passed in do not come back.)
- **Random numbers**: before each test the worker's global generators
  (numpy's legacy one, ``random``) are seeded from the test's name, as the
  plugin does in-process, so the same submission always gets the same score.
- **Exceptions** come back as their type name, message and line in the
  submission, and are raised again as a :class:`~labkit.grading.feedback.StudentException`.
- **Limits**: the worker has a memory limit (``RLIMIT_AS``, default
  :data:`DEFAULT_MEMORY_LIMIT`, ``LABKIT_MEMORY_LIMIT_MB``), a file-size limit,
  a scrubbed environment, a working directory of its own and a ``sys.path``
  without the repository root. The plugin's time limit interrupts the grader
  while it waits; the worker is then killed (with everything it started) and
  a fresh one is started for the next test. A worker that dies costs the
  running test: "the Python process died while running this test: …".
- **Signatures**: the functions of ``exercises/<topic>.py`` (read with
  ``ast``, never imported) are the interface; a missing function or one whose
  parameters differ gets a clear message when a test uses it.

The pieces, one module each: :mod:`~labkit.grading.sandbox` (the worker's
folders, user and process), :mod:`~labkit.grading.template` (workers forked from a
process that has done their imports), :mod:`~labkit.grading.calls` (pickling one call's
arguments), :mod:`~labkit.grading.session` (requests, callbacks, effects,
answers), :mod:`~labkit.grading.substitutions` (the grader's functions in the place of the
submission's), :mod:`~labkit.grading.proxies` (what the tests hold) and, inside the
worker, :mod:`labkit.grading.worker` with :mod:`~labkit.grading.student_modules` (the
submission's modules) and :mod:`~labkit.grading.copies` (its copies of the grader's robots,
and the effects of a call on its arguments). This module gathers their public names.
"""

from labkit.grading.proxies import MissingFunction, ProxyFunction, ProxyModule, RemoteObject
from labkit.grading.sandbox import DEFAULT_MEMORY_LIMIT, protect_process, worker_user
from labkit.grading.session import Session, WorkerDied
from labkit.submission import SubmissionError

__all__ = [
    "DEFAULT_MEMORY_LIMIT",
    "MissingFunction",
    "ProxyFunction",
    "ProxyModule",
    "RemoteObject",
    "Session",
    "SubmissionError",
    "WorkerDied",
    "protect_process",
    "worker_user",
]
