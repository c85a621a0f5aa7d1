"""bt-run --operator / --autonomy: parse-level errors and an audited run on a test backend."""

from __future__ import annotations

import io
import json
import sys
from pathlib import Path

import pytest

import bt_cable.backends as backends
from bt_cable.cli.bt_run import main


@pytest.fixture
def tree(prongs_tree: Path) -> Path:
    return prongs_tree


def test_bogus_operator_exits_2_naming_the_choices(tree: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tree), "--operator", "bogus"]) == 2
    err = capsys.readouterr().err
    assert "unknown operator 'bogus'; expected one of terminal, auto-abort" in err
    assert "script:FILE" in err


def test_bogus_autonomy_exits_2(tree: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tree), "--autonomy", "medium"]) == 2
    assert "invalid choice: 'medium'" in capsys.readouterr().err


def test_missing_script_exits_2(tree: Path, tmp_path: Path,
                                capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tree), "--operator", f"script:{tmp_path / 'nope.yaml'}"]) == 2
    assert "cannot read the operator script" in capsys.readouterr().err


def test_autonomy_run_asks_and_audits(tree: Path, tmp_path: Path,
                                      monkeypatch: pytest.MonkeyPatch,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(backends.BACKENDS, "sim", "run_doubles:create_backend")
    script = tmp_path / "answers.yaml"
    script.write_text("[continue, abort]\n")
    out = tmp_path / "run"
    status = main([str(tree), "--out", str(out), "--autonomy", "low",
                   "--operator", f"script:{script}"])
    stdout = capsys.readouterr().out
    assert status == 1
    assert "autonomy low: 2 leaf(s) ask the operator" in stdout
    assert "/Prongs/Close: operator declined" in stdout
    lines = [json.loads(line) for line in (out / "operator_audit.jsonl").read_text().splitlines()]
    assert [(line["event"], line["answer"] if line["event"] == "decision" else None)
            for line in lines] == [("request", None), ("decision", "continue"),
                                   ("request", None), ("decision", "abort")]
    assert lines[0]["node"] == "/Prongs/Open" and lines[2]["node"] == "/Prongs/Close"
    assert lines[0]["question"].startswith("About to Open (/Prongs/Open) with angle=0.5236")
    record = json.loads((out / "record.json").read_text())
    assert record["run"]["autonomy"] == "low"


def test_without_a_tty_a_tree_that_never_asks_gets_no_notice(
        tree: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    """Prongs has no operator leaf: no notice (issue 18; tests/cli/test_cli_first_hour.py
    checks that a tree with one still gets it)."""
    monkeypatch.setitem(backends.BACKENDS, "sim", "run_doubles:create_backend")
    monkeypatch.setattr(sys, "stdin", io.StringIO(""))  # not a TTY, also under `pytest -s`
    assert main([str(tree), "--out", str(tmp_path / "run")]) == 0
    assert "stdin is not a terminal" not in capsys.readouterr().out
    assert (tmp_path / "run" / "operator_audit.jsonl").read_text() == ""
