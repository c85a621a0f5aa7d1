"""Broken tree files: every problem is reported with its exact file:line:col and message."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import pytest

from bt_cable.errors import TreeFileError
from bt_cable.language import check_tree, load_tree
from bt_cable.registry import Registry

HEAD = "bt_cable: 1\nroot:\n"


def seq(*children: str) -> str:
    """A tree whose root sequence has these children (each child is on line 5 onwards)."""
    return HEAD + "  sequence:\n    children:\n" + "".join(f"      - {c}\n" for c in children)


RETRY = HEAD + "  retry:\n    attempts: 2\n    vary:\n{vary}    child: {{NeedsLength: {{id: comb, length: 4 cm}}}}\n"  # noqa: E501


def retry(*entries: str) -> str:
    return RETRY.format(vary="".join(f"      - {e}\n" for e in entries))


UNIT = "expected a length (units: m, cm, mm, um)"

CASES: list[tuple[str, str, list[str]]] = [
    ("yaml_syntax", "bt_cable: 1\nroot: a: b\n",
     ["2:8: invalid YAML: mapping values are not allowed here"]),
    ("yaml_tab", "bt_cable: 1\nroot:\n\tComb: {}\n",
     ["3:1: invalid YAML: found character '\\t' that cannot start any token"]),
    ("yaml_two_documents", "bt_cable: 1\nroot: Fail\n---\nx: 1\n",
     ["3:1: invalid YAML: expected a single document in the stream, but found another "
      "document"]),
    ("yaml_tag", "bt_cable: 1\nroot: !!python/object Fail\n",
     ["2:7: unsupported YAML tag '!!python/object' (use plain values)"]),
    ("yaml_recursive_alias", "bt_cable: 1\nroot: &r [Fail, {a: *r}]\n",
     ["2:7: a YAML alias refers to a value that contains it (a recursive alias)"]),
    ("missing_version", "root: Fail\n", ["1:1: missing 'bt_cable: 1' (the format version)"]),
    ("unsupported_version", "bt_cable: 2\nroot: Fail\n",
     ["1:11: unsupported bt_cable version 2; this loader reads version 1"]),
    ("version_not_int", "bt_cable: one\nroot: Fail\n",
     ["1:11: 'bt_cable' must be the format version 1, got 'one'"]),
    ("unknown_top_key", "bt_cable: 1\nrot: Fail\n",
     ["1:1: missing 'root' (the tree's root node)",
      "2:1: unknown top-level key 'rot'; did you mean 'root'?"]),
    ("unknown_top_key_no_hint", "bt_cable: 1\nroot: Fail\nauthor: me\n",
     ["3:1: unknown top-level key 'author' "
      "(expected: bt_cable, name, doc, autonomy, params, root)"]),
    ("missing_root", "bt_cable: 1\nname: t\n", ["1:1: missing 'root' (the tree's root node)"]),
    ("empty_file", "",
     ["1:1: empty tree file; expected a mapping with 'bt_cable: 1' and 'root'"]),
    ("top_level_list", "- bt_cable: 1\n",
     ["1:1: a tree file must be a mapping with 'bt_cable: 1' and 'root', got a list"]),
    ("tree_name_not_string", "bt_cable: 1\nname: [a]\nroot: Fail\n",
     ["2:7: 'name' must be a non-empty string, got a list"]),
    ("tree_param_list", "bt_cable: 1\nparams:\n  a: [1, 2]\nroot: Fail\n",
     ["3:6: tree parameter 'a' must be a number, string or boolean, got a list"]),
    ("unknown_type", seq("Cmob: {direction: left}"),
     ["5:9: unknown node type 'Cmob'; did you mean 'Comb'?"]),
    ("unknown_type_no_hint", seq("Xyzzy: {}"),
     ["5:9: unknown node type 'Xyzzy' (see bt-run --list-nodes)"]),
    ("unknown_type_bare", seq("Fial"), ["5:9: unknown node type 'Fial'; did you mean 'Fail'?"]),
    ("unknown_param", seq("Comb: {direction: left, lenght: 4 cm}"),
     ["5:33: unknown parameter 'lenght' of Comb; did you mean 'length'?"]),
    ("unknown_param_no_hint", seq("Comb: {direction: left, colour: red}"),
     ["5:33: unknown parameter 'colour' of Comb (expected: length, direction, speed, name, "
      "id)"]),
    ("missing_param", seq("Comb: {length: 4 cm}"),
     ["5:9: missing required parameter 'direction' of Comb"]),
    ("ill_typed_quantity", seq("Comb: {direction: left, length: true}"),
     ["5:41: parameter 'length' of Comb: expected a length, got a boolean"]),
    ("wrong_unit", seq("Comb: {direction: left, length: 30 deg}"),
     [f"5:41: parameter 'length' of Comb: unit 'deg' is an angle, {UNIT}"]),
    ("unknown_unit", seq("Comb: {direction: left, length: 3 furlongs}"),
     ["5:41: parameter 'length' of Comb: unknown unit 'furlongs' for a length "
      "(units: m, cm, mm, um)"]),
    ("above_maximum", seq("Comb: {direction: left, length: 90 cm}"),
     ["5:41: parameter 'length' of Comb: 0.9 m is above the maximum 0.5 m"]),
    ("bad_choice", seq("Comb: {direction: up}"),
     ["5:27: parameter 'direction' of Comb: expected one of left, right; got 'up'"]),
    ("int_ill_typed", seq("retry: {attempts: three, child: Fail}"),
     ["5:27: parameter 'attempts' of retry: expected an integer, got 'three'"]),
    ("int_below_minimum", seq("retry: {attempts: 0, child: Fail}"),
     ["5:27: parameter 'attempts' of retry: 0 is below the minimum 1"]),
    ("timeout_without_duration", seq("timeout: {child: Fail}"),
     ["5:9: missing required parameter 'duration' of timeout"]),
    ("decorator_without_child", seq("invert: {}"),
     ["5:9: invert needs exactly one 'child' node"]),
    ("decorator_child_list", seq("invert: {child: [Fail, Fail]}"),
     ["5:25: 'child' of invert must be exactly one node, got a list of 2"]),
    ("decorator_children", seq("invert: {children: [Fail]}"),
     ["5:18: invert takes exactly one 'child', not 'children'"]),
    ("guard_without_condition", seq("guard: {child: Fail}"),
     ["5:9: guard needs exactly one 'condition' node"]),
    ("composite_no_children", seq("fallback: {children: []}"),
     ["5:30: fallback needs at least one child"]),
    ("composite_missing_children", seq("parallel: {policy: one}"),
     ["5:9: parallel needs 'children' (a list of at least one node)"]),
    ("composite_child_key", HEAD + "  sequence:\n    child: Fail\n",
     ["3:3: sequence needs 'children' (a list of at least one node)",
      "4:5: sequence takes 'children' (a list of nodes), not 'child'"]),
    ("leaf_with_children", seq("Comb: {direction: left, children: [Fail]}"),
     ["5:33: Comb is a leaf and takes no children"]),
    ("undefined_reference", "bt_cable: 1\nparams:\n  comb.length: 4 cm\nroot:\n"
     "  Comb: {direction: left, length: '${comb.lenght}'}\n",
     ["5:35: undefined parameter '${comb.lenght}'; did you mean '${comb.length}'?"]),
    ("undefined_reference_no_params", HEAD + "  Comb: {direction: left, length: '${depth}'}\n",
     ["3:35: undefined parameter '${depth}' (this tree declares no parameters)"]),
    ("partial_reference", "bt_cable: 1\nparams:\n  d: 4\nroot:\n"
     "  Comb: {direction: left, length: '${d} cm'}\n",
     ["5:35: a ${...} reference must be the whole value, as in \"${name}\"; got '${d} cm'"]),
    ("reference_wrong_unit", "bt_cable: 1\nparams:\n  d: 4 deg\nroot:\n"
     "  Comb: {direction: left, length: '${d}'}\n",
     [f"5:35: parameter 'length' of Comb: unit 'deg' is an angle, {UNIT} "
      "(from ${d} = '4 deg' set at {file}:3:6)"]),
    ("duplicate_id", seq("Comb: {id: c, direction: left}", "Comb: {id: c, direction: right}"),
     ["6:20: duplicate id 'c' (first used at 5:20)"]),
    ("id_with_dot", seq("Comb: {id: a.b, direction: left}"),
     ["5:20: 'id' of Comb must be a name of letters, digits, '_' and '-' (such as 'comb1'), "
      "got 'a.b'"]),
    ("name_not_string", seq("Comb: {name: 5, direction: left}"),
     ["5:22: 'name' of Comb must be a non-empty string, got 5"]),
    ("memory_not_bool", HEAD + "  sequence:\n    memory: yes please\n    children: [Fail]\n",
     ["4:13: parameter 'memory' of sequence: expected true or false, got 'yes please'"]),
    ("policy_unknown", HEAD + "  parallel:\n    policy: both\n    children: [Fail]\n",
     ["4:13: parameter 'policy' of parallel: expected one of all, one; got 'both'"]),
    ("node_two_keys", HEAD + "  Comb:\n  length: 4 cm\n",
     ["4:3: a node is a one-key mapping {type: body}; found 2 keys (Comb, length); is the "
      "body indented under 'Comb'?"]),
    ("node_two_types", seq("{Comb: {direction: left}, Fail: {}}"),
     ["5:35: a node is a one-key mapping {type: body}; found 2 keys (Comb, Fail)"]),
    ("duplicate_key", seq("Comb: {direction: left, direction: right}"),
     ["5:33: duplicate key 'direction' (first at 5:16)"]),
    ("number_as_node", seq("5"),
     ["5:9: expected a node ({type: body}, or a leaf name), got 5"]),
    ("body_not_mapping", seq("Comb: [1, 2]"),
     ["5:15: the body of Comb must be a mapping of its parameters, got a list"]),
    ("vary_unknown_id", retry("{cmb.length: 8 cm}"),
     ["6:10: vary key 'cmb.length': no leaf with id 'cmb' below this retry; did you mean "
      "'comb'?"]),
    ("vary_unknown_param", retry("{comb.lenght: 8 cm}"),
     ["6:10: vary key 'comb.lenght': NeedsLength has no parameter 'lenght'; did you mean "
      "'comb.length'?"]),
    ("vary_wrong_unit", retry("{comb.length: 8 deg}"),
     [f"6:23: vary key 'comb.length': unit 'deg' is an angle, {UNIT}"]),
    ("vary_too_many", retry("{comb.length: 6 cm}", "{comb.length: 8 cm}"),
     ["6:7: retry has 2 'vary' entries but attempts: 2 allows only 1 retry"]),
    ("vary_key_without_dot", retry("{comb: 6 cm}"),
     ["6:10: vary key 'comb' must be '<id>.<param>' naming a leaf below this retry"]),
    ("vary_not_a_leaf", HEAD + "  retry:\n    vary:\n      - {s.memory: false}\n"
     "    child: {sequence: {id: s, children: [Fail]}}\n",
     ["5:10: vary key 's.memory': 's' is a sequence, not a leaf"]),
    ("include_unknown_key", seq("include: {file: x.yaml, parms: {}}"),
     ["5:25: include file 'x.yaml' not found (looked for {dir}/x.yaml)",
      "5:33: unknown key 'parms' in include; did you mean 'params'?"]),
    ("include_without_file", seq("include: {params: {}}"),
     ["5:9: include needs 'file' (a path relative to this file)"]),
]


@pytest.mark.parametrize(("text", "expected"), [c[1:] for c in CASES],
                         ids=[c[0] for c in CASES])
def test_broken_tree_reports_exact_diagnostics(
    text: str, expected: list[str], write: Callable[..., Path], registry: Registry
) -> None:
    path = write(text)
    wanted = [
        f"{path}:" + line.replace("{file}", str(path)).replace("{dir}", str(path.parent))
        for line in expected
    ]
    assert [str(d) for d in check_tree(path, registry=registry)] == wanted
    with pytest.raises(TreeFileError) as raised:
        load_tree(path, registry=registry)
    assert [str(d) for d in raised.value.diagnostics] == wanted
    assert str(raised.value) == "\n".join(wanted)


def test_case_count() -> None:
    assert len({c[0] for c in CASES}) == len(CASES) >= 25


def test_three_problems_give_three_diagnostics(
    write: Callable[..., Path], registry: Registry
) -> None:
    path = write(seq("Cmob: {direction: left}", "Comb: {direction: left, length: 2 deg}",
                     "invert: {}"))
    assert [str(d) for d in check_tree(path, registry=registry)] == [
        f"{path}:5:9: unknown node type 'Cmob'; did you mean 'Comb'?",
        f"{path}:6:41: parameter 'length' of Comb: unit 'deg' is an angle, {UNIT}",
        f"{path}:7:9: invert needs exactly one 'child' node",
    ]


def test_errors_inside_an_unknown_node_are_still_found(
    write: Callable[..., Path], registry: Registry
) -> None:
    path = write(HEAD + "  sequense:\n    children:\n      - Cmob\n")
    assert [str(d) for d in check_tree(path, registry=registry)] == [
        f"{path}:3:3: unknown node type 'sequense'; did you mean 'sequence'?",
        f"{path}:5:9: unknown node type 'Cmob'; did you mean 'Comb'?",
    ]


def test_missing_tree_file(tmp_path: Path, registry: Registry) -> None:
    path = tmp_path / "nope.yaml"
    assert [str(d) for d in check_tree(path, registry=registry)] == [
        f"{path}:1:1: tree file not found: {path}"
    ]


def test_diagnostics_are_sorted_by_file_line_column(
    write: Callable[..., Path], registry: Registry
) -> None:
    write("bt_cable: 1\nroot:\n  Comb: {direction: sideways}\n", "sub/a.yaml")
    path = write(seq("Fial", "include: {file: sub/a.yaml}", "Comb: {}"))
    found = check_tree(path, registry=registry)
    assert [str(d) for d in found] == [  # "sub/a.yaml" sorts before "tree.yaml"
        f"{path.parent / 'sub/a.yaml'}:3:21: parameter 'direction' of Comb: expected one of "
        "left, right; got 'sideways'",
        f"{path}:5:9: unknown node type 'Fial'; did you mean 'Fail'?",
        f"{path}:7:9: missing required parameter 'direction' of Comb",
    ]


def test_a_wrong_vary_id_is_reported_beside_the_subtrees_own_errors(
    write: Callable[..., Path], registry: Registry
) -> None:
    path = write(HEAD + "  retry:\n    attempts: 3\n    vary:\n      - {cmb.length: 8 cm}\n"
                 "      - {comb.length: 9 cm, gone.length: 1 cm}\n"
                 "    child:\n      sequence:\n        children:\n"
                 "          - NeedsLength: {id: comb, length: 4 deg}\n"
                 "          - Cmob: {id: typo}\n")
    assert [str(d) for d in check_tree(path, registry=registry)] == [
        f"{path}:6:10: vary key 'cmb.length': no leaf with id 'cmb' below this retry; did you "
        "mean 'comb'?",
        f"{path}:7:29: vary key 'gone.length': no leaf with id 'gone' below this retry "
        "(ids below: comb)",
        f"{path}:11:45: parameter 'length' of NeedsLength: unit 'deg' is an angle, {UNIT}",
        f"{path}:12:13: unknown node type 'Cmob'; did you mean 'Comb'?",
    ]
