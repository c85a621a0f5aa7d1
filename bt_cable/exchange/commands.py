"""`bt-run --export-xml` and `bt-run --import-xml`: the exchange modes of the command line."""

from __future__ import annotations

import sys
import tempfile
from collections.abc import Mapping, Sequence
from pathlib import Path

from bt_cable.errors import ConfigurationError, TreeFileError
from bt_cable.exchange.export_xml import export_xml
from bt_cable.exchange.import_xml import import_xml, write_trees
from bt_cable.language.loader import check_tree, load_tree


def export_command(trees: Sequence[str], overrides: Mapping[str, str], out: Path | None) -> int:
    """Write the tree as BT.CPP 4 XML to `out` (or stdout); returns the exit status.

    Raises:
        TreeFileError: The tree file is invalid (the CLI prints it located, exit 2).
        ConfigurationError: Not exactly one tree, or `out` cannot be written.
    """
    if len(trees) != 1:
        raise ConfigurationError(f"--export-xml converts one tree file, got {len(trees)}")
    text = export_xml(load_tree(trees[0], overrides or None))
    if out is None:
        sys.stdout.write(text)
        return 0
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as exc:
        raise ConfigurationError(f"cannot write {out}: {exc.strerror or exc}") from None
    print(f"wrote {out}", file=sys.stderr)
    return 0


def import_command(files: Sequence[str], out: Path | None) -> int:
    """Convert a BT.CPP XML file into bt-cable YAML at `out` (or stdout) and validate it.

    Subtrees become files `<ID>.yaml` beside `out`, included by the main file. Returns
    the exit status.

    Raises:
        TreeFileError: The XML has what bt-cable cannot express, or the converted tree
            is invalid (each problem located).
        ConfigurationError: Not exactly one file, or no `--out` for a tree with subtrees.
    """
    if len(files) != 1:
        raise ConfigurationError(f"--import-xml converts one XML file, got {len(files)}")
    source = files[0]
    documents = import_xml(source)
    if out is None and len(documents) > 1:
        raise ConfigurationError(
            f"{source} holds subtrees ({', '.join(list(documents)[1:])}), which become files "
            "of their own: give --out FILE.yaml")
    if out is not None:
        clash = [d for d in list(documents)[1:] if out.parent / f"{d}.yaml" == out]
        if clash:
            raise ConfigurationError(f"--out {out} would be overwritten by subtree {clash[0]}; "
                                     "choose another name")
        try:
            paths = write_trees(documents, out, source)
        except OSError as exc:
            raise ConfigurationError(f"cannot write {out}: {exc.strerror or exc}") from None
        diagnostics = check_tree(paths[0])
        if diagnostics:
            raise TreeFileError(diagnostics)
        for path in paths:
            print(f"wrote {path}", file=sys.stderr)
        return 0
    with tempfile.TemporaryDirectory() as folder:
        [path] = write_trees(documents, Path(folder) / "tree.yaml", source)
        diagnostics = check_tree(path)
        if diagnostics:
            raise TreeFileError(diagnostics)
        sys.stdout.write(path.read_text(encoding="utf-8"))
    return 0
