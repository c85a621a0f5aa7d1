"""The top level of one tree file: format version, name, doc, parameters and the root node."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from bt_cable.autonomy import AUTONOMY_CHOICES
from bt_cable.errors import Diagnostic, Location, quote
from bt_cable.language.references import (
    PARAM_NAME,
    ParamValue,
    Scope,
    did_you_mean,
    display_name_problem,
    has_partial_reference,
    reference_name,
)
from bt_cable.yaml_source import (
    YMapping,
    YNode,
    YScalar,
    describe,
    describe_kind,
    parse_yaml,
    read_source,
)

FORMAT_VERSION = 1
TOP_LEVEL_KEYS = ("bt_cable", "name", "doc", "autonomy", "params", "root")

#: Autonomy levels a tree may declare, lowest first.
AUTONOMY_LEVELS = AUTONOMY_CHOICES


@dataclass
class FileHeader:
    """What the top level of a tree file declares.

    Attributes:
        display: The file name used in locations.
        path: The resolved file path (the identity used for include cycles).
        name: `name:`, or the file stem.
        doc: `doc:`, or "".
        autonomy: `autonomy:` (off, low, high, full), or None when not given.
        params: The file's own parameters (defaults, when it is included).
        anchor: Where to report file-level problems (the top-level mapping).
        params_loc: Where `params:` is written, if it is.
        root: The root node as written, or None if missing.
    """

    display: str
    path: Path
    name: str
    doc: str = ""
    autonomy: str | None = None
    params: Scope = field(default_factory=dict)
    anchor: Location | None = None
    params_loc: Location | None = None
    root: YNode | None = None


def read_header(
    path: Path, display: str, diagnostics: list[Diagnostic]
) -> FileHeader | None:
    """Read and parse one tree file's top level, appending problems to `diagnostics`.

    Returns None when the file cannot be read (the caller reports that with its own
    location); otherwise a header, possibly with `root` None after errors.
    """
    try:
        text, problem = read_source(path, display, "tree file")
    except (FileNotFoundError, IsADirectoryError, NotADirectoryError):
        return None
    except OSError as error:
        diagnostics.append(Diagnostic(Location(display, 1, 1),
                                      f"cannot read tree file: {error.strerror or error}"))
        return FileHeader(display=display, path=path, name=path.stem)
    if text is None:
        if problem is not None:
            diagnostics.append(problem)
        return FileHeader(display=display, path=path, name=path.stem)
    header = FileHeader(display=display, path=path, name=path.stem,
                        anchor=Location(display, 1, 1))
    top, problems = parse_yaml(text, display)
    diagnostics.extend(problems)
    if problems and top is None:
        return header
    if top is None:
        diagnostics.append(Diagnostic(
            Location(display, 1, 1),
            "empty tree file; expected a mapping with 'bt_cable: 1' and 'root'",
        ))
        return header
    if not isinstance(top, YMapping):  # perhaps not a tree file: say what, not its text
        diagnostics.append(Diagnostic(
            top.loc,
            "a tree file must be a mapping with 'bt_cable: 1' and 'root', got "
            f"{describe_kind(top)}",
        ))
        return header
    header.anchor = top.loc
    if not _check_version(top, diagnostics):
        return header  # not a tree file (or not this version): nothing of it is echoed
    _check_keys(top, diagnostics)
    for key in ("name", "doc"):
        value = top.get(key)
        if value is None:
            continue
        if isinstance(value, YScalar) and isinstance(value.value, str) and value.value.strip():
            name_problem = (display_name_problem(value.value.strip())
                            if key == "name" else None)
            if name_problem is not None:  # the tree's name is its root's default display name
                diagnostics.append(Diagnostic(value.loc, f"'name' {name_problem}"))
                continue
            setattr(header, key, value.value.strip())
        else:
            diagnostics.append(Diagnostic(
                value.loc, f"'{key}' must be a non-empty string, got {describe(value)}"
            ))
    autonomy = top.get("autonomy")
    if autonomy is not None:
        if isinstance(autonomy, YScalar) and autonomy.value in AUTONOMY_LEVELS:
            header.autonomy = str(autonomy.value)
        else:
            diagnostics.append(Diagnostic(
                autonomy.loc, f"'autonomy' must be one of {', '.join(AUTONOMY_LEVELS)}, got "
                f"{describe(autonomy)}"))
    params = top.get("params")
    if params is not None and not (isinstance(params, YScalar) and params.value is None):
        header.params_loc = top.key("params").loc  # type: ignore[union-attr]
        header.params = _read_params(params, diagnostics)
    header.root = top.get("root")
    if header.root is None:
        diagnostics.append(Diagnostic(top.loc, "missing 'root' (the tree's root node)"))
    return header


def _check_keys(top: YMapping, diagnostics: list[Diagnostic]) -> None:
    for key, _ in top.items:
        if key.value in TOP_LEVEL_KEYS:
            continue
        hint = did_you_mean(str(key.value), TOP_LEVEL_KEYS)
        message = f"unknown top-level key '{key.value}'{hint}"
        if not hint:
            message += f" (expected: {', '.join(TOP_LEVEL_KEYS)})"
        diagnostics.append(Diagnostic(key.loc, message))


def _check_version(top: YMapping, diagnostics: list[Diagnostic]) -> bool:
    """Report a missing or wrong `bt_cable:` version; True when the version is right."""
    version = top.get("bt_cable")
    if version is None:
        diagnostics.append(Diagnostic(top.loc, "missing 'bt_cable: 1' (the format version)"))
        return False
    value = version.value if isinstance(version, YScalar) else None
    if isinstance(value, bool) or not isinstance(value, int):
        diagnostics.append(Diagnostic(
            version.loc,
            f"'bt_cable' must be the format version {FORMAT_VERSION}, got {describe(version)}",
        ))
        return False
    if value != FORMAT_VERSION:
        diagnostics.append(Diagnostic(
            version.loc,
            f"unsupported bt_cable version {quote(value)}; this loader reads version "
            f"{FORMAT_VERSION}",
        ))
        return False
    return True


def _read_params(node: YNode, diagnostics: list[Diagnostic]) -> Scope:
    if not isinstance(node, YMapping):
        diagnostics.append(Diagnostic(
            node.loc, f"'params' must be a mapping of name: value, got {describe(node)}"
        ))
        return {}
    scope: Scope = {}
    for key, value in node.items:
        name = key.value
        if not isinstance(name, str) or not PARAM_NAME.match(name):
            diagnostics.append(Diagnostic(
                key.loc,
                f"invalid tree parameter name {name!r} (use letters, digits, '_', '.', '-')",
            ))
            continue
        if not isinstance(value, YScalar):
            diagnostics.append(Diagnostic(
                value.loc,
                f"tree parameter '{name}' must be a number, string or boolean, "
                f"got {describe(value)}",
            ))
            continue
        if value.value is None:
            diagnostics.append(Diagnostic(value.loc, f"tree parameter '{name}' has no value"))
            continue
        if reference_name(value.value) is not None or has_partial_reference(value.value):
            diagnostics.append(Diagnostic(
                value.loc, f"tree parameter '{name}' cannot reference another parameter"
            ))
            continue
        scope[name] = ParamValue(value.value, value.loc)
    return scope
