"""Loading valid trees: SI values, includes and their parameters, --set, metadata, paths."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import py_trees
import pytest
from language_doubles import TestComb, TestNeedsLength

from bt_cable.errors import ConfigurationError, TreeFileError
from bt_cable.language import build_tree, check_tree, load_tree, meta_of, parse_set_option
from bt_cable.registry import Category, Registry

MAIN = """\
bt_cable: 1
name: full
doc: A tree for the loader tests
params:
  comb.length: 4 cm
  sub.depth: 7 cm
root:
  sequence:
    name: Declutter
    children:
      - Comb: {id: comb, length: "${comb.length}", direction: left, speed: 2 cm/s}
      - include:
          file: parts/sub.yaml
          params: {length: "${sub.depth}"}
      - include: {file: parts/sub.yaml, name: Again}
      - selector:
          memory: false
          children: [Fail, Comb: {direction: right}]
"""

SUB = """\
bt_cable: 1
name: sub
params:
  length: 5 cm
  angle: 30 deg
root:
  NeedsLength: {id: needs, length: "${length}", angle: "${angle}"}
"""


@pytest.fixture
def full_tree(write: Callable[..., Path]) -> Path:
    write(SUB, "parts/sub.yaml")
    return write(MAIN)


def test_quantities_become_si(full_tree: Path, registry: Registry) -> None:
    spec = load_tree(full_tree, registry=registry)
    assert spec.name == "full" and spec.doc == "A tree for the loader tests"
    comb = spec.root.children[0]
    assert comb.params == {"length": 0.04, "direction": "left", "speed": pytest.approx(0.02)}
    needs = spec.root.children[1]
    assert needs.params["angle"] == pytest.approx(math.radians(30))


def test_include_site_overrides_the_included_defaults(full_tree: Path, registry: Registry) -> None:
    spec = load_tree(full_tree, registry=registry)
    first, second = spec.root.children[1], spec.root.children[2]
    assert first.params["length"] == pytest.approx(0.07)  # site value via the includer's param
    assert second.params["length"] == pytest.approx(0.05)  # the included file's default
    assert first.location.file == str(full_tree.parent / "parts/sub.yaml")
    assert (first.location.line, first.location.column) == (7, 3)


def test_include_names_its_root(full_tree: Path, registry: Registry) -> None:
    spec = load_tree(full_tree, registry=registry)
    assert [c.name for c in spec.root.children] == ["Comb", "sub", "Again", "selector"]


def test_set_override_reaches_includes_through_references(
    full_tree: Path, registry: Registry
) -> None:
    spec = load_tree(full_tree, {"comb.length": "6cm", "sub.depth": "8 cm"}, registry=registry)
    assert spec.root.children[0].params["length"] == pytest.approx(0.06)
    assert spec.root.children[1].params["length"] == pytest.approx(0.08)
    assert spec.params == {"comb.length": "6cm", "sub.depth": "8 cm"}


def test_set_override_of_unknown_param_lists_known_ones(
    full_tree: Path, registry: Registry
) -> None:
    found = check_tree(full_tree, {"comb.lenght": "6cm", "speed": "1"}, registry=registry)
    assert [str(d) for d in found] == [
        f"{full_tree}:4:1: --set comb.lenght=6cm: unknown tree parameter 'comb.lenght'; did you "
        "mean 'comb.length'? (tree parameters: comb.length, sub.depth)",
        f"{full_tree}:4:1: --set speed=1: unknown tree parameter 'speed' (tree parameters: "
        "comb.length, sub.depth)",
    ]


def test_set_override_with_a_wrong_unit_names_its_origin(
    full_tree: Path, registry: Registry
) -> None:
    with pytest.raises(TreeFileError) as raised:
        load_tree(full_tree, {"comb.length": "3deg"}, registry=registry)
    assert [str(d) for d in raised.value.diagnostics] == [
        f"{full_tree}:11:34: parameter 'length' of Comb: unit 'deg' is an angle, expected a "
        "length (units: m, cm, mm, um) (from ${comb.length} = '3deg' set by --set "
        "comb.length=3deg)"
    ]


def test_bad_value_passed_into_an_include_points_at_use_and_origin(
    write: Callable[..., Path], registry: Registry
) -> None:
    write(SUB, "parts/sub.yaml")
    path = write("bt_cable: 1\nroot:\n  include: {file: parts/sub.yaml, params: {angle: 2 cm}}\n")
    sub = path.parent / "parts/sub.yaml"
    assert [str(d) for d in check_tree(path, registry=registry)] == [
        f"{sub}:7:56: parameter 'angle' of NeedsLength: unit 'cm' is a length, expected an "
        f"angle (units: rad, deg) (from ${{angle}} = '2 cm' set at {path}:3:51)"
    ]


def test_include_unknown_param_lists_declared(
    write: Callable[..., Path], registry: Registry
) -> None:
    write(SUB, "parts/sub.yaml")
    path = write("bt_cable: 1\nroot:\n  include:\n    file: parts/sub.yaml\n"
                 "    params: {lenght: 1 cm, depth: 2 cm}\n")
    assert [str(d) for d in check_tree(path, registry=registry)] == [
        f"{path}:5:14: unknown parameter 'lenght' for {path.parent}/parts/sub.yaml; did you "
        "mean 'length'?",
        f"{path}:5:28: unknown parameter 'depth' for {path.parent}/parts/sub.yaml "
        f"({path.parent}/parts/sub.yaml declares: angle, length)",
    ]


def test_include_cycle_reports_the_chain(write: Callable[..., Path], registry: Registry) -> None:
    write("bt_cable: 1\nroot:\n  include: {file: b.yaml}\n", "a.yaml")
    write("bt_cable: 1\nroot:\n  sequence:\n    children:\n      - include: {file: a.yaml}\n",
          "b.yaml")
    top = write("bt_cable: 1\nroot:\n  include: {file: a.yaml}\n", "top.yaml")
    d = top.parent
    assert [str(x) for x in check_tree(top, registry=registry)] == [
        f"{d}/b.yaml:5:25: include cycle: {d}/a.yaml -> {d}/b.yaml -> {d}/a.yaml"
    ]


def test_self_include_is_a_cycle(write: Callable[..., Path], registry: Registry) -> None:
    path = write("bt_cable: 1\nroot:\n  include: {file: tree.yaml}\n")
    assert [str(x) for x in check_tree(path, registry=registry)] == [
        f"{path}:3:19: include cycle: {path} -> {path}"
    ]


def test_missing_include_file(write: Callable[..., Path], registry: Registry) -> None:
    path = write("bt_cable: 1\nroot:\n  include: {file: parts/none.yaml}\n")
    assert [str(x) for x in check_tree(path, registry=registry)] == [
        f"{path}:3:19: include file 'parts/none.yaml' not found (looked for "
        f"{path.parent}/parts/none.yaml)"
    ]


def test_same_id_in_two_include_instances_is_allowed(
    full_tree: Path, registry: Registry
) -> None:
    spec = load_tree(full_tree, registry=registry)
    assert [c.node_id for c in spec.root.children] == ["comb", "needs", "needs", None]


def test_build_attaches_meta_with_paths(full_tree: Path, registry: Registry) -> None:
    root = build_tree(load_tree(full_tree, registry=registry))
    paths = {meta_of(node).path: node for node in root.iterate()}  # type: ignore[union-attr]
    assert sorted(paths) == [
        "/Declutter", "/Declutter/Again", "/Declutter/Comb", "/Declutter/selector",
        "/Declutter/selector/Comb", "/Declutter/selector/Fail", "/Declutter/sub",
    ]
    comb = paths["/Declutter/Comb"]
    assert isinstance(comb, TestComb)
    meta = meta_of(comb)
    assert meta is not None
    assert (meta.node_type, meta.category, meta.node_id) == ("Comb", Category.LEAF, "comb")
    assert meta.params["length"] == pytest.approx(0.04)
    assert meta.location is not None and meta.location.line == 11
    assert comb.params["speed"] == pytest.approx(0.02)
    selector = paths["/Declutter/selector"]
    assert isinstance(selector, py_trees.composites.Selector) and selector.memory is False
    assert meta_of(selector).node_type == "fallback"  # type: ignore[union-attr]
    assert isinstance(paths["/Declutter/sub"], TestNeedsLength)


def test_root_without_name_takes_the_tree_name(
    write: Callable[..., Path], registry: Registry
) -> None:
    path = write("bt_cable: 1\nroot:\n  sequence:\n    children: [Fail, Fail, Flag]\n",
                 "p4_empty.yaml")
    root = build_tree(load_tree(path, registry=registry))
    assert root.name == "p4_empty"
    assert [meta_of(c).path for c in root.children] == [  # type: ignore[union-attr]
        "/p4_empty/Fail#1", "/p4_empty/Fail#2", "/p4_empty/Flag",
    ]


def test_bare_leaf_names_and_null_bodies(write: Callable[..., Path], registry: Registry) -> None:
    path = write("bt_cable: 1\nroot:\n  sequence:\n    children:\n      - Flag\n      - Flag:\n")
    spec = load_tree(path, registry=registry)
    assert [c.params for c in spec.root.children] == [
        {"key": "ok", "retries": 1, "enabled": True}
    ] * 2


def test_set_values_are_read_as_yaml_scalars(
    write: Callable[..., Path], registry: Registry
) -> None:
    path = write("bt_cable: 1\nparams: {n: 2, on: true}\nroot:\n"
                 "  Flag: {retries: '${n}', enabled: '${on}'}\n")
    spec = load_tree(path, {"n": "5", "on": "false"}, registry=registry)
    assert spec.root.params == {"key": "ok", "retries": 5, "enabled": False}


@pytest.mark.parametrize(("text", "expected"), [
    ("comb.length=4cm", ("comb.length", "4cm")),
    (" a = 5 cm ", ("a", "5 cm")),
    ("x=y=z", ("x", "y=z")),
])
def test_parse_set_option(text: str, expected: tuple[str, str]) -> None:
    assert parse_set_option(text) == expected


@pytest.mark.parametrize(("text", "message"), [
    ("comb.length", "--set expects name=value (such as comb.length=4cm), got 'comb.length'"),
    ("=4cm", "--set expects name=value (such as comb.length=4cm), got '=4cm'"),
    ("a=", "--set expects name=value (such as comb.length=4cm), got 'a='"),
    ("1a=2", "--set '1a=2': '1a' is not a parameter name (letters, digits, '_', '.', '-')"),
])
def test_parse_set_option_rejects_bad_forms(text: str, message: str) -> None:
    with pytest.raises(ConfigurationError) as raised:
        parse_set_option(text)
    assert str(raised.value) == message


def test_default_registry_is_used_when_none_is_given(write: Callable[..., Path]) -> None:
    path = write("bt_cable: 1\nroot:\n  invert: {child: {sequence: {children: [Nope]}}}\n")
    assert [str(d) for d in check_tree(path)] == [
        f"{path}:3:42: unknown node type 'Nope' (see bt-run --list-nodes)"
    ]


def test_a_tree_may_declare_its_autonomy_level(tmp_path: Path) -> None:
    from bt_cable.language.loader import check_tree, load_tree

    good = tmp_path / "good.yaml"
    good.write_text("bt_cable: 1\nautonomy: low\nroot: {sequence: {children: [Close]}}\n")
    assert load_tree(good).autonomy == "low"
    bad = tmp_path / "bad.yaml"
    bad.write_text("bt_cable: 1\nautonomy: sometimes\nroot: {sequence: {children: [Close]}}\n")
    assert [str(d) for d in check_tree(bad)] == [
        f"{bad}:2:11: 'autonomy' must be one of off, low, high, full, got 'sometimes'"]
