"""The validated, fully resolved form of a tree file: what build_tree turns into behaviours."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from typing import Any

from bt_cable.errors import Location
from bt_cable.registry import Category, Registry


@dataclass(frozen=True)
class NodeSpec:
    """One validated node; includes are already expanded.

    Attributes:
        node_type: Canonical registered type name (`Comb`, `sequence`, `fallback`).
        category: Leaf, composite or decorator.
        name: Display name (the behaviour's name).
        node_id: The `id` given in YAML, or None.
        params: Declared parameters after references and defaults [SI], parsed once:
            the ParamValues the node is built with; for `retry` also `vary` (a list of
            {"<id>.<param>": SI value}).
        location: Where the node's type key is written.
        children: Child nodes in slot order (guard: condition, then child).
    """

    node_type: str
    category: Category
    name: str
    node_id: str | None
    params: Mapping[str, Any]
    location: Location
    children: tuple[NodeSpec, ...] = ()

    def walk(self) -> Iterator[NodeSpec]:
        """This node and its descendants, depth first, parents before children."""
        yield self
        for child in self.children:
            yield from child.walk()


@dataclass(frozen=True)
class TreeSpec:
    """A loaded tree file.

    Attributes:
        name: The tree's name (`name:` or the file stem).
        doc: The one-line description, or "".
        file: The file as given to load_tree.
        params: The top-level tree parameters after `--set` overrides (raw YAML values).
        root: The root node.
        registry: The registry the tree was validated against (build_tree uses it).
        autonomy: The autonomy level the file declares (`autonomy:`), or None.
    """

    name: str
    doc: str
    file: str
    params: dict[str, Any]
    root: NodeSpec
    registry: Registry = field(repr=False, compare=False, default_factory=Registry)
    autonomy: str | None = None
