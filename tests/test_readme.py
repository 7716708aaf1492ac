"""The README's set-up commands are the ones CI runs."""
# labkit: instructor-only

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def _bash_blocks(text: str) -> list[str]:
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", text, flags=re.S)]


def test_ci_runs_exactly_the_readme_test_command():
    readme = _bash_blocks((ROOT / "README.md").read_text())
    test_command = next(block for block in readme if "pytest" in block)
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    assert test_command in ci_lines, "the last line of .ci/run must be the README's test command"
    assert ci_lines[-1] == test_command


def test_readme_lab_command_opens_the_notebooks():
    readme = _bash_blocks((ROOT / "README.md").read_text())
    assert any("jupyter lab notebooks/" in block for block in readme)
