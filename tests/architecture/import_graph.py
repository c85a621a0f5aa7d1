"""The import graph of a package, read from its source with `ast` (nothing is imported).

Every import counts, wherever it is written: at module level, inside a function, or
under `if TYPE_CHECKING:`; a lazy import hides a circle from the interpreter, not from
the reader. Importing `a.b.c` also runs `a` and `a.b`, so those packages are edges too
(except the importer's own parent packages, which are always loaded before it).
"""

from __future__ import annotations

import ast
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path


@dataclass(frozen=True)
class Import:
    """One import statement of a module.

    Attributes:
        module: The importing module.
        targets: Modules of the package it loads (with their parent packages).
        line: Line of the statement (1-based).
        in_function: True when written inside a function body.
        has_reason: True when a comment stands on its line or just above its group.
    """

    module: str
    targets: tuple[str, ...]
    line: int
    in_function: bool
    has_reason: bool


@dataclass
class ImportGraph:
    """Modules of a package (dotted name -> file) and their imports."""

    files: dict[str, Path] = field(default_factory=dict)
    imports: list[Import] = field(default_factory=list)

    def edges(self) -> dict[str, set[str]]:
        """Module -> the package modules it imports."""
        out: dict[str, set[str]] = {m: set() for m in self.files}
        for imp in self.imports:
            out[imp.module].update(imp.targets)
        return out


def module_files(root: Path, package: str) -> dict[str, Path]:
    """Dotted module name -> source file of every module under `root` (links followed)."""
    files: dict[str, Path] = {}
    for folder, dirs, names in os.walk(root, followlinks=True):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__")
        for name in sorted(names):
            if name.endswith(".py"):
                path = Path(folder) / name
                parts = [package, *path.relative_to(root).with_suffix("").parts]
                if parts[-1] == "__init__":
                    parts.pop()
                files[".".join(parts)] = path
    return files


def read_graph(root: Path, package: str) -> ImportGraph:
    """The import graph of the package `package` whose folder is `root`."""
    graph = ImportGraph(files=module_files(root, package))
    for module, path in graph.files.items():
        graph.imports.extend(_imports(module, path, graph.files))
    return graph


def _imports(module: str, path: Path, known: dict[str, Path]) -> Iterator[Import]:
    source = path.read_text(encoding="utf-8")
    lines = source.splitlines()
    tree = ast.parse(source, str(path))
    is_package = path.name == "__init__.py"
    for node, in_function in _walk(tree, False):
        if not isinstance(node, ast.Import | ast.ImportFrom):
            continue
        names: list[str] = []
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            base = _absolute(module, is_package, node.level, node.module)
            names = [base, *(f"{base}.{a.name}" for a in node.names)]
        targets = sorted({t for t in _with_parents(names, module) if t in known and t != module})
        if targets or in_function:
            yield Import(module, tuple(targets), node.lineno, in_function,
                         _has_reason(lines, node.lineno, node.end_lineno or node.lineno))


def _walk(node: ast.AST, in_function: bool) -> Iterator[tuple[ast.AST, bool]]:
    for child in ast.iter_child_nodes(node):
        yield child, in_function
        inner = in_function or isinstance(child, ast.FunctionDef | ast.AsyncFunctionDef)
        yield from _walk(child, inner)


def _absolute(module: str, is_package: bool, level: int, name: str | None) -> str:
    if level == 0:
        return name or ""
    parts = module.split(".")
    if not is_package:
        parts.pop()
    parts = parts[:len(parts) - (level - 1)]
    return ".".join([*parts, name] if name else parts)


def _with_parents(names: Iterable[str], importer: str) -> set[str]:
    out: set[str] = set()
    for name in names:
        parts = name.split(".")
        for i in range(1, len(parts) + 1):
            target = ".".join(parts[:i])
            if not (importer == target or importer.startswith(target + ".")):
                out.add(target)
    return out


def _has_reason(lines: list[str], first: int, last: int) -> bool:
    """A comment on the statement's lines, or above it and the imports just before it."""
    if any("#" in lines[i - 1] for i in range(first, last + 1)):
        return True
    i = first - 1
    while i >= 1:
        text = lines[i - 1].strip()
        if text.startswith("#"):
            return True
        if not text.startswith(("import ", "from ")):
            return False
        i -= 1
    return False


def circles(edges: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan), sorted."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []
    counter = 0

    def visit(v: str) -> None:
        nonlocal counter
        index[v] = low[v] = counter
        counter += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(edges.get(v, ())):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                component.append(w)
                if w == v:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for v in sorted(edges):
        if v not in index:
            visit(v)
    return sorted(found)
