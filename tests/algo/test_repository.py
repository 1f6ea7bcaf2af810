"""The repository's own promises: CI runs the README's test command as written."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _readme_commands() -> list[str]:
    quick_start = (ROOT / "README.md").read_text(encoding="utf-8").split("## Quick start", 1)[1]
    block = quick_start.split("```bash\n", 1)[1].split("```", 1)[0]
    return [line for line in block.splitlines() if line and not line.startswith("#")]


def test_ci_runs_the_readmes_test_command_verbatim():
    _setup, test = _readme_commands()
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8").splitlines()
    assert test in ci
    assert "tox" in test


def test_no_readme_command_pip_installs_outside_a_venv():
    # PEP 668 distributions refuse `python3 -m pip install` into the system interpreter
    for command in _readme_commands():
        assert not re.search(r"(^|&&\s*)python3 -m pip install", command), command
