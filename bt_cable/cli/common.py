"""What the command-line tools share: exit statuses, a parser that raises, error handling."""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable
from typing import NoReturn

from bt_cable.errors import BtCableError, ConfigurationError, TreeFileError

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


class UsageError(ConfigurationError):
    """Bad command-line arguments (exit status 2)."""


class ArgParser(argparse.ArgumentParser):
    """An ArgumentParser that raises UsageError instead of exiting, so `main` returns."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def error(prog: str, message: str, status: int) -> int:
    """Print `<prog>: error: <message>` to stderr and return `status`."""
    print(f"{prog}: error: {message}", file=sys.stderr)
    return status


def run_guarded(prog: str, action: Callable[[], int], *, debug: bool,
                interrupted: str = "interrupted") -> int:
    """Run a CLI action, turning every exception into a message and an exit status.

    Tree-file errors print each located diagnostic and bad input any other BtCableError
    (exit 2); Ctrl-C prints `interrupted` (exit 1); a reader that closed the pipe ends
    quietly (exit 0); anything else is an internal error (exit 1). Tracebacks only when
    `debug`.
    """
    try:
        return action()
    except TreeFileError as exc:
        if debug:
            traceback.print_exc()
        for diagnostic in exc.diagnostics:
            print(f"{prog}: error: {diagnostic}", file=sys.stderr)
        return EXIT_USAGE
    except BtCableError as exc:
        if debug:
            traceback.print_exc()
        return error(prog, str(exc), EXIT_USAGE)
    except KeyboardInterrupt:
        return error(prog, interrupted, EXIT_FAILED)
    except BrokenPipeError:  # e.g. `bt-run --list-nodes | head`: the reader left
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
        return EXIT_OK
    except Exception as exc:
        if debug:
            traceback.print_exc()
        return error(prog, f"internal error: {type(exc).__name__}: {exc}"
                     + ("" if debug else " (rerun with --debug for the traceback)"),
                     EXIT_FAILED)
