"""The exception hierarchy: every error bt-cable raises derives from BtCableError."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from bt_cable.limits import MAX_MESSAGE_CHARS, MAX_QUOTED_CHARS, MAX_REPORTED_ERRORS


class BtCableError(Exception):
    """Root of every error raised by bt-cable."""


@dataclass(frozen=True)
class Location:
    """A position in a tree file; line and column are 1-based."""

    file: str
    line: int
    column: int

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.column}"


def shorten(text: str, limit: int = MAX_MESSAGE_CHARS) -> str:
    """`text`, cut in the middle to at most about `limit` characters when longer."""
    if len(text) <= limit:
        return text
    keep = max(limit - 40, 10)
    head, tail = keep * 3 // 4, keep // 4
    return f"{text[:head]} ...[{len(text) - head - tail} characters]... {text[-tail:]}"


def quote(value: Any, limit: int = MAX_QUOTED_CHARS) -> str:
    """`repr(value)` for a message, cut in the middle when longer than `limit`."""
    text = repr(value)
    if len(text) <= limit:
        return text
    head = limit * 2 // 3
    tail = limit - head
    return f"{text[:head]}...{text[-tail:]} ({len(text)} characters)"


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in an input file; the message is at most MAX_MESSAGE_CHARS long."""

    location: Location
    message: str

    def __post_init__(self) -> None:
        if len(self.message) > MAX_MESSAGE_CHARS:
            object.__setattr__(self, "message", shorten(self.message))

    def __str__(self) -> str:
        return f"{self.location}: {self.message}"


def format_diagnostics(
    diagnostics: Sequence[Diagnostic], limit: int = MAX_REPORTED_ERRORS
) -> list[str]:
    """The first `limit` diagnostics as lines, then "... and N more problems" if any."""
    lines = [str(d) for d in diagnostics[:limit]]
    if len(diagnostics) > limit:
        rest = len(diagnostics) - limit
        lines.append(f"... and {rest} more problem{'s' if rest != 1 else ''} "
                     f"(the first {limit} are shown)")
    return lines


class InputFileError(BtCableError):
    """An input file (tree, sweep, cell) is invalid; carries every problem found, located."""

    def __init__(self, diagnostics: Sequence[Diagnostic]) -> None:
        self.diagnostics: tuple[Diagnostic, ...] = tuple(diagnostics)
        super().__init__("\n".join(format_diagnostics(self.diagnostics)))


class TreeFileError(InputFileError):
    """A tree file (or one of its includes) is invalid; carries every problem found."""


class ParameterError(BtCableError):
    """A parameter value is ill-typed, wrongly unitted or out of range (no location yet)."""


class RegistryError(BtCableError):
    """A node type was registered twice or is unknown."""


class DeclarationError(RegistryError):
    """A node type's declaration (a Param, a slot, the class itself) is incomplete or
    contradicts itself: a programming error, raised where it is written, at import."""


class BackendError(BtCableError):
    """A backend could not be created, set up or driven."""


class RecoveryError(BackendError):
    """An arm's fault cannot be cleared from software; the message says what a person
    has to do (release the e-stop, restore the link)."""


class ConfigurationError(BtCableError):
    """A command-line or configuration value is invalid."""
