"""The node catalogue printed by `bt-run --list-nodes`, from the registry's declarations."""

from __future__ import annotations

from bt_cable.language.describe_params import details, kind_text
from bt_cable.registry import Category, NodeType, Registry, SlotKind

_SLOT_KIND = {
    SlotKind.NODE: "node",
    SlotKind.NODES: "list of nodes",
    SlotKind.VARY: "list of overrides",
}
_HEADINGS = {
    Category.COMPOSITE: "Composites",
    Category.DECORATOR: "Decorators",
    Category.LEAF: "Leaves",
}


def format_catalogue(registry: Registry) -> str:
    """Every node type by category: one-line doc, then each parameter and structural key.

    Each parameter line reads `name  kind [SI unit; units: ...]  default/required,
    range, choices  doc`.
    """
    lines: list[str] = []
    for category in (Category.COMPOSITE, Category.DECORATOR, Category.LEAF):
        types = [t for t in registry if t.category is category]
        if not types:
            continue
        if lines:
            lines.append("")
        lines.append(f"{_HEADINGS[category]}:")
        for node_type in types:
            lines.extend(_node_lines(node_type))
    lines.append("")
    lines.append("Every node also takes 'name' (display name) and 'id' (for retry 'vary' keys).")
    lines.append("'-> name' rows are outputs: a leaf parameter takes one as {from: <id>.<name>}.")
    return "\n".join(lines) + "\n"


def _node_lines(node_type: NodeType) -> list[str]:
    lines = [f"  {node_type.name} ({node_type.category.value}): {node_type.doc}"]
    rows: list[tuple[str, str, str, str]] = []
    if node_type.alias_of:
        lines[0] += f" [same as {node_type.alias_of}]"
    for slot in node_type.slots:
        rows.append((slot.name, _SLOT_KIND[slot.kind],
                     "required" if slot.required else "optional", slot.doc))
    for param in node_type.params:
        rows.append((param.name, kind_text(param), ", ".join(details(param)), param.doc))
    for output in node_type.outputs:
        rows.append((f"-> {output.name}", output.type_text(), "output", output.doc))
    if not rows:
        return lines
    widths = [max(len(row[i]) for row in rows) for i in range(3)]
    for row in rows:
        cells = [row[i].ljust(widths[i]) for i in range(3)]
        lines.append(f"      {'  '.join(cells)}  {row[3]}".rstrip())
    return lines
