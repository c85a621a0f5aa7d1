"""Snapshots as SVG (written directly, no graphviz needed) and as DOT text for graphviz users."""

from __future__ import annotations

import textwrap
from dataclasses import dataclass, field
from xml.sax.saxutils import escape, quoteattr

from bt_cable.recording.snapshot import Snapshot, SnapshotNode

# status -> (fill, stroke); unvisited nodes use the same hue, faded and dashed.
COLOURS: dict[str, tuple[str, str]] = {
    "SUCCESS": ("#c8e6c9", "#2e7d32"),
    "FAILURE": ("#ffcdd2", "#c62828"),
    "ERROR": ("#ef9a9a", "#b71c1c"),
    "RUNNING": ("#bbdefb", "#1565c0"),
    "INVALID": ("#eeeeee", "#9e9e9e"),
}
_BOX_W = 210
_GAP_X = 18
_GAP_Y = 36
_LINE_H = 14
_PAD = 6
_CHARS = 31  # characters per line at the font size used
_MAX_PARAM_LINES = 4
_MAX_REASON_LINES = 3
_STACK_GAP = 10  # between stacked leaves [px]
_RAIL = 8  # rail of a stacked column, left of the boxes [px]


@dataclass
class _Box:
    node: SnapshotNode
    lines: list[tuple[str, str]]  # (css class, text)
    depth: int
    x: float = 0.0  # centre
    y: float = 0.0  # top
    height: float = 0.0
    children: list[_Box] = field(default_factory=list)
    stacked: bool = False  # children are leaves drawn in a column below, on a rail


def render_svg(snapshot: Snapshot) -> str:
    """A top-down drawing of the snapshot: one box per node, coloured by status.

    Boxes carry `data-path` and `data-status` attributes so tools (and tests) can find
    nodes. Unvisited nodes show their last known status, faded with a dashed border.
    A node whose children are all leaves (two or more) draws them as a column below
    it, joined by a rail on the left, which keeps wide trees readable.
    """
    root = _boxes(snapshot.root, 0)
    slots = [0]
    _place_x(root, slots)
    for box in _walk(root):
        box.height = 2 * _PAD + _LINE_H * len(box.lines)
    _place_y(root, 44.0)
    width = max(slots[0] * (_BOX_W + _GAP_X) + _GAP_X, 420)
    height = max(b.y + b.height for b in _walk(root)) + 20
    out: list[str] = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
        f'viewBox="0 0 {width:.0f} {height:.0f}" font-family="DejaVu Sans, Arial, sans-serif" '
        'font-size="11">',
        "<style>.type{font-weight:bold}.reason{fill:#b71c1c}.note{fill:#e65100}"
        ".faded{opacity:0.55}.param{fill:#333}.evidence{fill:#6d4c41}</style>",
        f'<rect width="{width:.0f}" height="{height:.0f}" fill="#ffffff"/>',
    ]
    title = snapshot.title or "bt-cable snapshot"
    out.append(f'<text x="{_GAP_X}" y="18" font-size="14" font-weight="bold">'
               f"{escape(title)}</text>")
    out.append(f'<text x="{_GAP_X}" y="34" fill="#555">after {snapshot.tick + 1} ticks, '
               f't = {snapshot.time:.2f} s</text>')  # counted as the summary counts them
    for box in _walk(root):
        if box.stacked:
            rail = box.x - _BOX_W / 2 - _RAIL
            last = box.children[-1]
            top_y = box.y + box.height / 2
            out.append(f'<path d="M{rail + _RAIL:.1f},{top_y:.1f} H{rail:.1f} '
                       f'V{last.y + last.height / 2:.1f}" fill="none" stroke="#777" '
                       'stroke-width="1.2"/>')
            for child in box.children:
                y = child.y + child.height / 2
                out.append(f'<path d="M{rail:.1f},{y:.1f} H{rail + _RAIL:.1f}" fill="none" '
                           'stroke="#777" stroke-width="1.2"/>')
            continue
        for child in box.children:
            x0, y0 = box.x, box.y + box.height
            x1, y1 = child.x, child.y
            mid = y0 + _GAP_Y / 2
            out.append(f'<path d="M{x0:.1f},{y0:.1f} V{mid:.1f} H{x1:.1f} V{y1:.1f}" '
                       'fill="none" stroke="#777" stroke-width="1.2"/>')
    for box in _walk(root):
        out.append(_box_svg(box))
    out.append("</svg>")
    return "\n".join(out) + "\n"


def _boxes(node: SnapshotNode, depth: int) -> _Box:
    lines: list[tuple[str, str]] = [("type", _label(node))]
    if node.name != node.node_type:
        lines.append(("name", _clip(node.name)))
    params = [_clip(p) for p in node.param_text]
    if len(params) > _MAX_PARAM_LINES:
        params = [*params[: _MAX_PARAM_LINES - 1], f"… {len(params) - _MAX_PARAM_LINES + 1} more"]
    lines.extend(("param", p) for p in params)
    if node.status in ("FAILURE", "ERROR") and node.reason:
        wrapped = textwrap.wrap(node.reason, _CHARS)[:_MAX_REASON_LINES]
        lines.extend(("reason", w) for w in wrapped)
        if node.evidence:
            shown = ", ".join(f"{k}={v:.3g}" if isinstance(v, float) else f"{k}={v}"
                              for k, v in node.evidence.items())
            lines.append(("evidence", _clip(shown)))
    if node.interrupted:
        lines.append(("note", "interrupted while running"))
    if node.failed_earlier:
        lines.extend(("note", w) for w in textwrap.wrap(node.failed_earlier, _CHARS)[:2])
    box = _Box(node, lines, depth)
    box.children = [_boxes(c, depth + 1) for c in node.children]
    box.stacked = len(node.children) >= 2 and all(not c.children for c in node.children)
    return box


def _label(node: SnapshotNode) -> str:
    count = ""
    if node.failures or node.successes > 1:
        count = f"  ✔{node.successes} ✘{node.failures}"
    return _clip(f"{node.node_type} [{node.status.lower()}]{count}")


def _clip(text: str) -> str:
    return text if len(text) <= _CHARS else text[: _CHARS - 1] + "…"


def _place_x(box: _Box, slots: list[int]) -> None:
    """Leaves take consecutive slots; a parent sits centred over its children."""
    if not box.children or box.stacked:
        box.x = _GAP_X + slots[0] * (_BOX_W + _GAP_X) + _BOX_W / 2
        slots[0] += 1
        for child in box.children:
            child.x = box.x
        return
    for child in box.children:
        _place_x(child, slots)
    box.x = (box.children[0].x + box.children[-1].x) / 2


def _place_y(box: _Box, top: float) -> None:
    """Children one gap below their parent (siblings level), or stacked in a column."""
    box.y = top
    y = top + box.height + (_STACK_GAP if box.stacked else _GAP_Y)
    for child in box.children:
        if box.stacked:
            child.y = y
            y += child.height + _STACK_GAP
        else:
            _place_y(child, y)


def _walk(box: _Box) -> list[_Box]:
    """The box and its descendants, parents first."""
    out = [box]
    for child in box.children:
        out.extend(_walk(child))
    return out


def _box_svg(box: _Box) -> str:
    node = box.node
    fill, stroke = COLOURS.get(node.status, COLOURS["INVALID"])
    faded = not node.visited and node.status != "INVALID"
    left = box.x - _BOX_W / 2
    classes = f"node {node.status.lower()}" + (" faded" if faded else "")
    dash = ' stroke-dasharray="5,3"' if not node.visited else ""
    width = 2.5 if node.status in ("FAILURE", "ERROR") and node.visited else 1.5
    parts = [
        f'<g class="{classes}" data-path={quoteattr(node.path)} data-status="{node.status}">',
        f"<title>{escape(node.path)}</title>",
        f'<rect x="{left:.1f}" y="{box.y:.1f}" width="{_BOX_W}" height="{box.height:.1f}" '
        f'rx="6" fill="{fill}" stroke="{stroke}" stroke-width="{width}"{dash}/>',
    ]
    for i, (css, text) in enumerate(box.lines):
        y = box.y + _PAD + _LINE_H * (i + 1) - 3
        parts.append(f'<text class="{css}" x="{left + _PAD:.1f}" y="{y:.1f}">{escape(text)}</text>')
    parts.append("</g>")
    return "\n".join(parts)


def to_dot(snapshot: Snapshot) -> str:
    """The snapshot as graphviz DOT text, coloured by status (render with `dot -Tsvg`)."""
    lines = [
        "digraph snapshot {",
        '  graph [rankdir=TB, fontname="Helvetica"'
        + (f", label={_dot_str(snapshot.title)}, labelloc=t" if snapshot.title else "") + "];",
        '  node [shape=box, style="rounded,filled", fontname="Helvetica", fontsize=10];',
    ]
    ids: dict[str, str] = {}
    for i, node in enumerate(snapshot.walk()):
        ids[node.path] = f"n{i}"
        fill, stroke = COLOURS.get(node.status, COLOURS["INVALID"])
        label = [f"{node.node_type} [{node.status.lower()}]"]
        if node.name != node.node_type:
            label.append(node.name)
        label.extend(node.param_text[:_MAX_PARAM_LINES])
        if node.status in ("FAILURE", "ERROR") and node.reason:
            label.extend(textwrap.wrap(node.reason, 40)[:_MAX_REASON_LINES])
        style = '"rounded,filled"' if node.visited else '"rounded,filled,dashed"'
        lines.append(f"  n{i} [label={_dot_str(chr(10).join(label))}, fillcolor=\"{fill}\", "
                     f"color=\"{stroke}\", style={style}];")
    for node in snapshot.walk():
        for child in node.children:
            lines.append(f"  {ids[node.path]} -> {ids[child.path]};")
    lines.append("}")
    return "\n".join(lines) + "\n"


def _dot_str(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"').replace("\n", "\\n") + '"'
