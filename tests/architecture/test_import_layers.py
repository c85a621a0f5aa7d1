"""The layer contract of README's Architecture section, checked on the source's imports.

Layers, top to bottom; a module imports only from its own layer and the layers below:

    entry     bt_cable.cli, bt_cable.view, bt_cable.exchange (BT.CPP XML, Groot2),
              bt_cable.reference (docs/nodes.md)
    studies   bt_cable.eval, bt_cable.sim.fidelity
    backends  bt_cable.sim, bt_cable.robots.hardware
    core      the tree language, nodes, leaves, runner, recording, trial, backends table
    robot     bt_cable.robots (interface, kinematics, IK), bt_cable.perception
    base      errors, limits, params (units), data (leaf outputs), logs, yaml_source,
              task (vocabulary), robots.pose

Besides: a backend is imported by nothing outside itself (everyone reaches it by name
through `bt_cable.backends`), no module imports in a circle, an import written inside
a function says why in a comment (a heavy or optional dependency), and no code decides
on a fault's reason text (it has a `FaultKind`).
"""

from __future__ import annotations

import ast
import textwrap
from pathlib import Path

import pytest
from import_graph import ImportGraph, circles, read_graph

import bt_cable

#: (layer, module prefixes); a module belongs to its longest matching prefix, "=name"
#: matches that module only (a package's __init__ without its submodules).
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("entry", ("bt_cable.cli", "bt_cable.view", "bt_cable.exchange", "bt_cable.reference")),
    ("studies", ("bt_cable.eval", "bt_cable.sim.fidelity")),
    ("backends", ("bt_cable.sim", "bt_cable.robots.hardware")),
    ("core", ("bt_cable.language", "bt_cable.nodes", "bt_cable.leaves", "bt_cable.leaf",
              "bt_cable.autonomy", "bt_cable.operator", "bt_cable.operator_channels",
              "bt_cable.runner", "bt_cable.trial", "bt_cable.recording", "bt_cable.backends",
              "bt_cable.registry", "bt_cable.node_meta")),
    ("robot", ("bt_cable.robots", "bt_cable.perception")),
    ("base", ("=bt_cable", "bt_cable.errors", "bt_cable.limits", "bt_cable.params",
              "bt_cable.data", "bt_cable.logs",
              "bt_cable.yaml_source", "bt_cable.task", "=bt_cable.robots",
              "bt_cable.robots.pose", "bt_cable.trees")),
)

#: Backend packages: only their own modules import them (`bt_cable.backends.BACKENDS` names
#: them for everyone else).
BACKENDS = ("bt_cable.sim", "bt_cable.robots.hardware")


def layer_of(module: str, layers: tuple[tuple[str, tuple[str, ...]], ...] = LAYERS) -> int:
    """Index of the layer of `module` (0 is the top); -1 when no layer claims it."""
    best, best_len = -1, -1
    for i, (_, prefixes) in enumerate(layers):
        for prefix in prefixes:
            exact = prefix.startswith("=")
            name = prefix.lstrip("=")
            hit = module == name or (not exact and module.startswith(name + "."))
            rank = 2 * len(name) + exact  # the longest prefix; an exact name beats a prefix
            if hit and rank > best_len:
                best, best_len = i, rank
    return best


def upward_imports(graph: ImportGraph,
                   layers: tuple[tuple[str, tuple[str, ...]], ...] = LAYERS) -> list[str]:
    """Each import of a module from a layer above its own, as "file:line: a -> b (x -> y)"."""
    out = []
    for imp in graph.imports:
        here = layer_of(imp.module, layers)
        for target in imp.targets:
            there = layer_of(target, layers)
            if there < here:
                out.append(f"{graph.files[imp.module]}:{imp.line}: {imp.module} -> {target} "
                           f"({layers[here][0]} imports {layers[there][0]})")
    return out


def backend_intrusions(graph: ImportGraph) -> list[str]:
    """Each import of a backend's module from outside that backend."""
    out = []
    for imp in graph.imports:
        for backend in BACKENDS:
            if imp.module == backend or imp.module.startswith(backend + "."):
                continue
            for target in imp.targets:
                if target == backend or target.startswith(backend + "."):
                    out.append(f"{graph.files[imp.module]}:{imp.line}: {imp.module} -> {target}"
                               f" (reach {backend} through bt_cable.backends)")
    return out


def unexplained_lazy_imports(graph: ImportGraph) -> list[str]:
    """Each import inside a function without a comment saying why."""
    return [f"{graph.files[imp.module]}:{imp.line}: {imp.module}" for imp in graph.imports
            if imp.in_function and not imp.has_reason]


@pytest.fixture(scope="module")
def graph() -> ImportGraph:
    return read_graph(Path(bt_cable.__file__).parent, "bt_cable")


def test_every_module_has_a_layer(graph: ImportGraph) -> None:
    assert [m for m in graph.files if layer_of(m) < 0] == []
    assert len(graph.files) > 100  # the linked folders (robots/, sim/, ...) are read too
    assert "bt_cable.sim.backend" in graph.files and "bt_cable.robots.pose" in graph.files


def test_no_module_imports_from_a_layer_above(graph: ImportGraph) -> None:
    assert upward_imports(graph) == []


def test_backends_are_reached_only_through_the_backend_table(graph: ImportGraph) -> None:
    assert backend_intrusions(graph) == []


def test_no_import_circles(graph: ImportGraph) -> None:
    assert circles(graph.edges()) == []


def test_imports_inside_functions_say_why(graph: ImportGraph) -> None:
    assert unexplained_lazy_imports(graph) == []


def _package(tmp_path: Path, files: dict[str, str]) -> ImportGraph:
    root = tmp_path / "pkg"
    for name, text in files.items():
        path = root / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(textwrap.dedent(text))
    return read_graph(root, "pkg")


def test_the_checks_find_circles_upward_and_unexplained_imports(tmp_path: Path) -> None:
    graph = _package(tmp_path, {
        "__init__.py": "",
        "low.py": """\
            from typing import TYPE_CHECKING
            if TYPE_CHECKING:
                from pkg.high.core import Thing  # a type-only import is still an edge
            """,
        "high/__init__.py": "",
        "high/core.py": """\
            from . import helper
            def later():
                import pkg.low
            def heavy():
                # here: the reason
                import json
                import csv
            """,
        "high/helper.py": "from pkg.high.core import later\n",
    })
    layers = (("high", ("pkg.high",)), ("low", ("pkg.low", "=pkg")))
    assert circles(graph.edges()) == [["pkg.high.core", "pkg.high.helper", "pkg.low"]]
    assert [u.split(": ", 1)[1] for u in upward_imports(graph, layers)] == [
        "pkg.low -> pkg.high (low imports high)", "pkg.low -> pkg.high.core (low imports high)"]
    lazy = [u.split(": ", 1)[1] for u in unexplained_lazy_imports(graph)]
    assert lazy == ["pkg.high.core"]  # `import pkg.low` says nothing; json/csv have a reason


def fault_text_matches(graph: ImportGraph) -> list[str]:
    """Each place that decides on a fault's reason text instead of its kind."""
    out = []
    for module, path in graph.files.items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            operands: list[ast.expr] = []
            if isinstance(node, ast.Compare):
                operands = [node.left, *node.comparators]
            elif isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute) \
                    and node.func.attr in ("startswith", "endswith", "find", "index"):
                operands = [node.func.value]
            if any(isinstance(o, ast.Attribute) and o.attr == "reason"
                   and "fault" in ast.unparse(o.value).lower() for o in operands):
                out.append(f"{path}:{node.lineno}: {module}: {ast.unparse(node)}")
    return out


def test_nothing_decides_on_a_fault_reason_text(graph: ImportGraph) -> None:
    assert fault_text_matches(graph) == []
