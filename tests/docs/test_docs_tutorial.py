"""docs/tutorial.md: every command runs, with the exit status and the output it shows."""

from __future__ import annotations

import os
import re
import subprocess
import sys
from dataclasses import dataclass, field
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]
TUTORIAL = ROOT / "docs" / "tutorial.md"
_STATUS = re.compile(r"#\s*exit\s+(\d+)\s*$")


@dataclass
class Step:
    """One `$ command` of a console block: its text, expected status and output lines."""

    command: str
    line: int
    status: int = 0
    output: list[str] = field(default_factory=list)


def tutorial_steps(text: str) -> list[Step]:
    """The commands of every ```console block, in order (heredocs included)."""
    steps: list[Step] = []
    lines = text.splitlines()
    i, in_block = 0, False
    while i < len(lines):
        line = lines[i]
        if line.startswith("```"):
            in_block = line.strip() == "```console" if not in_block else False
        elif in_block and line.startswith("$ "):
            command, start = line[2:], i + 1
            heredoc = re.search(r"<<'(\w+)'", command)
            if heredoc:
                while lines[i + 1] != heredoc.group(1):
                    i += 1
                    command += "\n" + lines[i]
                i += 1
                command += "\n" + lines[i]
            status = _STATUS.search(command.splitlines()[0])
            steps.append(Step(command, start, int(status.group(1)) if status else 0))
        elif in_block:
            steps[-1].output.append(line)
        i += 1
    return steps


def shows(expected: list[str], actual: list[str]) -> str | None:
    """None when `actual` holds the expected lines in order ('...' skips lines; a line
    ending in '...' matches its beginning), else the first expected line not found."""
    at = 0
    for want in expected:
        if want == "...":
            continue
        prefix = want[:-3] if want.endswith("...") else None
        while at < len(actual) and not (actual[at].startswith(prefix) if prefix is not None
                                        else actual[at] == want):
            at += 1
        if at == len(actual):
            return want
        at += 1
    return None


def test_the_tutorial_has_steps() -> None:
    steps = tutorial_steps(TUTORIAL.read_text())
    commands = [s.command.split()[0] for s in steps]
    assert commands.count("bt-run") >= 3 and commands.count("bt-eval") >= 3
    assert any(s.status == 2 for s in steps) and any(s.status == 1 for s in steps)


def test_shows_matches_in_order() -> None:
    assert shows(["a", "...", "c..."], ["a", "b", "cde"]) is None
    assert shows(["c", "a"], ["a", "b", "c"]) == "a"


@pytest.mark.sim
def test_every_tutorial_command_runs_as_shown(tmp_path: Path) -> None:
    (tmp_path / "trees").symlink_to(ROOT / "trees")
    bin_dir = Path(sys.executable).parent
    env = {**os.environ, "PATH": f"{bin_dir}{os.pathsep}{os.environ.get('PATH', '')}",
           "PYTHONPATH": str(ROOT), "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "NO_COLOR": "1"}
    for step in tutorial_steps(TUTORIAL.read_text()):
        done = subprocess.run(["bash", "-c", step.command], cwd=tmp_path, env=env,
                              capture_output=True, text=True, timeout=600)
        where = f"docs/tutorial.md:{step.line}: {step.command.splitlines()[0]}"
        assert done.returncode == step.status, (
            f"{where}: exit status {done.returncode}, expected {step.status}\n"
            f"{done.stdout}\n{done.stderr}")
        missing = shows(step.output, (done.stdout + done.stderr).splitlines())
        assert missing is None, f"{where}: the output lacks {missing!r}:\n{done.stdout}" \
                                f"\n{done.stderr}"
