"""Named loggers under `bt_cable`, their level chosen by --log-level; the transcript apart."""

from __future__ import annotations

import io
import logging
import re
from pathlib import Path

import pytest
from ports import free_port_pair
from tree_texts import PRONGS_TREE

from bt_cable import backends
from bt_cable.cli import bt_run
from bt_cable.logs import LOG_LEVEL_ENV, configure_from_environment, configure_logging

PRONGS = PRONGS_TREE


def test_the_level_decides_what_reaches_the_stream() -> None:
    stream = io.StringIO()
    configure_logging("info", "bt-run", stream)
    configure_logging("info", "bt-run", stream)  # again: one handler, not two
    logging.getLogger("bt_cable.trial").info("clearance %d%%", 12)
    logging.getLogger("bt_cable.trial").debug("not shown")
    assert stream.getvalue() == "bt-run: INFO: bt_cable.trial: clearance 12%\n"


def test_a_worker_takes_its_parents_level(monkeypatch: pytest.MonkeyPatch) -> None:
    logger = logging.getLogger("bt_cable")
    monkeypatch.setattr(logger, "handlers", [])
    monkeypatch.setenv(LOG_LEVEL_ENV, "debug")
    configure_from_environment("bt-eval worker")
    assert logger.level == logging.DEBUG and len(logger.handlers) == 1


def test_bad_level_is_a_usage_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert bt_run.main(["--log-level", "loud", "--list-nodes"]) == 2
    assert "invalid choice: 'loud'" in capsys.readouterr().err


def test_bt_run_logs_at_info_only_when_asked(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(backends.BACKENDS, "sim", "run_doubles:create_backend")
    tree = tmp_path / "prongs.yaml"
    tree.write_text(PRONGS)
    line = "bt-run: INFO: bt_cable.exchange.groot2: Groot2 publisher on tcp port"
    port = free_port_pair()
    assert bt_run.main([str(tree), "--groot2", str(port), "--out", str(tmp_path / "a")]) == 0
    quiet = capsys.readouterr()
    assert line not in quiet.err and "outcome: success" in quiet.out  # the transcript
    assert bt_run.main([str(tree), "--groot2", str(port), "--log-level", "info",
                        "--out", str(tmp_path / "b")]) == 0
    loud = capsys.readouterr()
    assert line in loud.err and "outcome: success" in loud.out


def _without_wall_times(text: str) -> str:
    return re.sub(r"\d+\.\d+ s wall", "_ s wall", text)


def test_a_sim_run_logs_its_runner_and_backend_only_when_asked(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    """The real sim backend, small preset: --log-level debug tells what happened inside;
    the default level prints the transcript alone, the same transcript either way."""
    tree = tmp_path / "prongs.yaml"
    tree.write_text(PRONGS)
    run = [str(tree), "--scene", "small", "--snapshots", "none", "--budget", "30"]
    assert bt_run.main([*run, "--out", str(tmp_path / "quiet")]) == 0
    quiet = capsys.readouterr()
    assert bt_run.main([*run, "--out", str(tmp_path / "loud"), "--log-level", "debug"]) == 0
    loud = capsys.readouterr()
    records = [line for line in loud.err.splitlines() if line.startswith("bt-run: ")]
    for logger in ("bt_cable.runner", "bt_cable.backends", "bt_cable.sim.backend",
                   "bt_cable.recording.run_folder"):
        assert any(f": {logger}: " in line for line in records), (logger, loud.err)
    settled = next(line for line in records if "scene settled" in line)
    assert settled.startswith("bt-run: INFO: bt_cable.sim.backend: scene settled: 1.5 s simulated")
    assert any("run ended: success after" in line for line in records)
    assert not re.search(r"^bt-run: (DEBUG|INFO|WARNING): ", quiet.err, re.MULTILINE), quiet.err
    assert "outcome: success" in quiet.out
    assert _without_wall_times(loud.out).replace("loud", "quiet") == \
        _without_wall_times(quiet.out)
