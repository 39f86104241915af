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


def test_readme_has_exactly_two_setup_commands_and_ci_runs_both_verbatim():
    commands = bash_blocks(ROOT / "README.md")
    assert len(commands) == 2, commands
    main_job, test_command = commands
    assert main_job == "pip install torch==2.13.0 -e . && python train.py"  # the base install: no extras
    assert "[tests]" in test_command and "pytest" in test_command
    ci_lines = [line.strip() for line in (ROOT / ".ci" / "run").read_text().splitlines()]
    for command in (main_job, test_command):
        assert f"{command} || exit 1" in ci_lines, f"CI must run the README's command verbatim: {command}"
    main_job_line = ci_lines.index(f"{main_job} || exit 1")
    test_line = ci_lines.index(f"{test_command} || exit 1")
    assert main_job_line < test_line
    # each in its own fresh virtual environment
    assert ci_lines[main_job_line - 1] == "fresh_venv" and ci_lines[test_line - 1] == "fresh_venv"


@pytest.mark.parametrize(
    "document",
    ["README.md", "docs/solver.md", "docs/policies.md", "docs/npg.md", "docs/envs.md", "docs/results.md", "docs/extending.md"],
)
def test_python_examples_run(document):
    blocks = python_blocks(ROOT / document)
    assert blocks, f"{document} has no python example"
    for block in blocks:
        exec(compile(block, document, "exec"), {})
