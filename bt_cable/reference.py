"""The node reference, docs/nodes.md, written from the catalogue that `--list-nodes` prints.

Regenerate it with `python -m bt_cable.reference docs/nodes.md` (a test fails when the
file and the catalogue differ).
"""

from __future__ import annotations

import sys
from pathlib import Path

from bt_cable.exchange.export_xml import leaf_model_tag
from bt_cable.language.describe_params import details, kind_text
from bt_cable.nodes import default_registry
from bt_cable.registry import Category, NodeType, Registry, SlotKind

_SECTIONS = (
    (Category.COMPOSITE, "Composites", "Tick several children; written in lowercase."),
    (Category.DECORATOR, "Decorators", "Wrap one child (guard: a condition and a child)."),
    (Category.LEAF, "Leaves", "Act on the cell or check it; written in CamelCase."),
)
_SLOT_KIND = {SlotKind.NODE: "node", SlotKind.NODES: "list of nodes",
              SlotKind.VARY: "list of overrides"}


def nodes_markdown(registry: Registry) -> str:
    """docs/nodes.md: every node type, its parameters (unit, default, range) and keys."""
    lines = [
        "# Node reference",
        "",
        "Generated from the node catalogue by `python -m bt_cable.reference docs/nodes.md`",
        "(the same declarations as `bt-run --list-nodes` and `--schema`); do not edit by hand.",
        "Quantities take units (`5 cm`, `30 deg`); a bare number is SI. Every node also",
        "takes `name` (display name) and `id` (the key of retry `vary` overrides).",
        "",
    ]
    for category, heading, blurb in _SECTIONS:
        types = [t for t in registry if t.category is category]
        lines += [f"## {heading}", "", blurb, ""]
        lines += [", ".join(f"[`{t.name}`](#{t.name.lower()})" for t in types), ""]
        for node_type in types:
            lines += _node(node_type)
    return "\n".join(lines).rstrip() + "\n"


def _node(node_type: NodeType) -> list[str]:
    lines = [f"### {node_type.name}", "", _escape(node_type.doc)]
    if node_type.alias_of:
        lines[-1] += f" Same as [`{node_type.alias_of}`](#{node_type.alias_of.lower()})."
    if node_type.category is Category.LEAF:
        lines[-1] += f" (BT.CPP model: {leaf_model_tag(node_type)}.)"
    lines.append("")
    rows = []
    for slot in node_type.slots:
        rows.append((f"`{slot.name}`", _SLOT_KIND[slot.kind],
                     "required" if slot.required else "optional", slot.doc))
    for param in node_type.params:
        rows.append((f"`{param.name}`", kind_text(param), "; ".join(details(param)), param.doc))
    if rows:
        lines += ["| key | type | default, range | meaning |", "|---|---|---|---|"]
        lines += ["| " + " | ".join(_escape(cell) for cell in row) + " |" for row in rows]
        lines.append("")
    if node_type.outputs:
        lines += ["Outputs (read by other leaves as `{from: <id>.<output>}`, written when it "
                  "succeeds):", "", "| output | type | meaning |", "|---|---|---|"]
        lines += [f"| `{o.name}` | {_escape(o.type_text())} | {_escape(o.doc)} |"
                  for o in node_type.outputs]
        lines.append("")
    return lines



def _escape(text: str) -> str:
    return text.replace("|", "\\|")


def main(argv: list[str] | None = None) -> int:
    """Write the reference to the file named in `argv` (stdout without one)."""
    args = sys.argv[1:] if argv is None else argv
    text = nodes_markdown(default_registry())
    if args:
        Path(args[0]).write_text(text, encoding="utf-8")
    else:
        sys.stdout.write(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
