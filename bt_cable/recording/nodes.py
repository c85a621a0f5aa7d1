"""A static index of a built tree: each behaviour's path, type, category and parameters."""

from __future__ import annotations

from collections.abc import Iterator
from typing import Any

import py_trees

from bt_cable.node_meta import meta_of
from bt_cable.params import Dimension, Param
from bt_cable.registry import REGISTRY

Behaviour = py_trees.behaviour.Behaviour

# py_trees classes -> tree-language type names, for trees built by hand.
_PY_TREES_TYPES: tuple[tuple[type, str, str], ...] = (
    (py_trees.composites.Sequence, "sequence", "composite"),
    (py_trees.composites.Selector, "fallback", "composite"),
    (py_trees.composites.Parallel, "parallel", "composite"),
    (py_trees.decorators.Retry, "retry", "decorator"),
    (py_trees.decorators.Timeout, "timeout", "decorator"),
    (py_trees.decorators.Repeat, "repeat", "decorator"),
    (py_trees.decorators.Inverter, "invert", "decorator"),
    (py_trees.decorators.FailureIsSuccess, "force_success", "decorator"),
    (py_trees.decorators.SuccessIsFailure, "force_failure", "decorator"),
    (py_trees.decorators.EternalGuard, "guard", "decorator"),
)

# Class names of bt_cable's own control nodes -> (type, category), for trees built by hand.
_CONTROL_CLASS_NAMES: dict[str, tuple[str, str]] = {
    "retry": ("retry", "decorator"), "timeout": ("timeout", "decorator"),
    "repeat": ("repeat", "decorator"), "invert": ("invert", "decorator"),
    "forcesuccess": ("force_success", "decorator"),
    "forcefailure": ("force_failure", "decorator"), "guard": ("guard", "decorator"),
}

# Display units for SI parameter values.
_DISPLAY_UNITS: dict[Dimension, tuple[str, float]] = {
    Dimension.LENGTH: ("cm", 1e-2),
    Dimension.ANGLE: ("deg", 3.141592653589793 / 180.0),
    Dimension.FORCE: ("N", 1.0),
    Dimension.TORQUE: ("N*m", 1.0),
    Dimension.SPEED: ("cm/s", 1e-2),
    Dimension.ANGULAR_SPEED: ("deg/s", 3.141592653589793 / 180.0),
    Dimension.TIME: ("s", 1.0),
    Dimension.FREQUENCY: ("Hz", 1.0),
    Dimension.FRACTION: ("%", 1e-2),
    Dimension.ADMITTANCE: ("mm/s/N", 1e-3),
}


def format_value(value: Any, param: Param | None = None) -> str:
    """Human-readable parameter value: SI floats in display units when the dimension is known."""
    if isinstance(value, bool) or value is None:
        return str(value).lower()
    if isinstance(value, float | int) and param is not None and param.dimension is not None:
        unit, factor = _DISPLAY_UNITS[param.dimension]
        return f"{value / factor:.4g} {unit}"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{k}: {format_value(v)}" for k, v in value.items()) + "}"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(format_value(v) for v in value) + "]"
    return str(value)


class NodeInfo:
    """What is known about one behaviour before it ticks.

    Attributes:
        behaviour: The py_trees behaviour.
        path: Unique tree path ("/FullTask/Declutter/Comb").
        node_type: Tree-language type ("Comb", "sequence", "retry") or the class name.
        category: "leaf", "composite" or "decorator".
        name: Display name.
        parent: Parent's info, or None for the root.
        children: Children's infos, in tick order.
        declared: Declared parameters by name (leaves), for display units.
        location: "file:line:col" where the node is written, or None.
        is_leaf: True for leaves (behaviours without children).
        has_outcome: True for bt_cable leaves (they carry `.outcome` and `.measurements`).
    """

    __slots__ = ("behaviour", "category", "children", "declared", "has_outcome", "is_leaf",
                 "location", "name", "node_id", "node_type", "parent", "path")

    def __init__(self, behaviour: Behaviour, path: str, parent: NodeInfo | None) -> None:
        self.behaviour = behaviour
        self.path = path
        self.parent = parent
        self.children: list[NodeInfo] = []
        self.name: str = str(behaviour.name)
        meta = meta_of(behaviour)
        node_type, category = _type_of(behaviour)
        self.node_id: str | None = None
        self.location: str | None = None
        if meta is not None:
            node_type, category = meta.node_type, meta.category.value
            self.node_id = meta.node_id
            self.location = str(meta.location) if meta.location is not None else None
        self.node_type: str = node_type
        self.category: str = category
        self.is_leaf: bool = not behaviour.children
        self.has_outcome: bool = (hasattr(behaviour, "outcome")
                                  and hasattr(behaviour, "measurements"))
        declared = getattr(behaviour, "PARAMS", None)
        if declared is None and node_type in REGISTRY:
            declared = REGISTRY.get(node_type).params
        self.declared: dict[str, Param] = {p.name: p for p in declared or ()}

    @property
    def params(self) -> dict[str, Any]:
        """Effective parameters now (leaves include active retry overrides)."""
        live = getattr(self.behaviour, "params", None)
        if isinstance(live, dict):
            return dict(live)
        meta = meta_of(self.behaviour)
        if meta is not None:
            return dict(meta.params)
        return _py_trees_params(self.behaviour)

    def param_text(self, params: dict[str, Any] | None = None,
                   inputs: dict[str, dict[str, Any]] | None = None,
                   long: bool = True) -> list[str]:
        """Parameters (default: the effective ones now) as "name=value" in display units.

        A parameter read from another leaf's output (`inputs`, as in TickEvent.inputs)
        says where from: "direction=down (from clutter.across = down, written by
        AssessClutter at 12.30 s)", or with `long=False` "direction=down (from
        clutter.across)". One not read yet shows its reference: "direction={from: ...}".
        """
        values = self.params if params is None else params
        taken = inputs or {}
        out = []
        for k, v in values.items():
            text = f"{k}={format_value(v, self.declared.get(k))}"
            record = taken.get(k)
            if record is not None:
                source = record.get("from", "?")
                if long:
                    shown = format_value(record.get("value"), self.declared.get(k))
                    t = record.get("t")
                    when = f" at {t:.2f} s" if isinstance(t, float | int) else ""
                    text += (f" (from {source} = {shown}, written by "
                             f"{record.get('writer', '?')}{when})")
                else:
                    text += f" (from {source})"
            out.append(text)
        return out

    def ancestors(self) -> Iterator[NodeInfo]:
        """Parent, grandparent, ... up to the root."""
        node = self.parent
        while node is not None:
            yield node
            node = node.parent

    def __repr__(self) -> str:
        return f"NodeInfo({self.path!r}, {self.node_type!r})"


class TreeIndex:
    """Every behaviour of a tree, by identity and by path; built once before ticking."""

    def __init__(self, root: Behaviour) -> None:
        self._by_id: dict[int, NodeInfo] = {}
        self.by_path: dict[str, NodeInfo] = {}
        self.root: NodeInfo = self._add(root, None)

    def _add(self, behaviour: Behaviour, parent: NodeInfo | None) -> NodeInfo:
        meta = meta_of(behaviour)
        if meta is not None and meta.path:
            path = meta.path
        else:
            prefix = parent.path if parent is not None else ""
            path = f"{prefix}/{behaviour.name}"
        if path in self.by_path:
            n = 2
            while f"{path}[{n}]" in self.by_path:
                n += 1
            path = f"{path}[{n}]"
        info = NodeInfo(behaviour, path, parent)
        self._by_id[id(behaviour)] = info
        self.by_path[path] = info
        if parent is not None:
            parent.children.append(info)
        for child in behaviour.children:
            self._add(child, info)
        condition = getattr(behaviour, "condition", None)
        if isinstance(condition, Behaviour) and id(condition) not in self._by_id:
            # A guard's condition node may be held outside `children`.
            self._add(condition, info)
        return info

    def get(self, behaviour: Behaviour) -> NodeInfo:
        """The info of `behaviour`; behaviours not seen before are added under their parent."""
        info = self._by_id.get(id(behaviour))
        if info is None:
            parent = behaviour.parent
            parent_info = self._by_id.get(id(parent)) if parent is not None else None
            info = self._add(behaviour, parent_info if parent_info is not None else self.root)
        return info

    def __iter__(self) -> Iterator[NodeInfo]:
        """Depth-first, parents before children."""
        stack = [self.root]
        while stack:
            node = stack.pop()
            yield node
            stack.extend(reversed(node.children))

    def __len__(self) -> int:
        return len(self.by_path)


def _type_of(behaviour: Behaviour) -> tuple[str, str]:
    node_type = getattr(behaviour, "NODE_TYPE", "")
    if node_type:  # declared on its class: a registered control node, or a leaf
        registered = REGISTRY.get(node_type) if node_type in REGISTRY else None
        return str(node_type), registered.category.value if registered else "leaf"
    for cls, name, category in _PY_TREES_TYPES:
        if isinstance(behaviour, cls):
            return name, category
    known = _CONTROL_CLASS_NAMES.get(type(behaviour).__name__.lower())
    if known is not None:
        return known
    if isinstance(behaviour, py_trees.composites.Composite):
        return type(behaviour).__name__, "composite"
    if isinstance(behaviour, py_trees.decorators.Decorator):
        return type(behaviour).__name__, "decorator"
    return type(behaviour).__name__, "leaf"


def _py_trees_params(behaviour: Behaviour) -> dict[str, Any]:
    if isinstance(behaviour, py_trees.decorators.Retry):
        return {"attempts": behaviour.num_failures}
    attempts = getattr(behaviour, "attempts", None)
    if isinstance(attempts, int):
        return {"attempts": attempts}
    if isinstance(behaviour, py_trees.decorators.Timeout):
        return {"duration": behaviour.duration}
    if isinstance(behaviour, py_trees.decorators.Repeat):
        return {"count": behaviour.num_success}
    if isinstance(behaviour, py_trees.composites.Sequence | py_trees.composites.Selector):
        return {"memory": behaviour.memory}
    if isinstance(behaviour, py_trees.composites.Parallel):
        policy = type(behaviour.policy).__name__
        return {"policy": "one" if policy == "SuccessOnOne" else "all"}
    return {}


def retry_attempts(info: NodeInfo) -> int | None:
    """Configured attempts of a retry node, or None if unknown."""
    value = info.params.get("attempts")
    if isinstance(value, int):
        return value
    for attr in ("attempts", "num_failures"):
        value = getattr(info.behaviour, attr, None)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    return None
