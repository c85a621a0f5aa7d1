"""The node catalogue: every node type the tree language knows, declared on its class.

One way to declare a node type, leaf or control node alike: a class with its
declaration in class attributes, registered explicitly under its YAML name:

    @register_node("Comb")
    class Comb(Leaf):
        \"\"\"Comb the cables aside ...  (first line: the catalogue's one-line doc)\"\"\"

        PARAMS = (Param("length", unit=LENGTH, default=0.04, min=0.002, max=0.2,
                        doc="stroke length [m]"), ...)

- `PARAMS`: the declared parameters (bt_cable/params.py), every part named.
- `SLOTS`: the structural keys of a control node (`children`, `child`, `condition`,
  `vary`); none for a leaf. They fix the category: a list of nodes makes a composite,
  single nodes a decorator, no slot a leaf.
- `OUTPUTS`: the values a leaf writes when it succeeds (bt_cable/data.py).
- `build(name, params, children)`: builds the behaviour from the parsed parameters [SI]
  (a ParamValues, parsed once by the loader) and the built children in slot order.
- `check_params(params)`: a constraint between parameters (ParameterError), if any.

The declaration is checked when the class is registered (DeclarationError): a wrong
declaration never reaches a tree file.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from enum import Enum
from typing import Any, ClassVar, TypeVar

from bt_cable.data import Output
from bt_cable.errors import DeclarationError, ParameterError, RegistryError
from bt_cable.params import DataRef, Param, ParamValues


class Category(Enum):
    LEAF = "leaf"
    COMPOSITE = "composite"
    DECORATOR = "decorator"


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


class DeclaredNode:
    """The class-side declaration every node type has (mixed into Leaf and the control
    nodes); see the module docstring."""

    NODE_TYPE: ClassVar[str] = ""
    PARAMS: ClassVar[tuple[Param, ...]] = ()
    SLOTS: ClassVar[tuple[Slot, ...]] = ()
    OUTPUTS: ClassVar[tuple[Output, ...]] = ()

    @classmethod
    def check_params(cls, params: Mapping[str, Any]) -> None:
        """Check the parameters together, beyond each one's own range (a constraint
        between two of them); raise ParameterError. The loader calls it on every tree
        node, so the error is reported with its file location. Default: nothing to check.
        """

    @classmethod
    def parse_params(cls, given: Mapping[str, Any]) -> ParamValues:
        """`given` (YAML-like values: "5 cm", 3, true) parsed against PARAMS with defaults,
        then checked together (check_params); ParameterError on the first problem.

        The programmatic path, for a node built by hand; the tree loader parses each value
        with its location instead (bt_cable/language/validate.py), and its ParamValues
        pass through unchanged. A DataRef value is kept: the leaf parses it when it starts.
        """
        if isinstance(given, ParamValues) and given.declared is cls.PARAMS:
            return given
        table = {p.name: p for p in cls.PARAMS}
        unknown = sorted(set(given) - set(table))
        if unknown:
            raise ParameterError(f"unknown parameter(s) {', '.join(unknown)}; expected "
                                 f"{', '.join(table) or 'none'}")
        values: dict[str, Any] = {}
        for param in cls.PARAMS:
            if param.name in given:
                value = given[param.name]
                values[param.name] = value if isinstance(value, DataRef) else param.parse(value)
            elif param.required:
                raise ParameterError(f"missing required parameter '{param.name}'")
            else:
                values[param.name] = param.default
        parsed = ParamValues(cls.PARAMS, values)
        if not parsed.data_refs():  # with data: checked when the leaf starts
            cls.check_params(parsed)
        return parsed

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any], children: Sequence[Any]) -> Any:
        """The behaviour for a tree node: `params` parsed [SI], `children` built, in slot
        order. Default: `cls(name, params)` (a leaf)."""
        return cls(name, params)  # type: ignore[call-arg]


@dataclass(frozen=True)
class NodeType:
    """A registered node type: a class's declaration under one YAML name.

    Attributes:
        name: The YAML name (`Insert`, `sequence`, `selector`).
        category: Leaf, composite or decorator (from the slots).
        doc: One-line description shown by `bt-run --list-nodes`.
        params: Declared parameters.
        min_children: Fewest children allowed (0 for leaves, 1 for decorators).
        max_children: Most children allowed, or None for unbounded.
        node_class: The class that declares it.
        slots: Structural keys, in the order their children are passed to `build`.
        outputs: Values the node writes when it succeeds (leaves; bt_cable/data.py).
        alias_of: For an alias (`selector`), the canonical type name (`fallback`).
    """

    name: str
    category: Category
    doc: str
    params: tuple[Param, ...]
    min_children: int
    max_children: int | None
    node_class: type[DeclaredNode]
    slots: tuple[Slot, ...] = ()
    outputs: tuple[Output, ...] = ()
    alias_of: str | None = None

    @property
    def canonical(self) -> str:
        return self.alias_of or self.name

    @property
    def check(self) -> Callable[[Mapping[str, Any]], None]:
        """The node's check between parameters (ParameterError)."""
        return self.node_class.check_params

    def build(self, name: str, params: Mapping[str, Any], children: Sequence[Any] = ()) -> Any:
        """Build the behaviour (see DeclaredNode.build)."""
        return self.node_class.build(name, params, children)

    def slot(self, name: str) -> Slot | None:
        for slot in self.slots:
            if slot.name == name:
                return slot
        return None


def declare(cls: type[DeclaredNode], name: str | None = None,
            aliases: Sequence[str] = ()) -> list[NodeType]:
    """The NodeTypes `cls` declares (its name, then its aliases); DeclarationError, naming
    the class, when the declaration is incomplete or contradicts itself."""
    type_name = name or cls.NODE_TYPE
    where = f"node type '{type_name}' ({cls.__module__}.{cls.__qualname__})"
    if not type_name:
        raise DeclarationError(f"{cls.__qualname__}: no node type name (register_node(name))")
    if not isinstance(cls, type) or not issubclass(cls, DeclaredNode):
        raise DeclarationError(f"{where}: a node type is a DeclaredNode subclass (Leaf, or a "
                               "control node mixing in DeclaredNode)")
    lines = (cls.__doc__ or "").strip().splitlines()
    if not lines or not lines[0].strip():
        raise DeclarationError(f"{where}: the class needs a docstring; its first line is the "
                               "catalogue's one-line doc")
    params, slots, outputs = cls.PARAMS, cls.SLOTS, cls.OUTPUTS
    for attribute, value, item in (("PARAMS", params, Param), ("SLOTS", slots, Slot),
                                   ("OUTPUTS", outputs, Output)):
        if not isinstance(value, tuple) or not all(isinstance(v, item) for v in value):
            raise DeclarationError(f"{where}: {attribute} must be a tuple of "
                                   f"{item.__name__}, got {value!r}")
    keys = [p.name for p in params] + [s.name for s in slots]  # the keys of a body
    for group, names in (("parameter or slot", keys), ("output", [o.name for o in outputs])):
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise DeclarationError(f"{where}: {group} {', '.join(twice)} declared twice")
    reserved = sorted({"name", "id"} & set(keys))
    if reserved:
        raise DeclarationError(f"{where}: {', '.join(reserved)} is reserved for every node")
    kinds = [s.kind for s in slots]
    nodes = kinds.count(SlotKind.NODE)
    if SlotKind.NODES in kinds:
        if nodes or kinds.count(SlotKind.NODES) > 1:
            raise DeclarationError(f"{where}: a composite has one list of nodes and no "
                                   "single-node slot")
        category, low, high = Category.COMPOSITE, 1, None
    elif nodes:
        category, low, high = Category.DECORATOR, nodes, nodes
    elif slots:
        raise DeclarationError(f"{where}: slots without a node slot")
    else:
        category, low, high = Category.LEAF, 0, 0
    if outputs and category is not Category.LEAF:
        raise DeclarationError(f"{where}: only leaves declare outputs")
    base = NodeType(name=type_name, category=category, doc=lines[0].strip(), params=params,
                    min_children=low, max_children=high, node_class=cls, slots=slots,
                    outputs=outputs)
    return [base] + [NodeType(name=alias, category=category, doc=f"Alias of {type_name}.",
                              params=params, min_children=low, max_children=high,
                              node_class=cls, slots=slots, outputs=outputs,
                              alias_of=type_name) for alias in aliases]


class Registry:
    """Name -> NodeType table; a duplicate name is an error."""

    def __init__(self) -> None:
        self._types: dict[str, NodeType] = {}

    def add(self, node_type: NodeType) -> None:
        if node_type.name in self._types:
            raise RegistryError(f"node type '{node_type.name}' is already registered")
        self._types[node_type.name] = node_type

    def register(self, cls: type[DeclaredNode], name: str | None = None) -> None:
        """Add the node type `cls` declares, under `name` (default: its NODE_TYPE), with
        the aliases it was registered with."""
        aliases = () if name is not None else getattr(cls, "NODE_ALIASES", ())
        for node_type in declare(cls, name, aliases):
            self.add(node_type)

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

N = TypeVar("N", bound=type[DeclaredNode])


def register_node(name: str, *, aliases: Sequence[str] = ()) -> Callable[[N], N]:
    """Class decorator: register a node type in REGISTRY under its YAML `name` (and each
    of `aliases`), checking its declaration (see the module docstring)."""

    def wrap(cls: N) -> N:
        cls.NODE_TYPE = name
        cls.NODE_ALIASES = tuple(aliases)  # type: ignore[attr-defined]
        REGISTRY.register(cls)
        return cls

    return wrap
