"""Snapshots as terminal text: one node a line, status glyph, parameters, failure reason."""

from __future__ import annotations

import os
from typing import TextIO

from bt_cable.recording.snapshot import Snapshot, SnapshotNode

GLYPHS = {"SUCCESS": "✔", "FAILURE": "✘", "RUNNING": "▶", "INVALID": "·", "ERROR": "!"}
_COLOURS = {"SUCCESS": "32", "FAILURE": "31", "RUNNING": "34", "INVALID": "90", "ERROR": "1;31"}
_DIM = "2"
_RESET = "\x1b[0m"


def colour_enabled(stream: TextIO) -> bool:
    """True when `stream` is a terminal and NO_COLOR is not set."""
    if os.environ.get("NO_COLOR"):
        return False
    isatty = getattr(stream, "isatty", None)
    return bool(isatty and isatty())


def render_text(snapshot: Snapshot, *, colour: bool = False, params: bool = True) -> str:
    """The snapshot as indented lines.

    Args:
        snapshot: What to render.
        colour: Add ANSI colours (use `colour_enabled(stream)` to decide).
        params: Show each node's parameters.

    Unvisited nodes (their status is from an earlier tick) are dimmed, and marked "done
    before the last tick" when colour is off.
    """
    lines: list[str] = []
    if snapshot.title:
        lines.append(snapshot.title)
    # Ticks counted as the run's summary counts them (the snapshot's tick is 0-based).
    lines.append(f"after {snapshot.tick + 1} ticks, t = {snapshot.time:.2f} s")
    _render(snapshot.root, "", "", lines, colour, params)
    return "\n".join(lines) + "\n"


def _render(node: SnapshotNode, first: str, rest: str, lines: list[str], colour: bool,
            params: bool) -> None:
    lines.append(first + _line(node, colour, params))
    for i, child in enumerate(node.children):
        last = i == len(node.children) - 1
        _render(child, rest + ("└─ " if last else "├─ "), rest + ("   " if last else "│  "),
                lines, colour, params)


def _line(node: SnapshotNode, colour: bool, params: bool) -> str:
    glyph = GLYPHS.get(node.status, "?")
    label = node.node_type if node.name == node.node_type else f"{node.node_type} '{node.name}'"
    parts = [f"{glyph} {label}"]
    if params and node.param_text:
        parts.append("  " + " ".join(node.param_text))
    notes: list[str] = []
    if node.status in ("FAILURE", "ERROR") and node.reason:
        notes.append(node.reason)
    elif node.status == "RUNNING" and node.feedback:
        notes.append(node.feedback)
    if node.interrupted:
        notes.append("interrupted")
    if node.failed_earlier:
        notes.append(node.failed_earlier)
    if "FAILURE" in node.visits[:-1]:
        notes.append(f"visits this tick: {'->'.join(node.visits)}")
    if not node.visited and node.status != "INVALID" and not colour:
        notes.append("done before the last tick")
    text = "".join(parts) + ("  — " + "; ".join(notes) if notes else "")
    if not colour:
        return text
    code = _COLOURS.get(node.status, "0")
    if not node.visited:
        code = f"{code};{_DIM}"
    return f"\x1b[{code}m{text}{_RESET}"
