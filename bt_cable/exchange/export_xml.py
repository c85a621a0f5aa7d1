"""Writing a loaded tree as BehaviorTree.CPP 4 XML, with a TreeNodesModel from the catalogue.

A tree file's export (`export_xml`) keeps the file as written: each included file is one
`<BehaviorTree>`, reached by a `<SubTree>` whose attributes are the include's params (BT.CPP's
port remapping: `{name}` a parameter of the including tree, a literal otherwise); a file's
`params:` block is its subtree model in the TreeNodesModel (`<SubTree ID><input_port
name default/>`, BT.CPP 4.4's defaults for ports a SubTree does not remap), and a
`${name}` reference is the blackboard entry `{name}`. Other values are written in SI (a
bare number is SI for bt-cable too, so the import reads it back exactly); parameters left
at their declared default are not written, the model says the default. Groot2's view of
a running tree (`tree_document` with `uid_of`) is the resolved tree, includes inlined.
"""

from __future__ import annotations

import json
import logging
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping
from pathlib import Path, PurePath
from typing import Any

from bt_cable.errors import Location
from bt_cable.exchange import btcpp
from bt_cable.language.dataflow import read_data_ref
from bt_cable.language.describe_params import details
from bt_cable.language.header import FileHeader, read_header
from bt_cable.language.references import reference_name
from bt_cable.language.spec import NodeSpec, TreeSpec
from bt_cable.params import DataRef, Kind, Param
from bt_cable.registry import Category, NodeType, Registry
from bt_cable.yaml_source import YMapping, YNode, YScalar, YSequence, plain

log = logging.getLogger(__name__)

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
        self.files: dict[str, str] = {}  # tree ID -> the file it was read from
        self._text: dict[str, str] = {}

    def add(self, file: str, root: ET.Element, by_file: bool = False) -> str:
        """The block's ID; `by_file`: one block per file (its text as written, whatever
        the include's params), else one per distinct resolved text."""
        stem = PurePath(file).stem or "subtree"
        text = file if by_file else ET.tostring(root, encoding="unicode")
        n = 1
        while True:
            tree_id = stem if n == 1 else f"{stem}_{n}"
            if tree_id not in self.blocks:
                self.blocks[tree_id], self._text[tree_id] = root, text
                self.files[tree_id] = file
                return tree_id
            if self._text[tree_id] == text:
                return tree_id
            n += 1


class Sources:
    """The tree files as written, to keep their `params:` and `${references}`.

    Each file is read again (it was just loaded, so it parses); a node's body is found
    by where its type key is written (`NodeSpec.location`).
    """

    def __init__(self) -> None:
        self.headers: dict[str, FileHeader | None] = {}
        self._bodies: dict[Location, YNode | None] = {}

    def header(self, display: str) -> FileHeader | None:
        if display not in self.headers:
            header = read_header(Path(display).resolve(), display, [])
            self.headers[display] = header
            if header is not None and header.root is not None:
                self._index(header.root)
        return self.headers[display]

    def body(self, node: NodeSpec) -> YMapping | None:
        """The node's mapping as written (None for a bare `- Close`)."""
        self.header(node.location.file)
        body = self._bodies.get(node.location)
        return body if isinstance(body, YMapping) else None

    def _index(self, node: YNode) -> None:
        if isinstance(node, YScalar):
            self._bodies.setdefault(node.loc, None)
        elif isinstance(node, YSequence):
            for item in node.items:
                self._index(item)
        else:
            for key, value in node.items:
                self._bodies[key.loc] = value
                self._index(value)


def _written_children(body: YMapping | None) -> list[YNode | None]:
    """A control's child entries as written, in slot order (guard: condition, child)."""
    if body is None:
        return []
    children = body.get("children")
    if isinstance(children, YSequence):
        return list(children.items)
    return [body.get(slot) for slot in ("condition", "child") if body.get(slot) is not None]


def _include_site(entry: YNode | None) -> YMapping | None:
    """The `include:` mapping of a child entry, or None."""
    if isinstance(entry, YMapping) and len(entry.items) == 1:
        key, value = entry.items[0]
        if key.value == "include" and isinstance(value, YMapping):
            return value
    return None


def scalar_text(value: Any) -> str:
    """A tree parameter's value as written (a YAML scalar) as XML text."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def _site_ports(site: YMapping) -> dict[str, str]:
    """An include's params as a SubTree's port remapping (and its display name)."""
    ports: dict[str, str] = {}
    name = site.get("name")
    if isinstance(name, YScalar) and isinstance(name.value, str):
        ports["name"] = name.value.strip()
    params = site.get("params")
    for key, value in params.items if isinstance(params, YMapping) else ():
        ref = read_data_ref(value, "")
        if isinstance(ref, DataRef):
            ports[str(key.value)] = f"{{{ref.text}}}"
        elif isinstance(value, YScalar):
            referenced = reference_name(value.value)
            ports[str(key.value)] = (f"{{{referenced}}}" if referenced is not None
                                     else scalar_text(value.value))
    return ports


def _references(body: YMapping | None) -> dict[str, str]:
    """Parameter -> the tree parameter it references (`"${aim}"`), as written."""
    refs: dict[str, str] = {}
    for key, value in body.items if body is not None else ():
        if isinstance(value, YScalar):
            name = reference_name(value.value)
            if name is not None:
                refs[str(key.value)] = name
    return refs


def node_element(node: NodeSpec, registry: Registry, uid_of: UidOf | None = None,
                 subtrees: Subtrees | None = None,
                 sources: Sources | None = None) -> ET.Element:
    """The XML element of `node` and its subtree (BT.CPP 4 style: the tag is the type).

    Args:
        node: The node.
        registry: The catalogue the tree was loaded with.
        uid_of: Numbers each node (`_uid`) and names every node, as BT.CPP's Groot2
            publisher writes its tree; None for a tree file.
        subtrees: Where to put included files as `<SubTree>`s; None inlines them.
        sources: The files as written: references and include params are kept (with
            `subtrees`); None writes the resolved values.
    """
    node_type = registry.get(node.node_type)
    attrs: dict[str, str] = {}
    body = sources.body(node) if sources is not None else None
    refs = _references(body)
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
        # A tree parameter is a blackboard entry of the (sub)tree: `{aim}`.
        attrs.update({name: f"{{{ref}}}" for name, ref in refs.items()
                      if name in {p.name for p in node_type.params}})
    else:
        tag, ports = _control(node, refs, body)
        if node.name != tag or uid_of is not None:
            attrs["name"] = node.name
        attrs.update(ports)
        if node.node_id is not None:
            attrs[btcpp.ID_ATTR] = node.node_id
    if uid_of is not None:
        attrs["_uid"] = str(uid_of(node))
    element = ET.Element(tag, attrs)
    written = _written_children(body) if sources is not None else []
    for n, child in enumerate(node.children):
        built = node_element(child, registry, uid_of, subtrees, sources)
        if subtrees is not None and child.location.file != node.location.file:
            site = _include_site(written[n]) if n < len(written) else None
            ports = _site_ports(site) if site is not None else {}
            if sources is not None:
                _own_name(built, child, sources)
                tree_id = subtrees.add(child.location.file, built, by_file=True)
            else:
                tree_id = subtrees.add(child.location.file, built)
            built = ET.Element(btcpp.SUBTREE, {"ID": tree_id, **ports})
        element.append(built)
    return element


def _own_name(element: ET.Element, root: NodeSpec, sources: Sources) -> None:
    """An included file's root under the name its file gives it (an include's `name`
    goes on the `<SubTree>`)."""
    header = sources.header(root.location.file)
    written = header.root if header is not None else None
    body = written.items[0][1] if isinstance(written, YMapping) and written.items else None
    name = body.get("name") if isinstance(body, YMapping) else None
    if isinstance(name, YScalar) and isinstance(name.value, str):
        element.set("name", name.value.strip())
    elif "name" in element.attrib and root.category is not Category.LEAF:
        del element.attrib["name"]


def _changed_params(node: NodeSpec, node_type: NodeType) -> dict[str, str]:
    out: dict[str, str] = {}
    for param in node_type.params:
        value = node.params.get(param.name)
        if value is None or (not param.required and value == param.default
                             and type(value) is type(param.default)):
            continue
        out[param.name] = port_text(value)
    return out


def _control(node: NodeSpec, refs: Mapping[str, str] | None = None,
             body: YMapping | None = None) -> tuple[str, dict[str, str]]:
    """BT.CPP's built-in for a bt-cable composite or decorator, and its ports.

    `refs` (parameter -> tree parameter) keeps `${references}`: retry's attempts and
    repeat's count as the entry (`num_attempts="{attempts}"`), timeout's duration as
    `_duration="{budget}"` beside the resolved `msec`; `body` (as written) keeps `vary`.
    """
    tag, ports = _control_ports(node)
    refs = dict(refs or {})
    kept = {"retry": ("attempts", "num_attempts"), "repeat": ("count", "num_cycles"),
            "timeout": ("duration", btcpp.DURATION_ATTR)}.get(node.node_type)
    if kept is not None and kept[0] in refs:
        ports[kept[1]] = f"{{{refs.pop(kept[0])}}}"
    for name, ref in refs.items():
        log.warning("%s: %s: ${%s} is written as its value, %r (BT.CPP has no port for it)",
                    node.location, name, ref, node.params.get(name))
    vary = body.get("vary") if body is not None else None
    if node.node_type == "retry" and vary is not None and btcpp.VARY_ATTR in ports:
        ports[btcpp.VARY_ATTR] = json.dumps(plain(vary), separators=(",", ":"))
    return tag, ports


def _control_ports(node: NodeSpec) -> tuple[str, dict[str, str]]:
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
                  with_model: bool = True, source: bool = False) -> ET.Element:
    """`<root BTCPP_format="4">` holding the tree (and the model unless `with_model` is
    false). Without `uid_of`, includes become `<SubTree>`s; with it (Groot2's view of a
    running tree) they are inlined and `uid_of` numbers the nodes (`_uid`). `source`
    (no `uid_of`): keep the files' `params:`, `${references}` and include params."""
    root = ET.Element("root", {"BTCPP_format": btcpp.FORMAT, "main_tree_to_execute": spec.name})
    attrs = {"ID": spec.name}
    if spec.doc:
        attrs[btcpp.DOC_ATTR] = spec.doc
    if spec.autonomy:
        attrs[btcpp.AUTONOMY_ATTR] = spec.autonomy
    tree = ET.SubElement(root, "BehaviorTree", attrs)
    subtrees = Subtrees() if uid_of is None else None
    sources = Sources() if source and uid_of is None else None
    tree.append(node_element(spec.root, spec.registry, uid_of, subtrees, sources))
    for tree_id, block in (subtrees.blocks.items() if subtrees is not None else ()):
        ET.SubElement(root, "BehaviorTree", {"ID": tree_id}).append(block)
    if with_model:
        model = tree_nodes_model(spec.registry)
        if sources is not None and subtrees is not None:
            params = {spec.name: dict(spec.params)}
            for tree_id, file in subtrees.files.items():
                header = sources.header(file)
                params[tree_id] = ({name: value.value for name, value in header.params.items()}
                                   if header is not None else {})
            for position, (tree_id, declared) in enumerate(
                    (t, p) for t, p in params.items() if p):
                model.insert(position, subtree_model(tree_id, declared))
        root.append(model)
    return root


def subtree_model(tree_id: str, params: Mapping[str, Any]) -> ET.Element:
    """`<SubTree ID>` of the TreeNodesModel: a tree file's `params:` as its ports with
    their defaults (as written: "9 cm")."""
    entry = ET.Element(btcpp.SUBTREE, {"ID": tree_id})
    for name, value in params.items():
        ET.SubElement(entry, "input_port", {"name": name, "default": scalar_text(value)})
    return entry


def to_text(root: ET.Element) -> str:
    """An element as an indented XML document."""
    ET.indent(root, space="  ")
    return '<?xml version="1.0" encoding="UTF-8"?>\n' + ET.tostring(root, encoding="unicode") + "\n"


def export_xml(spec: TreeSpec) -> str:
    """The tree file as a BT.CPP 4 XML document, with its TreeNodesModel: its params,
    references and includes as written (see the module's doc)."""
    return to_text(tree_document(spec, source=True))

