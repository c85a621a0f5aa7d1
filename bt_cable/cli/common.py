"""What the command-line tools share: exit statuses, a parser that raises, error handling."""

from __future__ import annotations

import argparse
import os
import sys
import traceback
from collections.abc import Callable, MutableMapping, Sequence
from importlib.metadata import PackageNotFoundError, version
from typing import NoReturn

from bt_cable.errors import (
    BtCableError,
    ConfigurationError,
    Diagnostic,
    InputFileError,
    format_diagnostics,
    shorten,
)
from bt_cable.limits import MAX_MESSAGE_CHARS, MAX_REPORTED_ERRORS

EXIT_OK, EXIT_FAILED, EXIT_USAGE = 0, 1, 2


def version_text(prog: str) -> str:
    """`<prog> (bt-cable) <version>` for `--version`, from the installed distribution."""
    try:
        number = version("bt-cable")
    except PackageNotFoundError:  # pragma: no cover - run from a bare source tree
        number = "unknown (not installed)"
    return f"{prog} (bt-cable) {number}"


def choose_gl_backend(environ: MutableMapping[str, str] | None = None,
                      platform: str | None = None) -> str | None:
    """Pick MuJoCo's EGL rendering when MUJOCO_GL is unset and there is no display.

    Call it before mujoco is imported. Returns the note to print (once), or None when
    nothing was chosen (MUJOCO_GL set, a display present, or not Linux).
    """
    env = os.environ if environ is None else environ
    if env.get("MUJOCO_GL") or not (platform or sys.platform).startswith("linux"):
        return None
    if env.get("DISPLAY") or env.get("WAYLAND_DISPLAY"):
        return None
    env["MUJOCO_GL"] = "egl"
    return ("no display (DISPLAY and WAYLAND_DISPLAY unset): rendering offscreen with EGL "
            "(MUJOCO_GL=egl; set MUJOCO_GL to choose another)")


class UsageError(ConfigurationError):
    """Bad command-line arguments (exit status 2)."""


class ArgParser(argparse.ArgumentParser):
    """An ArgumentParser that raises UsageError instead of exiting, so `main` returns."""

    def error(self, message: str) -> NoReturn:
        raise UsageError(message)


def parse_args(parser: argparse.ArgumentParser, argv: Sequence[str] | None,
               prog: str, *, intermixed: bool = False) -> argparse.Namespace | int:
    """`parser.parse_args(argv)`, or the exit status to return: 2 after printing the usage
    and the error for bad arguments, `--help`'s status after the help. `intermixed`:
    positionals may come between options (`a.yaml --seed 3 b.yaml`; no subcommands)."""
    try:
        if intermixed:
            return parser.parse_intermixed_args(argv)
        return parser.parse_args(argv)
    except UsageError as exc:
        parser.print_usage(sys.stderr)
        return error(prog, str(exc), EXIT_USAGE)
    except SystemExit as exc:  # --help
        return int(exc.code or 0)


def error(prog: str, message: str, status: int) -> int:
    """Print `<prog>: error: <line>` for each line of `message` (at most
    MAX_REPORTED_ERRORS, long lines cut) to stderr; return `status`."""
    lines = message.splitlines() or [""]
    for line in lines[:MAX_REPORTED_ERRORS]:
        print(f"{prog}: error: {shorten(line, 4 * MAX_MESSAGE_CHARS)}", file=sys.stderr)
    if len(lines) > MAX_REPORTED_ERRORS:
        print(f"{prog}: error: ... and {len(lines) - MAX_REPORTED_ERRORS} more lines",
              file=sys.stderr)
    return status


def print_diagnostics(prog: str | None, diagnostics: Sequence[Diagnostic]) -> None:
    """Print located problems to stderr, at most MAX_REPORTED_ERRORS, then a count.

    Args:
        prog: Prefix each line with `<prog>: error: `; None prints the bare diagnostic.
        diagnostics: The problems, in the order to print them.
    """
    prefix = f"{prog}: error: " if prog else ""
    for line in format_diagnostics(diagnostics):
        print(f"{prefix}{line}", file=sys.stderr)


def run_guarded(prog: str, action: Callable[[], int], *, debug: bool,
                interrupted: str = "interrupted") -> int:
    """Run a CLI action, turning every exception into a message and an exit status.

    Input-file errors print their located diagnostics (at most MAX_REPORTED_ERRORS) and
    bad input any other BtCableError (exit 2); Ctrl-C prints `interrupted` (exit 1); a
    reader that closed the pipe ends quietly (exit 0); anything else is an internal error
    (exit 1). Tracebacks only when `debug`.
    """
    try:
        return action()
    except InputFileError as exc:
        if debug:
            traceback.print_exc()
        print_diagnostics(prog, exc.diagnostics)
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
