"""Make the runner tests' doubles (tests/runner/run_doubles.py) importable here."""

import sys
from pathlib import Path

_RUNNER_TESTS = str(Path(__file__).resolve().parents[1] / "runner")
if _RUNNER_TESTS not in sys.path:
    sys.path.insert(0, _RUNNER_TESTS)
