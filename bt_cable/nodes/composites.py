"""Composite node types (sequence, fallback/selector, parallel), registered in REGISTRY."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import py_trees

from bt_cable.control_types import ControlNodeType, Slot, SlotKind
from bt_cable.errors import ParameterError
from bt_cable.params import Kind, Param
from bt_cable.registry import REGISTRY, Category, Registry

Behaviour = py_trees.behaviour.Behaviour

MEMORY = Param(
    "memory",
    "Resume from the running child on the next tick (false: re-check earlier children).",
    kind=Kind.BOOL,
    default=True,
)
POLICY = Param(
    "policy",
    "Succeed when all children succeed, or when one does; any failure fails.",
    kind=Kind.CHOICE,
    default="all",
    choices=("all", "one"),
)
CHILDREN = Slot("children", SlotKind.NODES, "The child nodes, ticked in order.")


def make_sequence(
    name: str, params: Mapping[str, Any], children: Sequence[Behaviour]
) -> py_trees.composites.Sequence:
    """A py_trees Sequence (memory as declared, default true)."""
    return py_trees.composites.Sequence(
        name=name, memory=bool(params.get("memory", True)), children=list(children)
    )


def make_fallback(
    name: str, params: Mapping[str, Any], children: Sequence[Behaviour]
) -> py_trees.composites.Selector:
    """A py_trees Selector (memory as declared, default true)."""
    return py_trees.composites.Selector(
        name=name, memory=bool(params.get("memory", True)), children=list(children)
    )


def make_parallel(
    name: str, params: Mapping[str, Any], children: Sequence[Behaviour]
) -> py_trees.composites.Parallel:
    """A py_trees Parallel: policy `all` (SuccessOnAll) or `one` (SuccessOnOne)."""
    policy_name = params.get("policy", "all")
    policy: py_trees.common.ParallelPolicy.Base
    if policy_name == "all":
        policy = py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True)
    elif policy_name == "one":
        policy = py_trees.common.ParallelPolicy.SuccessOnOne()
    else:
        raise ParameterError(f"parallel '{name}': policy must be all or one, got {policy_name!r}")
    return py_trees.composites.Parallel(name=name, policy=policy, children=list(children))


def _composite(
    name: str, doc: str, params: tuple[Param, ...], factory: Any, alias_of: str | None = None
) -> ControlNodeType:
    return ControlNodeType(
        name=name,
        category=Category.COMPOSITE,
        doc=doc,
        params=params,
        min_children=1,
        max_children=None,
        factory=factory,
        slots=(CHILDREN,),
        alias_of=alias_of,
    )


NODE_TYPES: tuple[ControlNodeType, ...] = (
    _composite(
        "sequence", "Tick children in order; fail on the first failure.", (MEMORY,), make_sequence
    ),
    _composite(
        "fallback", "Tick children in order until one succeeds; fail if all fail.",
        (MEMORY,), make_fallback,
    ),
    _composite(
        "selector", "Alias of fallback.", (MEMORY,), make_fallback, alias_of="fallback"
    ),
    _composite(
        "parallel", "Tick all children every tick; success on all (or one) of them.",
        (POLICY,), make_parallel,
    ),
)


def register(registry: Registry) -> None:
    """Add the composite node types to `registry`."""
    for node_type in NODE_TYPES:
        registry.add(node_type)


register(REGISTRY)
