"""Logging: every core module logs to a named logger under `bt_cable`; the CLIs set the level.

The user-facing transcript of a run (the leaf lines, the snapshot, the summary) is printed,
not logged. What is logged is for finding out what happened inside: a backend's choices,
trial lifecycles in sweep workers, the Groot2 publisher's clients. `--log-level` (default
warning) chooses what reaches stderr; sweep workers started by `spawn` read the level from
the environment variable LOG_LEVEL_ENV, which `configure_logging` sets.
"""

from __future__ import annotations

import logging
import os
import sys
from typing import TextIO

ROOT_LOGGER = "bt_cable"
LOG_LEVELS = ("debug", "info", "warning", "error")
LOG_LEVEL_ENV = "BT_CABLE_LOG_LEVEL"
DEFAULT_LEVEL = "warning"
_HANDLER_NAME = "bt_cable.cli"


def configure_logging(level: str = DEFAULT_LEVEL, prog: str = "bt-cable",
                      stream: TextIO | None = None) -> logging.Logger:
    """Send the `bt_cable` loggers at `level` and above to `stream` (default stderr).

    Lines read `<prog>: <level>: <logger>: <message>`. Calling it again replaces the
    handler (tests call `main` many times). Returns the `bt_cable` logger.

    Raises:
        ValueError: If `level` is not one of LOG_LEVELS.
    """
    if level not in LOG_LEVELS:
        raise ValueError(f"log level must be one of {', '.join(LOG_LEVELS)}, got {level!r}")
    logger = logging.getLogger(ROOT_LOGGER)
    for handler in [h for h in logger.handlers if h.get_name() == _HANDLER_NAME]:
        logger.removeHandler(handler)
    handler = logging.StreamHandler(stream if stream is not None else sys.stderr)
    handler.set_name(_HANDLER_NAME)
    handler.setFormatter(logging.Formatter(f"{prog}: %(levelname)s: %(name)s: %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(level.upper())
    os.environ[LOG_LEVEL_ENV] = level
    return logger


def configure_from_environment(prog: str) -> None:
    """In a worker process: the level its parent chose (nothing when it chose none)."""
    level = os.environ.get(LOG_LEVEL_ENV)
    if level in LOG_LEVELS and not any(h.get_name() == _HANDLER_NAME
                                       for h in logging.getLogger(ROOT_LOGGER).handlers):
        configure_logging(level, prog)
