"""Root conftest: loads labkit's grading plugin and makes a plain ``pytest`` grade the reference.

pytest accepts ``pytest_plugins`` only in the rootdir's conftest, hence this
file. When ``LABKIT_SUBMISSION`` is unset and ``solutions/`` exists (the
instructors' repository), the graded tests and notebooks run against the
reference; in a student release there is no ``solutions/`` and they run
against ``exercises/``.
"""

import os
from pathlib import Path

pytest_plugins = ["labkit.grading.plugin"]

if (
    not os.environ.get("LABKIT_SUBMISSION")
    and (Path(__file__).resolve().parent / "solutions").is_dir()
):
    os.environ["LABKIT_SUBMISSION"] = "solutions"
