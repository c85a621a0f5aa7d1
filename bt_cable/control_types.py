"""Declarations of composite and decorator node types: their structural keys (slots)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import Enum

from bt_cable.registry import NodeType


class SlotKind(Enum):
    """What a structural key of a control node holds."""

    NODE = "node"  # one child node (`child`, `condition`)
    NODES = "nodes"  # a list of child nodes (`children`)
    VARY = "vary"  # a list of {"<id>.<param>": value} overrides, one per retry


@dataclass(frozen=True)
class Slot:
    """A structural key in a control node's body, beside its declared parameters.

    Attributes:
        name: The YAML key (`children`, `child`, `condition`, `vary`).
        kind: What the key holds.
        doc: One-line description for the catalogue and schema.
        required: Whether the key must be present.
    """

    name: str
    kind: SlotKind
    doc: str
    required: bool = True


@dataclass(frozen=True)
class ControlNodeType(NodeType):
    """A composite or decorator: a NodeType with slots and an optional alias target.

    The factory is called as `factory(name=..., params=..., children=[...])`, where
    `children` are the built child behaviours in slot order (for `guard`: condition,
    then child) and `params` are the parsed declared parameters [SI] (for `retry`,
    `vary` too, as a list of {"<id>.<param>": SI value}).

    Attributes:
        slots: Structural keys, in the order their children are passed to the factory.
        alias_of: For an alias (`selector`), the canonical type name (`fallback`).
    """

    slots: tuple[Slot, ...] = ()
    alias_of: str | None = None

    @property
    def canonical(self) -> str:
        return self.alias_of or self.name

    def slot(self, name: str) -> Slot | None:
        for slot in self.slots:
            if slot.name == name:
                return slot
        return None
