"""The README's commands match CI, and the documentation's examples run."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def bash_blocks(path: Path) -> list[str]:
    return [block.strip() for block in re.findall(r"```bash\n(.*?)```", path.read_text(), re.S)]


def python_blocks(path: Path) -> list[str]:
    return re.findall(r"```python\n(.*?)```", path.read_text(), re.S)


def test_readme_has_exactly_two_setup_commands_and_ci_runs_the_test_one():
    commands = bash_blocks(ROOT / "README.md")
    assert len(commands) == 2, commands
    main_job, test_command = commands
    assert main_job.startswith("pip install torch==2.13.0 -e . && ")
    assert "[tests]" in test_command and "pytest" in test_command
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    assert test_command in ci_lines, "CI must run the README's test command verbatim"


@pytest.mark.parametrize(
    "document", ["README.md", "docs/solver.md", "docs/policies.md", "docs/npg.md", "docs/envs.md", "docs/results.md"]
)
def test_python_examples_run(document):
    blocks = python_blocks(ROOT / document)
    assert blocks, f"{document} has no python example"
    for block in blocks:
        exec(compile(block, document, "exec"), {})
