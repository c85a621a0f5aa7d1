"""Writing a loaded tree as BehaviorTree.CPP 4 XML, with a TreeNodesModel from the catalogue.

The export is of the resolved tree: includes expanded, `${references}` substituted, every
value in SI (a bare number is SI for bt-cable too, so the import reads it back exactly).
Parameters left at their declared default are not written; the model says the default.
"""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from collections.abc import Callable
from pathlib import PurePath
from typing import Any

from bt_cable.exchange import btcpp
from bt_cable.language.describe_params import details
from bt_cable.language.spec import NodeSpec, TreeSpec
from bt_cable.params import DataRef, Kind, Param
from bt_cable.registry import Category, NodeType, Registry

# Type names as BT.CPP writes them in a TreeNodesModel (demangled C++ types).
_PORT_TYPES = {
    Kind.QUANTITY: "double",
    Kind.INT: "int",
    Kind.BOOL: "bool",
    Kind.CHOICE: "std::string",
    Kind.STRING: "std::string",
}

UidOf = Callable[[NodeSpec], int]


def port_text(value: Any) -> str:
    """A parameter value [SI] as an XML attribute: exact floats, lowercase booleans, and a
    value taken from another leaf's output as BT.CPP's blackboard entry `{id.output}`."""
    if isinstance(value, DataRef):
        return f"{{{value.text}}}"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def leaf_model_tag(node_type: NodeType) -> str:
    """`Condition` for the checks (named as questions, `IsPortClear`), else `Action`."""
    name = node_type.name
    return "Condition" if name.startswith("Is") and name[2:3].isupper() else "Action"


def tree_nodes_model(registry: Registry) -> ET.Element:
    """`<TreeNodesModel>`: every leaf type with its ports (type, default, description).

    The composites and decorators export as BT.CPP's built-ins, which need no model.
    """
    model = ET.Element("TreeNodesModel")
    for node_type in registry:
        if node_type.category is not Category.LEAF:
            continue
        entry = ET.SubElement(model, leaf_model_tag(node_type), {"ID": node_type.name})
        for param in node_type.params:
            attrs = {"name": param.name, "type": _PORT_TYPES[param.kind]}
            if not param.required:
                attrs["default"] = port_text(param.default)
            port = ET.SubElement(entry, "input_port", attrs)
            port.text = _port_description(param)
        for output in node_type.outputs:
            port = ET.SubElement(entry, "output_port",
                                 {"name": output.name, "type": _PORT_TYPES[output.kind]})
            port.text = output.doc
        # The one-line doc, as BT.CPP writes a manifest's metadata.
        fields = ET.SubElement(entry, "MetadataFields")
        ET.SubElement(fields, "Metadata", {"description": node_type.doc})
    return model


def _port_description(param: Param) -> str:
    unit = f" [{param.unit}]" if param.unit and param.unit != "1" else ""
    if unit and unit.strip() in param.doc:
        unit = ""
    extra = [d for d in details(param) if not d.startswith(("default", "required"))]
    return f"{param.doc}{unit}" + (f" ({'; '.join(extra)})" if extra else "")


class Subtrees:
    """The included files met while exporting, each instance as a `<BehaviorTree>` block.

    An include becomes `<SubTree ID="p4_empty"/>` (BT.CPP's own subtree), so that leaf ids
    stay scoped per file as in bt-cable; two includes of one file with other parameters
    become two blocks (`p4_empty`, `p4_empty_2`), identical ones share a block.
    """

    def __init__(self) -> None:
        self.blocks: dict[str, ET.Element] = {}
        self._text: dict[str, str] = {}

    def add(self, file: str, root: ET.Element) -> str:
        stem = PurePath(file).stem or "subtree"
        text = ET.tostring(root, encoding="unicode")
        n = 1
        while True:
            tree_id = stem if n == 1 else f"{stem}_{n}"
            if tree_id not in self.blocks:
                self.blocks[tree_id], self._text[tree_id] = root, text
                return tree_id
            if self._text[tree_id] == text:
                return tree_id
            n += 1


def node_element(node: NodeSpec, registry: Registry, uid_of: UidOf | None = None,
                 subtrees: Subtrees | None = None) -> ET.Element:
    """The XML element of `node` and its subtree (BT.CPP 4 style: the tag is the type).

    Args:
        node: The node.
        registry: The catalogue the tree was loaded with.
        uid_of: Numbers each node (`_uid`) and names every node, as BT.CPP's Groot2
            publisher writes its tree; None for a tree file.
        subtrees: Where to put included files as `<SubTree>`s; None inlines them.
    """
    node_type = registry.get(node.node_type)
    attrs: dict[str, str] = {}
    if node.category is Category.LEAF:
        tag = node.node_type
        if node.name != node.node_type or uid_of is not None:  # Groot2's XML: always named
            attrs["name"] = node.name
        if node.node_id is not None:
            attrs[btcpp.ID_ATTR] = node.node_id
            # BT.CPP writes an output only where it is remapped to a blackboard entry:
            # `{id.output}`, the entry a reader's `{from: id.output}` names.
            attrs.update({o.name: f"{{{node.node_id}.{o.name}}}" for o in node_type.outputs})
        attrs.update(_changed_params(node, node_type))
    else:
        tag, ports = _control(node)
        if node.name != tag or uid_of is not None:
            attrs["name"] = node.name
        attrs.update(ports)
        if node.node_id is not None:
            attrs[btcpp.ID_ATTR] = node.node_id
    if uid_of is not None:
        attrs["_uid"] = str(uid_of(node))
    element = ET.Element(tag, attrs)
    for child in node.children:
        built = node_element(child, registry, uid_of, subtrees)
        if subtrees is not None and child.location.file != node.location.file:
            tree_id = subtrees.add(child.location.file, built)
            built = ET.Element(btcpp.SUBTREE, {"ID": tree_id})
        element.append(built)
    return element


def _changed_params(node: NodeSpec, node_type: NodeType) -> dict[str, str]:
    out: dict[str, str] = {}
    for param in node_type.params:
        value = node.params.get(param.name)
        if value is None or (not param.required and value == param.default
                             and type(value) is type(param.default)):
            continue
        out[param.name] = port_text(value)
    return out


def _control(node: NodeSpec) -> tuple[str, dict[str, str]]:
    """BT.CPP's built-in for a bt-cable composite or decorator, and its ports."""
    kind, params = node.node_type, node.params
    if kind == "sequence":
        return btcpp.SEQUENCE[bool(params.get("memory", True))], {}
    if kind == "fallback":
        return btcpp.FALLBACK[bool(params.get("memory", True))], {}
    if kind == "parallel":
        success = "1" if params.get("policy") == "one" else "-1"
        return btcpp.PARALLEL, {"success_count": success, "failure_count": "1"}
    if kind == "retry":
        ports = {"num_attempts": str(params["attempts"])}
        if params.get("vary"):
            ports[btcpp.VARY_ATTR] = json.dumps(params["vary"], separators=(",", ":"))
        return btcpp.RETRY, ports
    if kind == "timeout":
        duration = float(params["duration"])
        msec = round(duration * 1000.0)
        ports = {"msec": str(msec)}
        if msec / 1000.0 != duration:
            ports[btcpp.DURATION_ATTR] = repr(duration)
        return btcpp.TIMEOUT, ports
    if kind == "repeat":
        return btcpp.REPEAT, {"num_cycles": str(params["count"])}
    if kind == "guard":  # condition, then child, re-checked every tick
        return btcpp.SEQUENCE[False], {btcpp.KIND_ATTR: "guard"}
    if kind in btcpp.SIMPLE_DECORATORS:
        return btcpp.SIMPLE_DECORATORS[kind], {}
    raise ValueError(f"no BT.CPP export for node type {kind!r}")  # pragma: no cover


def tree_document(spec: TreeSpec, uid_of: UidOf | None = None,
                  with_model: bool = True) -> ET.Element:
    """`<root BTCPP_format="4">` holding the tree (and the model unless `with_model` is
    false). Without `uid_of`, includes become `<SubTree>`s; with it (Groot2's view of a
    running tree) they are inlined and `uid_of` numbers the nodes (`_uid`)."""
    root = ET.Element("root", {"BTCPP_format": btcpp.FORMAT, "main_tree_to_execute": spec.name})
    attrs = {"ID": spec.name}
    if spec.doc:
        attrs[btcpp.DOC_ATTR] = spec.doc
    if spec.autonomy:
        attrs[btcpp.AUTONOMY_ATTR] = spec.autonomy
    tree = ET.SubElement(root, "BehaviorTree", attrs)
    subtrees = Subtrees() if uid_of is None else None
    tree.append(node_element(spec.root, spec.registry, uid_of, subtrees))
    for tree_id, block in (subtrees.blocks.items() if subtrees is not None else ()):
        ET.SubElement(root, "BehaviorTree", {"ID": tree_id}).append(block)
    if with_model:
        root.append(tree_nodes_model(spec.registry))
    return root


def to_text(root: ET.Element) -> str:
    """An element as an indented XML document."""
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def export_xml(spec: TreeSpec) -> str:
    """The tree as a BT.CPP 4 XML document, with its TreeNodesModel."""
    return to_text(tree_document(spec))

