"""Metadata attached to every built behaviour, for recording and failure attribution."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from bt_cable.errors import Location
from bt_cable.registry import Category


@dataclass(frozen=True)
class NodeMeta:
    """Where a behaviour came from and how it was parameterized.

    Attributes:
        node_type: Registered type name (`Insert`, `sequence`, `retry`).
        category: Leaf, composite or decorator.
        node_id: The `id` given in YAML, or None.
        params: Declared parameters after defaults and references [SI].
        location: Where the node is written (file:line:col).
        path: Tree path of display names, e.g. "/FullTask/Declutter/Comb".
    """

    node_type: str
    category: Category
    node_id: str | None
    params: dict[str, Any] = field(default_factory=dict)
    location: Location | None = None
    path: str = ""


def meta_of(behaviour: Any) -> NodeMeta | None:
    """The NodeMeta of a built behaviour, or None for behaviours built by hand."""
    meta = getattr(behaviour, "bt_meta", None)
    return meta if isinstance(meta, NodeMeta) else None
