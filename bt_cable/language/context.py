"""Validation state shared by the node checker (validate.py) and includes (includes.py)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

from bt_cable.errors import Diagnostic, Location
from bt_cable.language.header import FileHeader
from bt_cable.language.references import Scope
from bt_cable.language.spec import NodeSpec
from bt_cable.yaml_source import YNode


@dataclass
class FileContext:
    """Validation state for one file (one include instance).

    Attributes:
        header: The file's top level.
        scope: Tree parameters visible in this file (defaults plus overrides).
        chain: Resolved paths and display names of the include chain, this file last.
        ids: Node ids seen in this file -> where first written.
    """

    header: FileHeader
    scope: Scope
    chain: tuple[tuple[Path, str], ...]
    ids: dict[str, Location] = field(default_factory=dict)


@dataclass(frozen=True)
class Resolved:
    """A value after `${ref}` substitution; `note` says where a referenced value came from."""

    value: Any
    note: str = ""


class Checker(Protocol):
    """What an include asks of the checker validating the including file
    (`bt_cable.language.validate.TreeChecker`)."""

    diagnostics: list[Diagnostic]

    def error(self, loc: Location, message: str) -> None:
        """Report a problem at `loc`."""

    def root(self, ctx: FileContext) -> NodeSpec | None:
        """Validate the root node of the file in `ctx`."""

    def resolve(self, node: YNode, ctx: FileContext) -> Resolved | None:
        """Substitute a whole-value `${ref}`; None (after reporting) if it cannot be."""
