"""Node types of the tree language: composites, decorators, and the leaves' registry."""

from __future__ import annotations

import importlib

from bt_cable.nodes import composites, decorators  # importing them registers them
from bt_cable.registry import REGISTRY, Registry


def default_registry() -> Registry:
    """The global REGISTRY with composites, decorators and (when present) bt_cable.leaves."""
    try:
        importlib.import_module("bt_cable.leaves")
    except ModuleNotFoundError as error:
        if error.name != "bt_cable.leaves":
            raise
    return REGISTRY


def control_registry() -> Registry:
    """A fresh Registry holding only the composites and decorators (for tests and tools)."""
    registry = Registry()
    for node_class in (*composites.NODES, *decorators.NODES):
        registry.register(node_class)
    return registry
