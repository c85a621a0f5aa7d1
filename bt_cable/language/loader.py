"""Loading tree files: load_tree, check_tree and `--set name=value` overrides."""

from __future__ import annotations

import os
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from bt_cable.errors import ConfigurationError, Diagnostic, Location, TreeFileError
from bt_cable.language.dataflow import check_dataflow
from bt_cable.language.header import read_header
from bt_cable.language.references import PARAM_NAME, ParamValue, Scope, did_you_mean
from bt_cable.language.spec import TreeSpec
from bt_cable.language.validate import FileContext, TreeChecker
from bt_cable.nodes import default_registry
from bt_cable.registry import Registry

_SET = re.compile(r"^\s*([^=\s]+)\s*=(.*)$")


def parse_set_option(text: str) -> tuple[str, str]:
    """Split a `--set` value such as "comb.length=4cm" into ("comb.length", "4cm").

    Raises:
        ConfigurationError: If the text is not `name=value` with a valid parameter name.
    """
    match = _SET.match(text)
    if match is None or not match.group(2).strip():
        raise ConfigurationError(
            f"--set expects name=value (such as comb.length=4cm), got {text!r}"
        )
    name, value = match.group(1), match.group(2).strip()
    if not PARAM_NAME.match(name):
        raise ConfigurationError(
            f"--set {text!r}: {name!r} is not a parameter name (letters, digits, '_', '.', '-')"
        )
    return name, value


def override_value(text: str) -> Any:
    """A `--set` value as YAML would read it: "3" -> 3, "true" -> True, "4cm" -> "4cm"."""
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    return value if isinstance(value, str | int | float | bool) else text


def _default_registry() -> Registry:
    return default_registry()


def _load(
    path: str | os.PathLike[str],
    overrides: Mapping[str, str] | None,
    registry: Registry | None,
    override_locations: Mapping[str, Location] | None = None,
) -> tuple[TreeSpec | None, list[Diagnostic]]:
    registry = registry if registry is not None else _default_registry()
    checker = TreeChecker(registry)
    display = os.fspath(path)
    resolved = Path(display).resolve()
    header = read_header(resolved, display, checker.diagnostics)
    if header is None:
        checker.error(Location(display, 1, 1), f"tree file not found: {display}")
        return None, checker.diagnostics
    scope: Scope = dict(header.params)
    anchor = header.params_loc or header.anchor or Location(display, 1, 1)
    for name, text in (overrides or {}).items():
        where = (override_locations or {}).get(name)  # set in a file (a sweep's `set:`)
        if name not in header.params:
            known = ", ".join(sorted(header.params))
            checker.error(where or anchor,
                          (f"set: unknown tree parameter '{name}' of {display}" if where
                           else f"--set {name}={text}: unknown tree parameter '{name}'")
                          + did_you_mean(name, header.params)
                          + (f" (tree parameters: {known})" if known
                             else " (this tree declares no parameters)"))
            continue
        scope[name] = ParamValue(override_value(text), where or f"--set {name}={text}")
    root = checker.root(FileContext(header=header, scope=scope, chain=((resolved, display),)))
    if root is not None and not checker.diagnostics:
        checker.diagnostics.extend(check_dataflow(root, registry))
    diagnostics = sorted(
        dict.fromkeys(checker.diagnostics),
        key=lambda d: (d.location.file, d.location.line, d.location.column, d.message),
    )
    if root is None and not diagnostics:  # pragma: no cover - every None is reported
        diagnostics = [Diagnostic(anchor, "the tree has no valid root node")]
    if diagnostics or root is None:
        return None, diagnostics
    spec = TreeSpec(
        name=header.name,
        doc=header.doc,
        file=display,
        params={name: value.value for name, value in scope.items()},
        root=root,
        registry=registry,
        autonomy=header.autonomy,
    )
    return spec, diagnostics


def load_tree(
    path: str | os.PathLike[str],
    overrides: Mapping[str, str] | None = None,
    registry: Registry | None = None,
    override_locations: Mapping[str, Location] | None = None,
) -> TreeSpec:
    """Parse and validate a tree file and every file it includes.

    Args:
        path: The tree file.
        overrides: `--set` overrides of the file's own tree parameters (name -> text).
        registry: The node types to allow; default: `bt_cable.nodes.default_registry()`.
        override_locations: Where overrides were written when they come from a file (a
            sweep file's `set:`), so that their problems are reported there.

    Returns:
        The validated tree, ready for `build_tree`.

    Raises:
        TreeFileError: With every problem found, sorted by file, line and column.
    """
    spec, diagnostics = _load(path, overrides, registry, override_locations)
    if spec is None:
        raise TreeFileError(diagnostics)
    return spec


def check_tree(
    path: str | os.PathLike[str],
    overrides: Mapping[str, str] | None = None,
    registry: Registry | None = None,
) -> list[Diagnostic]:
    """Every problem in a tree file and its includes; an empty list means it is valid."""
    return _load(path, overrides, registry)[1]
