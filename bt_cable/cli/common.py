"""What the command-line tools share: exit statuses and an argument parser that raises."""

from __future__ import annotations

import argparse
from typing import NoReturn

from bt_cable.errors import ConfigurationError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(ConfigurationError):
    """Bad command-line arguments (exit status 2)."""


class ArgParser(argparse.ArgumentParser):
    """An ArgumentParser that raises UsageError instead of exiting, so `main` returns."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)
