"""The exception hierarchy: every error bt-cable raises derives from BtCableError."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass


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


@dataclass(frozen=True)
class Diagnostic:
    """One problem found in a tree file."""

    location: Location
    message: str

    def __str__(self) -> str:
        return f"{self.location}: {self.message}"


class TreeFileError(BtCableError):
    """A tree file (or one of its includes) is invalid; carries every problem found."""

    def __init__(self, diagnostics: Sequence[Diagnostic]) -> None:
        self.diagnostics: tuple[Diagnostic, ...] = tuple(diagnostics)
        super().__init__("\n".join(str(d) for d in self.diagnostics))


class ParameterError(BtCableError):
    """A parameter value is ill-typed, wrongly unitted or out of range (no location yet)."""


class RegistryError(BtCableError):
    """A node type was registered twice or is unknown."""


class BackendError(BtCableError):
    """A backend could not be created, set up or driven."""


class RecoveryError(BackendError):
    """An arm's fault cannot be cleared from software; the message says what a person
    has to do (release the e-stop, restore the link)."""


class ConfigurationError(BtCableError):
    """A command-line or configuration value is invalid."""
