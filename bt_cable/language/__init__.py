"""The YAML tree language: loading, validation, building, schema."""

from bt_cable.language.builder import build_tree
from bt_cable.language.loader import check_tree, load_tree, parse_set_option
from bt_cable.language.spec import NodeSpec, TreeSpec
from bt_cable.node_meta import NodeMeta, meta_of

__all__ = [
    "NodeMeta",
    "NodeSpec",
    "TreeSpec",
    "build_tree",
    "check_tree",
    "load_tree",
    "meta_of",
    "parse_set_option",
]
