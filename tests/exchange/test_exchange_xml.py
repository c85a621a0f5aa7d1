"""BT.CPP 4 XML both ways: the round trip over every tree, and parsers nobody here wrote."""

from __future__ import annotations

import math
import re
import shutil
import subprocess
import sys
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any

import pytest
import yaml

from bt_cable.cli.bt_run import main
from bt_cable.language import NodeSpec, load_tree
from bt_cable.nodes import default_registry
from bt_cable.registry import Category

TREES = sorted((Path(__file__).resolve().parents[2] / "trees").glob("*.yaml"))


def normal(node: NodeSpec) -> tuple[Any, ...]:
    """What a node means, without where it was written."""
    return (node.node_type, node.name, node.node_id, node.params,
            tuple(normal(child) for child in node.children))


def export(tree: Path, out: Path) -> Path:
    assert main(["--export-xml", str(tree), "--out", str(out)]) == 0
    return out


def as_written(path: Path) -> dict[str, Any]:
    """A tree file and the files it includes, unresolved: per file (by stem) its
    `params:`, each `${reference}` with the key it is written under, and each include's
    file and params."""
    files: dict[str, Any] = {}

    def visit(file: Path) -> None:
        document = yaml.safe_load(file.read_text())
        refs: list[tuple[str, str]] = []
        includes: list[tuple[str, Any]] = []

        def walk(node: Any) -> None:
            if isinstance(node, dict):
                for key, value in node.items():
                    if key == "include":
                        includes.append((Path(value["file"]).stem, value.get("params", {})))
                        if Path(value["file"]).stem not in files:
                            visit(file.parent / value["file"])
                    elif isinstance(value, str) and "${" in value:
                        refs.append((str(key), value))
                    else:
                        walk(value)
            elif isinstance(node, list):
                for item in node:
                    walk(item)

        files[file.stem] = None  # visiting
        walk(document["root"])
        files[file.stem] = {"params": document.get("params", {}), "refs": sorted(refs),
                            "includes": sorted(includes, key=repr)}

    visit(path)
    main_stem = path.stem
    return {"main" if stem == main_stem else stem: v for stem, v in files.items()}


@pytest.mark.parametrize("tree", TREES, ids=[t.stem for t in TREES])
def test_yaml_to_xml_to_yaml_gives_the_same_tree(tree: Path, tmp_path: Path) -> None:
    """The same tree resolved, and the same as written: params, references, includes."""
    xml = export(tree, tmp_path / "tree.xml")
    assert main(["--import-xml", str(xml), "--out", str(tmp_path / "back.yaml")]) == 0
    before, after = load_tree(tree), load_tree(tmp_path / "back.yaml")
    assert normal(after.root) == normal(before.root)
    assert (after.name, after.doc, after.autonomy) == (before.name, before.doc, before.autonomy)
    written, back = as_written(tree), as_written(tmp_path / "back.yaml")
    assert back == written
    assert any(f["refs"] for f in written.values())  # every tree in trees/ references params


def test_a_set_override_reaches_the_leaves_of_the_imported_tree(tmp_path: Path) -> None:
    """References survive as references: an override of the imported tree's parameter
    changes every leaf that reads it, inside the included file too."""
    full = next(t for t in TREES if t.stem == "full_task")
    xml = export(full, tmp_path / "full.xml")
    assert main(["--import-xml", str(xml), "--out", str(tmp_path / "main.yaml")]) == 0
    for path in (full, tmp_path / "main.yaml"):
        spec = load_tree(path, {"open.angle": "35 deg", "clearance.width": "2 cm"})
        opens = [n.params["angle"] for n in spec.root.walk() if n.node_type == "Open"
                 and n.name == "Open"]
        widths = [n.params["region_width"] for n in spec.root.walk()
                  if n.node_type == "IsPortClear"]
        assert opens and all(a == pytest.approx(math.radians(35)) for a in opens)
        assert len(widths) == 2 and widths == pytest.approx([0.02] * 2)  # P4, operator


def test_tree_params_are_subtree_models_and_blackboard_entries(tmp_path: Path) -> None:
    full = next(t for t in TREES if t.stem == "full_task")
    root = ET.parse(export(full, tmp_path / "full.xml")).getroot()
    models = {m.get("ID"): {p.get("name"): p.get("default") for p in m.iter("input_port")}
              for m in root.iterfind("TreeNodesModel/SubTree")}
    assert models["full_task"]["open.angle"] == "40 deg"
    assert models["p4_empty"]["aim"] == "9 cm"
    sub = next(root.iter("SubTree"))
    assert (sub.get("ID"), sub.get("open.angle")) == ("p4_empty", "{open.angle}")
    assert next(root.iter("MoveToPort")).get("aim_distance") == "{aim}"


def test_data_between_leaves_is_a_blackboard_entry_both_ways(tmp_path: Path) -> None:
    adaptive = next(t for t in TREES if t.stem == "adaptive_declutter")
    root = ET.parse(export(adaptive, tmp_path / "a.xml")).getroot()
    assess = next(root.iter("AssessClutter"))
    comb = next(root.iter("Comb"))
    entry = "{" + str(assess.get("_id")) + ".across}"
    # The writer remaps its outputs to `{id.output}`, the reader's port names that entry.
    assert assess.get("across") == entry
    assert comb.get("direction") == entry
    model = next(m for m in root.iter("Action") if m.get("ID") == "AssessClutter")
    assert "across" in [p.get("name") for p in model.iter("output_port")]
    # An output remapped elsewhere is refused where it is written.
    text = (tmp_path / "a.xml").read_text().replace(
        f'across="{entry}"', 'across="{elsewhere}"', 1)
    (tmp_path / "b.xml").write_text(text)
    assert main(["--import-xml", str(tmp_path / "b.xml"), "--out",
                 str(tmp_path / "b.yaml")]) == 2


def test_an_include_becomes_a_subtree_and_comes_back_as_a_file(tmp_path: Path) -> None:
    full = next(t for t in TREES if t.stem == "full_task")
    root = ET.parse(export(full, tmp_path / "full.xml")).getroot()
    assert root.get("BTCPP_format") == "4"
    assert [t.get("ID") for t in root.iter("BehaviorTree")] == ["full_task", "p4_empty"]
    assert main(["--import-xml", str(tmp_path / "full.xml"),
                 "--out", str(tmp_path / "main.yaml")]) == 0
    assert "file: p4_empty.yaml" in (tmp_path / "main.yaml").read_text()
    assert (tmp_path / "p4_empty.yaml").exists()


CONSTRUCTS = """\
bt_cable: 1
name: constructs
autonomy: high
root:
  sequence:
    name: Top
    memory: false
    children:
      - parallel:
          policy: one
          children: [Close, {Open: {angle: 12 deg}}]
      - timeout: {duration: 1.2345 s, child: {repeat: {count: 2, child: Close}}}
      - guard: {condition: IsPortClear, child: {invert: {child: {force_success: {child: Close}}}}}
      - fallback: {memory: false, children: [{EscalateToOperator: {question: "Go?"}}]}
"""


def test_every_control_node_survives_the_round_trip(tmp_path: Path) -> None:
    tree = tmp_path / "constructs.yaml"
    tree.write_text(CONSTRUCTS)
    xml = export(tree, tmp_path / "c.xml")
    text = xml.read_text()
    for builtin in ("ReactiveSequence", "Parallel", "Timeout", "Repeat", "Inverter",
                    "ForceSuccess", "ReactiveFallback"):
        assert f"<{builtin}" in text
    assert main(["--import-xml", str(xml), "--out", str(tmp_path / "back.yaml")]) == 0
    before, after = load_tree(tree), load_tree(tmp_path / "back.yaml")
    assert normal(after.root) == normal(before.root)
    assert after.autonomy == "high"


def test_the_model_declares_every_leaf_with_typed_ports(tmp_path: Path) -> None:
    root = ET.parse(export(TREES[0], tmp_path / "t.xml")).getroot()
    model = root.find("TreeNodesModel")
    assert model is not None
    leaves = [t for t in default_registry() if t.category is Category.LEAF]
    assert sorted(e.get("ID") for e in model if e.tag != "SubTree") == \
        sorted(t.name for t in leaves)
    insert = model.find("Action[@ID='Insert']")
    depth = insert.find("input_port[@name='depth']") if insert is not None else None
    assert depth is not None and depth.get("type") == "double"
    assert depth.text is not None and "[m]" in depth.text
    assert model.find("Condition[@ID='IsPortClear']") is not None


BAD = """\
<root BTCPP_format="4">
  <BehaviorTree ID="bad">
    <Sequence>
      <Insert depth="{depth}"/>
      <Cmob length="0.01"/>
      <Insert depht="0.05"/>
      <Insert depth="5 deg"/>
      <KeepRunningUntilFailure><Close/></KeepRunningUntilFailure>
      <Close _skipIf="x == 1"/>
      <SubTree ID="other" goal="{goal}"/>
    </Sequence>
  </BehaviorTree>
</root>
"""


def test_what_bt_cable_cannot_express_is_refused_where_it_is_written(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    xml = tmp_path / "bad.xml"
    xml.write_text(BAD)
    assert main(["--import-xml", str(xml), "--out", str(tmp_path / "bad.yaml")]) == 2
    err = capsys.readouterr().err
    expected = [
        f"{xml}:4:7: <Insert> depth=\"{{depth}}\": blackboard references other than "
        "{<leaf id>.<output>} have no bt-cable equivalent (write the value)",
        f"{xml}:5:7: unknown node type <Cmob>; did you mean 'Comb'?",
        f"{xml}:6:7: <Insert> has no parameter 'depht'; did you mean 'depth'?",
        f"{xml}:7:7: parameter 'depth' of Insert: unit 'deg' is an angle, expected a length",
        f"{xml}:8:7: <KeepRunningUntilFailure> (a BT.CPP built-in) has no bt-cable equivalent",
        f"{xml}:9:7: <Close> _skipIf=\"x == 1\": BT.CPP scripts have no bt-cable equivalent",
        f"{xml}:10:7: <SubTree> goal=\"{{goal}}\": blackboard references have no bt-cable",
    ]
    for line in expected:
        assert f"bt-run: error: {line}" in err
    assert "Traceback" not in err
    assert not (tmp_path / "bad.yaml").exists()


def test_broken_xml_is_a_located_syntax_error(tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    xml = tmp_path / "broken.xml"
    xml.write_text('<root BTCPP_format="4">\n  <BehaviorTree ID="x">\n    <Close>\n'
                   '  </BehaviorTree>\n</root>\n')
    assert main(["--import-xml", str(xml)]) == 2
    assert f"bt-run: error: {xml}:4:5: XML syntax error: mismatched tag" in capsys.readouterr().err


# -- parsers nobody here wrote ----------------------------------------------------------

def _btview() -> str:
    found = shutil.which("btview") or str(Path(sys.executable).with_name("btview"))
    assert Path(found).exists(), "btview (PyPI btview, the [dev] extra) is not installed"
    return found


@pytest.mark.parametrize("tree", TREES, ids=[t.stem for t in TREES])
def test_btview_draws_every_exported_tree_with_all_its_nodes(tree: Path, tmp_path: Path) -> None:
    xml = export(tree, tmp_path / "tree.xml")
    shown = subprocess.run([_btview(), "show", "--ascii", "--no-color", "--no-legend", str(xml)],
                           capture_output=True, text=True, timeout=120, check=True).stdout
    spec = load_tree(tree)
    nodes = list(spec.root.walk())
    subtrees = len(ET.parse(xml).getroot().findall("BehaviorTree//SubTree"))
    header = re.search(r"(\d+) nodes", shown)
    assert header is not None and int(header.group(1)) == len(nodes) + subtrees
    for node in nodes:
        assert node.name in shown


def _expected_visits(node: NodeSpec, visits: list[str]) -> bool:
    """The leaves BT.CPP ticks when every leaf succeeds, in order; the node's success."""
    kind = node.node_type
    if node.category is Category.LEAF:
        visits.append(node.name)
        return True
    if kind == "fallback":
        return any(_expected_visits(child, visits) for child in node.children)
    if kind == "repeat":
        return all([_expected_visits(node.children[0], visits)
                    for _ in range(node.params["count"])])
    results = [_expected_visits(child, visits) for child in node.children]
    if kind == "invert" or kind == "force_failure":
        return False
    return all(results) or kind == "force_success"


@pytest.mark.parametrize("tree", TREES, ids=[t.stem for t in TREES])
def test_behaviortree_cpp_builds_every_exported_tree(tree: Path, tmp_path: Path) -> None:
    """BT.CPP 4 itself (behaviortreepy) builds the exported XML and ticks it.

    behaviortreepy registers only port-less simple actions, so each bt-cable leaf type is
    registered as one and the leaves' ports are stripped here; BT.CPP's built-in controls
    keep theirs (num_attempts, msec, ...), and `_id` / `_vary`, not ports for BT.CPP, stay.
    """
    btpy = pytest.importorskip("behaviortreepy", reason="behaviortreepy ([dev] extra)")
    registry = default_registry()
    leaves = {t.name for t in registry if t.category is Category.LEAF}
    root = ET.parse(export(tree, tmp_path / "tree.xml")).getroot()
    for element in root.iter():
        if element.tag in leaves:
            for port in [k for k in element.attrib if not k.startswith("_") and k != "name"]:
                del element.attrib[port]
    factory = btpy.BehaviorTreeFactory()
    visits: list[str] = []

    def succeed(node: Any) -> Any:
        visits.append(node.name())
        return btpy.NodeStatus.SUCCESS

    for name in sorted(leaves):
        factory.register_simple_action(name, succeed)
    built = factory.create_tree_from_text(ET.tostring(root, encoding="unicode"))
    # The main tree's parameters are the application's to set (BT.CPP applies a subtree
    # model's defaults to SubTrees only): retry's `num_attempts="{attempts}"` reads one.
    board = built.root_blackboard()
    for port in root.iterfind(f"TreeNodesModel/SubTree[@ID='{root.get('main_tree_to_execute')}']"
                              "/input_port"):
        board.set_string(str(port.get("name")), str(port.get("default")))
    spec = load_tree(tree)
    assert built.root_node().name() == spec.root.name
    status = built.tick_while_running()
    expected: list[str] = []
    ok = _expected_visits(spec.root, expected)
    assert visits == expected
    assert status == (btpy.NodeStatus.SUCCESS if ok else btpy.NodeStatus.FAILURE)


def test_xml_beyond_the_budgets_is_refused_located(tmp_path: Path,
                                                   capsys: pytest.CaptureFixture[str]) -> None:
    deep = tmp_path / "deep.xml"
    deep.write_text('<root BTCPP_format="4"><BehaviorTree ID="d">' + "<Inverter>" * 100
                    + "<Close/>" + "</Inverter>" * 100 + "</BehaviorTree></root>")
    assert main(["--import-xml", str(deep)]) == 2
    assert "nested more than 64 nodes deep" in capsys.readouterr().err
    bomb = tmp_path / "bomb.xml"
    bomb.write_text('<!DOCTYPE r [<!ENTITY a "aaaa">]>\n<root BTCPP_format="4"/>\n')
    assert main(["--import-xml", str(bomb)]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"bt-run: error: {bomb}:1:") and "a DOCTYPE is not allowed" in err
