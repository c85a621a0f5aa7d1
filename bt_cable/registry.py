"""The node catalogue: every node type the tree language knows, registered explicitly."""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, TypeVar

from bt_cable.data import Output
from bt_cable.errors import RegistryError
from bt_cable.params import Param


class Category(Enum):
    LEAF = "leaf"
    COMPOSITE = "composite"
    DECORATOR = "decorator"


@dataclass(frozen=True)
class NodeType:
    """A registered node type.

    Attributes:
        name: The YAML name (for leaves, the class's registered name: `Insert`).
        category: Leaf, composite or decorator.
        doc: One-line description shown by `bt-run --list-nodes`.
        params: Declared parameters.
        min_children: Fewest children allowed (0 for leaves, 1 for decorators).
        max_children: Most children allowed, or None for unbounded.
        factory: Builds the py_trees behaviour. For leaves, the Leaf subclass.
        check: Validates the parsed parameters together (a constraint between two of
            them); raises ParameterError. None: each parameter stands alone.
        outputs: Values the node writes when it succeeds (leaves; bt_cable/data.py).
    """

    name: str
    category: Category
    doc: str
    params: tuple[Param, ...]
    min_children: int
    max_children: int | None
    factory: Callable[..., Any]
    check: Callable[[Mapping[str, Any]], None] | None = None
    outputs: tuple[Output, ...] = ()


class Registry:
    """Name -> NodeType table; a duplicate name is an error."""

    def __init__(self) -> None:
        self._types: dict[str, NodeType] = {}

    def add(self, node_type: NodeType) -> None:
        if node_type.name in self._types:
            raise RegistryError(f"node type '{node_type.name}' is already registered")
        self._types[node_type.name] = node_type

    def get(self, name: str) -> NodeType:
        try:
            return self._types[name]
        except KeyError:
            raise RegistryError(f"unknown node type '{name}'") from None

    def __contains__(self, name: object) -> bool:
        return name in self._types

    def __iter__(self) -> Iterator[NodeType]:
        return iter(sorted(self._types.values(), key=lambda t: (t.category.value, t.name)))

    def names(self) -> list[str]:
        return sorted(self._types)


REGISTRY = Registry()

L = TypeVar("L", bound=type)


def register_leaf(name: str) -> Callable[[L], L]:
    """Class decorator: register a Leaf subclass under its YAML `name`.

    The class must define `PARAMS` (a tuple of Param) and a docstring whose first
    line is the catalogue's one-line doc; `OUTPUTS` (a tuple of Output) if it writes
    values for other leaves. An output named like a parameter is an error.
    """

    def wrap(cls: L) -> L:
        doc = (cls.__doc__ or "").strip().splitlines()
        cls.NODE_TYPE = name  # type: ignore[attr-defined]
        outputs = tuple(getattr(cls, "OUTPUTS", ()))
        names = [o.name for o in outputs]
        if len(set(names)) != len(names):
            raise RegistryError(f"leaf '{name}' declares an output twice: {names}")
        REGISTRY.add(NodeType(
            name=name,
            category=Category.LEAF,
            doc=doc[0] if doc else "",
            params=tuple(getattr(cls, "PARAMS", ())),
            min_children=0,
            max_children=0,
            factory=cls,
            check=getattr(cls, "check_params", None),
            outputs=outputs,
        ))
        return cls

    return wrap
