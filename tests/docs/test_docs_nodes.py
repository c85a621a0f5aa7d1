"""docs/nodes.md is the catalogue: generated from it, and refreshed when it changes."""

from __future__ import annotations

from pathlib import Path

from bt_cable.nodes import default_registry
from bt_cable.reference import nodes_markdown

NODES_MD = Path(__file__).resolve().parents[2] / "docs" / "nodes.md"


def test_nodes_md_is_up_to_date() -> None:
    assert NODES_MD.read_text() == nodes_markdown(default_registry()), (
        "docs/nodes.md is stale: regenerate it with `python -m bt_cable.reference "
        "docs/nodes.md`")


def test_every_node_type_and_parameter_is_listed() -> None:
    text = NODES_MD.read_text()
    for node_type in default_registry():
        assert f"### {node_type.name}\n" in text
        for param in node_type.params:
            assert f"| `{param.name}` |" in text
        for output in node_type.outputs:
            assert f"| `{output.name}` |" in text
