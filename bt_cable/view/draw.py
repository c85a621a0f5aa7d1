"""The tree as the snapshot renderer draws it, without running it (`bt-run --draw`)."""

from __future__ import annotations

import sys
from collections.abc import Mapping
from pathlib import Path

from bt_cable.errors import ConfigurationError
from bt_cable.language.builder import build_tree
from bt_cable.language.loader import load_tree
from bt_cable.recording.render_svg import render_svg
from bt_cable.recording.run_folder import write_atomic
from bt_cable.recording.snapshot import TickTracker


def draw_tree(path: Path, overrides: Mapping[str, str] | None = None) -> str:
    """Load and build a tree file and render it before its first tick (every node INVALID).

    Args:
        path: The tree file (.yaml).
        overrides: `--set` parameter overrides.

    Returns:
        The SVG text (boxes carry `data-path` and `data-status`).

    Raises:
        TreeFileError: The tree file is invalid (located diagnostics).
    """
    spec = load_tree(path, dict(overrides) if overrides else None)
    root = build_tree(spec)
    return render_svg(TickTracker(root).snapshot(spec.name))


def run_tree_svg(folder: Path, record: Mapping[str, object]) -> str:
    """The drawing of a run's tree: its final snapshot, else its tree file drawn anew.

    Raises:
        ConfigurationError: Neither the snapshot nor the tree file is there.
    """
    snapshot = Path(folder) / "snapshot_final.svg"
    if snapshot.is_file():
        return snapshot.read_text(encoding="utf-8")
    run = record.get("run")
    tree_file = run.get("tree_file") if isinstance(run, dict) else None
    overrides = run.get("overrides") if isinstance(run, dict) else None
    if tree_file and Path(str(tree_file)).is_file():
        return draw_tree(Path(str(tree_file)),
                         overrides if isinstance(overrides, dict) else None)
    raise ConfigurationError(
        f"{folder} has no snapshot_final.svg (run with --snapshots end or every-change) and "
        f"its tree file {tree_file!r} is not here to draw")


def write_drawing(svg: str, out: Path | None) -> None:
    """Write the SVG to `out`, or to stdout when `out` is None."""
    if out is None:
        sys.stdout.write(svg)
        return

    if out.parent and not out.parent.exists():
        raise ConfigurationError(f"cannot write {out}: folder {out.parent} does not exist")
    write_atomic(out, svg)
