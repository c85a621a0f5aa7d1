"""TreeSpec to py_trees behaviours, each carrying its NodeMeta as `bt_meta`."""

from __future__ import annotations

from collections import Counter

import py_trees

from bt_cable.data import DataBoard
from bt_cable.errors import RegistryError
from bt_cable.language.spec import NodeSpec, TreeSpec
from bt_cable.leaf import Leaf
from bt_cable.node_meta import NodeMeta
from bt_cable.registry import Registry

Behaviour = py_trees.behaviour.Behaviour


def build_tree(spec: TreeSpec, registry: Registry | None = None) -> Behaviour:
    """Build fresh py_trees behaviours for a loaded tree.

    Every node is built by its class's `build(name, params, children)` (bt_cable/registry.py)
    from the parameters the loader parsed, handed over as they are (a leaf: its
    ParamValues). Every behaviour gets `bt_meta`, and every leaf the tree's own DataBoard
    (the outputs one leaf writes for another).

    Args:
        spec: A tree from `load_tree`.
        registry: The node types to build with; default: the one the tree was loaded with.

    Returns:
        The root behaviour.
    """
    root = build_node(spec.root, registry if registry is not None else spec.registry)
    board = DataBoard()
    for behaviour in root.iterate():
        if isinstance(behaviour, Leaf):
            behaviour.bind_board(board)
    return root


def build_node(node: NodeSpec, registry: Registry, path: str = "") -> Behaviour:
    """Build one node and its descendants; `path` is the node's tree path (default "/name")."""
    path = path or f"/{node.name}"
    node_type = registry.get(node.node_type)
    if node_type.category is not node.category:
        raise RegistryError(
            f"node type '{node.node_type}' is a {node_type.category.value} in this registry, "
            f"but the tree was loaded with it as a {node.category.value}"
        )
    segments = child_segments(node.children)
    children = [
        build_node(child, registry, f"{path}/{segment}")
        for child, segment in zip(node.children, segments, strict=True)
    ]
    behaviour = node_type.build(node.name, node.params, children)
    behaviour.bt_meta = NodeMeta(
        node_type=node.node_type,
        category=node.category,
        node_id=node.node_id,
        params=dict(node.params),
        location=node.location,
        path=path,
    )
    return behaviour


def child_segments(children: tuple[NodeSpec, ...]) -> list[str]:
    """Path segments of siblings: the display name, with `#k` where siblings share one."""
    totals = Counter(child.name for child in children)
    seen: Counter[str] = Counter()
    segments = []
    for child in children:
        seen[child.name] += 1
        segments.append(
            f"{child.name}#{seen[child.name]}" if totals[child.name] > 1 else child.name
        )
    return segments
