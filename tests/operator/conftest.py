"""Fixtures for the operator tests: leaves registered, a pipe for stdin, run doubles."""

from __future__ import annotations

import io
import os
import sys
from collections.abc import Iterator
from pathlib import Path
from typing import TextIO

import pytest

import bt_cable.leaves  # noqa: F401  (registers the leaves)

_RUNNER_TESTS = str(Path(__file__).resolve().parents[1] / "runner")  # run_doubles.py
if _RUNNER_TESTS not in sys.path:
    sys.path.insert(0, _RUNNER_TESTS)


@pytest.fixture
def stdin_pipe() -> Iterator[tuple[TextIO, TextIO]]:
    """(reader, writer): the reader is the operator's stdin, the test types into the writer."""
    read_fd, write_fd = os.pipe()
    reader = os.fdopen(read_fd, "r", buffering=1, encoding="utf-8")
    writer = os.fdopen(write_fd, "w", buffering=1, encoding="utf-8")
    yield reader, writer
    writer.close()
    reader.close()


@pytest.fixture
def stdout() -> io.StringIO:
    return io.StringIO()
