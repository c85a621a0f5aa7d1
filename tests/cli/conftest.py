"""The CLI tests' shared set-up: the runner tests' doubles (tests/runner/run_doubles.py)
importable here, and the `bt_cable` logger restored after each test (the CLIs configure
it from --log-level and BT_CABLE_LOG_LEVEL)."""

import logging
import sys
from pathlib import Path

import pytest

from bt_cable.logs import LOG_LEVEL_ENV

_RUNNER_TESTS = str(Path(__file__).resolve().parents[1] / "runner")
if _RUNNER_TESTS not in sys.path:
    sys.path.insert(0, _RUNNER_TESTS)


@pytest.fixture(autouse=True)
def restore_logging(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.delenv(LOG_LEVEL_ENV, raising=False)
    logger = logging.getLogger("bt_cable")
    monkeypatch.setattr(logger, "handlers", list(logger.handlers))
    monkeypatch.setattr(logger, "level", logger.level)
    monkeypatch.setattr(logger, "propagate", logger.propagate)
