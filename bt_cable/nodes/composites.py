"""Composite node types (sequence, fallback/selector, parallel): py_trees' own, declared."""

from __future__ import annotations

from collections import abc
from collections.abc import Mapping
from typing import Any

import py_trees

from bt_cable.params import Kind, Param
from bt_cable.registry import DeclaredNode, Slot, SlotKind, register_node

Behaviour = py_trees.behaviour.Behaviour

MEMORY = Param(
    "memory",
    kind=Kind.BOOL,
    default=True,
    doc="Resume from the running child on the next tick (false: re-check earlier children).",
)
CHILDREN = Slot("children", SlotKind.NODES, "The child nodes, ticked in order.")


@register_node("sequence")
class Sequence(py_trees.composites.Sequence, DeclaredNode):
    """Tick children in order; fail on the first failure."""

    PARAMS = (MEMORY,)
    SLOTS = (CHILDREN,)

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any],
              children: abc.Sequence[Behaviour]) -> Sequence:
        return cls(name=name, memory=params["memory"], children=list(children))


@register_node("fallback", aliases=("selector",))
class Fallback(py_trees.composites.Selector, DeclaredNode):
    """Tick children in order until one succeeds; fail if all fail."""

    PARAMS = (MEMORY,)
    SLOTS = (CHILDREN,)

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any],
              children: abc.Sequence[Behaviour]) -> Fallback:
        return cls(name=name, memory=params["memory"], children=list(children))


@register_node("parallel")
class Parallel(py_trees.composites.Parallel, DeclaredNode):
    """Tick all children every tick; success on all (or one) of them."""

    PARAMS = (
        Param("policy", choices=("all", "one"), default="all",
              doc="Succeed when all children succeed, or when one does; any failure fails."),
    )
    SLOTS = (CHILDREN,)

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any],
              children: abc.Sequence[Behaviour]) -> Parallel:
        """Policy `all`: py_trees' SuccessOnAll (synchronised); `one`: SuccessOnOne."""
        policy: py_trees.common.ParallelPolicy.Base = (
            py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=True)
            if params["policy"] == "all" else py_trees.common.ParallelPolicy.SuccessOnOne())
        return cls(name=name, policy=policy, children=list(children))


NODES: tuple[type[DeclaredNode], ...] = (Sequence, Fallback, Parallel)
