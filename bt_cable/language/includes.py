"""`include: {file, params, name}`: subtrees from other files, their params overridden."""

from __future__ import annotations

import dataclasses
import os

from bt_cable.errors import Diagnostic, Location
from bt_cable.language.context import Checker, FileContext
from bt_cable.language.dataflow import read_data_ref
from bt_cable.language.header import read_header
from bt_cable.language.references import (
    PARAM_NAME,
    ParamValue,
    Scope,
    did_you_mean,
    display_name_problem,
    reference_name,
)
from bt_cable.language.spec import NodeSpec
from bt_cable.yaml_source import YMapping, YNode, YScalar, describe

INCLUDE_KEYS = ("file", "params", "name")


def include_display(including: str, file: str) -> str:
    """The display name of `file` included from the file displayed as `including`."""
    return os.path.normpath(os.path.join(os.path.dirname(including), file))


def expand_include(
    checker: Checker, key: YScalar, body: YNode | None, ctx: FileContext
) -> NodeSpec | None:
    """Validate an include site and the included file; return the included root node."""
    if not isinstance(body, YMapping):
        checker.error(key.loc, "include needs a mapping {file: <path>, params: {...}, "
                      "name: <display name>}")
        return None
    ok = True
    for item_key, _ in body.items:
        if item_key.value not in INCLUDE_KEYS:
            ok = False
            hint = did_you_mean(str(item_key.value), INCLUDE_KEYS)
            checker.error(item_key.loc, f"unknown key '{item_key.value}' in include"
                          + (hint or f" (expected: {', '.join(INCLUDE_KEYS)})"))
    name: str | None = None
    name_node = body.get("name")
    if name_node is not None:
        if (isinstance(name_node, YScalar) and isinstance(name_node.value, str)
                and name_node.value.strip()):
            name = name_node.value.strip()
            problem = display_name_problem(name)
            if problem is not None:
                ok = False
                checker.error(name_node.loc, f"'name' of include {problem}")
        else:
            ok = False
            checker.error(name_node.loc, "'name' of include must be a non-empty string, got "
                          f"{describe(name_node)}")
    file_node = body.get("file")
    if file_node is None:
        checker.error(key.loc, "include needs 'file' (a path relative to this file)")
        return None
    if not (isinstance(file_node, YScalar) and isinstance(file_node.value, str)
            and file_node.value.strip()):
        checker.error(file_node.loc, "'file' of include must be a path string, got "
                      f"{describe(file_node)}")
        return None
    file = file_node.value.strip()
    path = (ctx.header.path.parent / file).resolve()
    display = include_display(ctx.header.display, file)
    chain_paths = [p for p, _ in ctx.chain]
    if path in chain_paths:
        start = chain_paths.index(path)
        names = [d for _, d in ctx.chain[start:]] + [display]
        checker.error(file_node.loc, f"include cycle: {' -> '.join(names)}")
        return None
    header = read_header(path, display, checker.diagnostics)
    if header is None:
        checker.error(file_node.loc, f"include file '{file}' not found (looked for {path})")
        return None
    site = _site_params(checker, body.get("params"), header.params, display, ctx)
    if site is None:
        ok = False
    scope: Scope = {**header.params, **(site or {})}
    root = checker.root(FileContext(header=header, scope=scope,
                                    chain=(*ctx.chain, (path, display))))
    if root is None or not ok:
        return None
    return dataclasses.replace(root, name=name) if name is not None else root


def _site_params(
    checker: Checker, node: YNode | None, declared: Scope, display: str, ctx: FileContext
) -> Scope | None:
    if node is None:
        return {}
    if not isinstance(node, YMapping):
        checker.error(node.loc, f"'params' of include must be a mapping of name: value, got "
                      f"{describe(node)}")
        return None
    ok = True
    scope: Scope = {}
    for key, value in node.items:
        name = key.value
        if not isinstance(name, str) or not PARAM_NAME.match(name):
            ok = False
            checker.error(key.loc, f"invalid tree parameter name {name!r}")
            continue
        if name not in declared:
            ok = False
            hint = did_you_mean(name, declared)
            known = ", ".join(sorted(declared))
            checker.error(key.loc, f"unknown parameter '{name}' for {display}{hint}"
                          + (f" ({display} declares: {known})" if known and not hint else "")
                          + (f" ({display} declares no params)" if not known else ""))
            continue
        ref = read_data_ref(value, f"include parameter '{name}'")
        if isinstance(ref, Diagnostic):
            ok = False
            checker.diagnostics.append(ref)
            continue
        if ref is not None:  # {from: id.key}: the leaves that use it read it at run time
            scope[name] = ParamValue(ref, value.loc)
            continue
        if not isinstance(value, YScalar) or value.value is None:
            ok = False
            checker.error(value.loc, f"include parameter '{name}' must be a number, string, "
                          f"boolean or {{from: <id>.<output>}}, got {describe(value)}")
            continue
        resolved = checker.resolve(value, ctx)
        if resolved is None:
            ok = False
            continue
        referenced = value.value if isinstance(value.value, str) else None
        origin = _origin_of(referenced, ctx.scope)
        scope[name] = ParamValue(resolved.value, origin if origin is not None else value.loc)
    return scope if ok else None


def _origin_of(text: str | None, scope: Scope) -> Location | str | None:
    """Where a referenced value was set (so messages point at the real source)."""
    ref = reference_name(text)
    if ref is not None and ref in scope:
        return scope[ref].origin
    return None
