"""Reading BehaviorTree.CPP 4 XML as a bt-cable tree: node by node, every problem located.

What converts: BT.CPP's Sequence / ReactiveSequence, Fallback / ReactiveFallback, Parallel,
RetryUntilSuccessful, Timeout, Repeat, Inverter, ForceSuccess and ForceFailure; SubTree
(an include of the file `<ID>.yaml`, its port remapping the include's params); and every
bt-cable leaf, its ports read as the leaf's parameters (a bare number is SI; "9.5 cm"
works too). A tree's ports in the TreeNodesModel (`<SubTree ID><input_port name
default/>`) are its `params:`, and a port set to such an entry (`{aim}`) is the
reference `${aim}`; otherwise a leaf's port set to the blackboard entry `{id.output}`
reads that leaf's output (`{from: id.output}`), and a leaf's output port remapped to
`{<its id>.<output>}` is how BT.CPP writes it. What does not (other blackboard
references, scripts, nodes bt-cable lacks) is an error at the element's line and column.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from bt_cable.errors import Diagnostic, Location, ParameterError, TreeFileError
from bt_cable.exchange import btcpp
from bt_cable.exchange.xml_source import XmlElement, read_xml
from bt_cable.language.loader import override_value
from bt_cable.language.references import did_you_mean
from bt_cable.nodes import default_registry
from bt_cable.params import Kind, Param
from bt_cable.registry import Category, Registry

# Attributes BT.CPP writes for its own bookkeeping (Groot2's publisher adds them).
_IGNORED = {"_uid", "_fullpath", "_autoremap"}
# BT.CPP 4's pre- and post-condition scripts (src/basic_types.cpp).
_SCRIPTS = {"_skipIf", "_successIf", "_failureIf", "_while", "_onSuccess", "_onFailure",
            "_onHalted", "_post"}
_BUILTIN_CONTROLS = (
    {*btcpp.SEQUENCE.values(), *btcpp.FALLBACK.values(), btcpp.PARALLEL, btcpp.RETRY,
     btcpp.TIMEOUT, btcpp.REPEAT, btcpp.SUBTREE, *btcpp.SIMPLE_DECORATORS.values()}
)
_SAFE_ID = re.compile(r"^[A-Za-z0-9_][A-Za-z0-9_.-]*$")
_DECORATOR_OF = {v: k for k, v in btcpp.SIMPLE_DECORATORS.items()}


@dataclass
class _Context:
    registry: Registry
    trees: dict[str, XmlElement]
    diagnostics: list[Diagnostic] = field(default_factory=list)
    inlining: tuple[str, ...] = ()
    converted: dict[str, dict[str, Any]] = field(default_factory=dict)
    models: dict[str, dict[str, str]] = field(default_factory=dict)  # tree ID -> params
    params: frozenset[str] = frozenset()  # of the tree being converted

    def tree_param(self, text: str) -> str | None:
        """The tree parameter a port's `{name}` names, or None."""
        if len(text) >= 3 and text.startswith("{") and text.endswith("}") \
                and text[1:-1] in self.params:
            return text[1:-1]
        return None

    def error(self, where: Location, message: str) -> None:
        self.diagnostics.append(Diagnostic(where, message))


def import_xml(path: str | Path, registry: Registry | None = None) -> dict[str, dict[str, Any]]:
    """A BT.CPP XML file as bt-cable tree documents (the mappings tree YAML files hold).

    Returns:
        Tree ID -> document, the main tree first. Each `<SubTree ID="X">` became
        `include: {file: X.yaml}`, so the documents are meant for files `<ID>.yaml` in one
        folder (the main one may be named otherwise).

    Raises:
        TreeFileError: With every problem found, each at its line and column.
    """
    if registry is None:
        registry = default_registry()
    display = str(path)
    root, diagnostics = read_xml(Path(path), display)
    if root is None:
        raise TreeFileError(diagnostics or [Diagnostic(Location(display, 1, 1),
                                                       "the file holds no XML element")])
    ctx = _Context(registry, {})
    main_id = _main(root, ctx)
    if main_id is not None:
        _convert(main_id, ctx)
    if ctx.diagnostics or main_id is None:
        raise TreeFileError(sorted(dict.fromkeys(ctx.diagnostics),
                                   key=lambda d: (d.location.line, d.location.column)))
    return {main_id: ctx.converted[main_id],
            **{k: v for k, v in ctx.converted.items() if k != main_id}}


def to_yaml(document: dict[str, Any], source: str) -> str:
    """The tree document as YAML text, headed by a comment naming its source."""
    body = yaml.safe_dump(document, sort_keys=False, allow_unicode=True, width=100)
    return f"# converted by bt-run --import-xml from {source}\n{body}"


def _main(root: XmlElement, ctx: _Context) -> str | None:
    """Collect the BehaviorTrees; the ID of the one to convert."""
    if root.tag != "root":
        ctx.error(root.location, f"expected a <root> element (BT.CPP 4 XML), found <{root.tag}>")
        return None
    version = root.attrs.get("BTCPP_format")
    if version is not None and version != btcpp.FORMAT:
        ctx.error(root.location, f"BTCPP_format=\"{version}\": this converter reads "
                                 f"BTCPP_format=\"{btcpp.FORMAT}\" (BehaviorTree.CPP 4)")
    for element in root.children:
        if element.tag == "BehaviorTree":
            tree_id = element.attrs.get("ID", "")
            if not tree_id:
                ctx.error(element.location, "<BehaviorTree> without an ID")
            elif tree_id in ctx.trees:
                ctx.error(element.location, f"a second <BehaviorTree ID=\"{tree_id}\">")
            else:
                ctx.trees[tree_id] = element
        elif element.tag == "include":
            ctx.error(element.location, "<include> of other XML files is not supported: "
                                        "put every BehaviorTree in one file")
        elif element.tag == "TreeNodesModel":
            _read_models(element, ctx)
        else:
            ctx.error(element.location, f"unexpected <{element.tag}> under <root>")
    if not ctx.trees:
        if not ctx.diagnostics:
            ctx.error(root.location, "no <BehaviorTree> in the file")
        return None
    main_id = root.attrs.get("main_tree_to_execute")
    if main_id is None and len(ctx.trees) > 1:
        ctx.error(root.location, "several BehaviorTrees and no main_tree_to_execute: "
                                 f"say which of {', '.join(ctx.trees)} to convert")
        return None
    main_id = main_id or next(iter(ctx.trees))
    if main_id not in ctx.trees:
        ctx.error(root.location, f"main_tree_to_execute=\"{main_id}\": no BehaviorTree has "
                                 f"that ID{did_you_mean(main_id, ctx.trees)}")
        return None
    return main_id


def _read_models(model: XmlElement, ctx: _Context) -> None:
    """Each `<SubTree ID>` of the TreeNodesModel: that tree's params and their defaults."""
    for entry in model.children:
        if entry.tag != btcpp.SUBTREE:
            continue
        ports = ctx.models.setdefault(entry.attrs.get("ID", ""), {})
        for port in entry.children:
            if port.tag == "input_port" and port.attrs.get("name"):
                if "default" not in port.attrs:
                    ctx.error(port.location, f"<SubTree ID=\"{entry.attrs.get('ID', '')}\"> "
                              f"port '{port.attrs['name']}' has no default: a bt-cable tree "
                              "parameter has a value")
                    continue
                ports[port.attrs["name"]] = port.attrs["default"]


def _convert(tree_id: str, ctx: _Context) -> None:
    """Convert BehaviorTree `tree_id` (and the subtrees it names) into ctx.converted."""
    tree = ctx.trees[tree_id]
    if not _SAFE_ID.match(tree_id):
        ctx.error(tree.location, f"BehaviorTree ID \"{tree_id}\" cannot name a tree file "
                                 "(letters, digits, '_', '-' and '.' only)")
    ctx.inlining = (*ctx.inlining, tree_id)
    outer, ctx.params = ctx.params, frozenset(ctx.models.get(tree_id, {}))
    try:
        node = _tree_root(tree, ctx)
    finally:
        ctx.inlining = ctx.inlining[:-1]
        ctx.params = outer
    document: dict[str, Any] = {"bt_cable": 1, "name": tree_id}
    if tree.attrs.get(btcpp.DOC_ATTR):
        document["doc"] = tree.attrs[btcpp.DOC_ATTR]
    if tree.attrs.get(btcpp.AUTONOMY_ATTR):
        document["autonomy"] = tree.attrs[btcpp.AUTONOMY_ATTR]
    if ctx.models.get(tree_id):
        document["params"] = {name: override_value(text)
                              for name, text in ctx.models[tree_id].items()}
    document["root"] = node
    ctx.converted[tree_id] = document


def _tree_root(tree: XmlElement, ctx: _Context) -> dict[str, Any] | str | None:
    if len(tree.children) != 1:
        ctx.error(tree.location, f"<BehaviorTree ID=\"{tree.attrs.get('ID', '')}\"> must hold "
                                 f"exactly one root node, it holds {len(tree.children)}")
        return None
    return _node(tree.children[0], ctx)


def _node(element: XmlElement, ctx: _Context) -> dict[str, Any] | str | None:
    tag, attrs = element.tag, dict(element.attrs)
    if tag in btcpp.WRAPPERS:  # BT.CPP 3 style: <Action ID="Insert"/>
        tag = attrs.pop("ID", "")
        if not tag:
            ctx.error(element.location, f"<{element.tag}> without an ID")
            return None
    ok = True
    for name, value in list(attrs.items()):
        if name in _IGNORED:
            del attrs[name]
        elif name in _SCRIPTS:
            ctx.error(element.location, f"<{tag}> {name}=\"{value}\": BT.CPP scripts have no "
                                        "bt-cable equivalent")
            ok = False
        elif len(value) >= 3 and value.startswith("{") and value.endswith("}") \
                and name != btcpp.VARY_ATTR and not _is_leaf(tag, ctx) \
                and ctx.tree_param(value) is None \
                and not (tag == btcpp.SUBTREE and _ENTRY.fullmatch(value)):
            ctx.error(element.location, f"<{tag}> {name}=\"{value}\": blackboard references "
                                        "have no bt-cable equivalent (write the value)")
            ok = False
    if not ok:
        return None
    if tag == btcpp.SUBTREE:
        return _subtree(element, attrs, ctx)
    if tag in btcpp.NO_EQUIVALENT:
        hint = btcpp.NO_EQUIVALENT[tag]
        ctx.error(element.location, f"<{tag}> (a BT.CPP built-in) has no bt-cable equivalent"
                                    + (f": {hint}" if hint else ""))
        return None
    children = [_node(child, ctx) for child in element.children]
    if any(child is None for child in children):
        return None
    if tag in _BUILTIN_CONTROLS:
        return _control(tag, element, attrs, children, ctx)  # type: ignore[arg-type]
    if tag in ctx.registry and ctx.registry.get(tag).category is Category.LEAF:
        if children:
            ctx.error(element.location, f"leaf <{tag}> cannot have child nodes")
            return None
        return _leaf(tag, element, attrs, ctx)
    known = [t.name for t in ctx.registry if t.category is Category.LEAF]
    ctx.error(element.location, f"unknown node type <{tag}>"
              + did_you_mean(tag, [*known, *_BUILTIN_CONTROLS, *btcpp.NO_EQUIVALENT]))
    return None


def _subtree(element: XmlElement, attrs: dict[str, str], ctx: _Context) -> dict[str, Any] | None:
    tree_id = attrs.pop("ID", "")
    name = attrs.pop("name", None)
    declared = ctx.models.get(tree_id, {})
    undeclared = [port for port in attrs if port not in declared]
    if undeclared:
        ctx.error(element.location, f"<SubTree ID=\"{tree_id}\"> remaps ports "
                                    f"({', '.join(undeclared)}) that its TreeNodesModel does not "
                                    "declare: a bt-cable include sets only the tree's params")
        return None
    params: dict[str, Any] = {}
    for port, text in attrs.items():
        param, entry = ctx.tree_param(text), _ENTRY.fullmatch(text)
        if param is not None:
            params[port] = f"${{{param}}}"
        elif entry is not None:
            params[port] = {"from": f"{entry.group(1)}.{entry.group(2)}"}
        else:
            params[port] = override_value(text)
    tree = ctx.trees.get(tree_id)
    if tree is None:
        ctx.error(element.location, f"<SubTree ID=\"{tree_id}\">: no BehaviorTree has that "
                                    f"ID{did_you_mean(tree_id, ctx.trees)}")
        return None
    if tree_id in ctx.inlining:
        ctx.error(element.location, f"<SubTree ID=\"{tree_id}\"> includes itself: "
                                    + " -> ".join([*ctx.inlining, tree_id]))
        return None
    if tree_id not in ctx.converted:
        _convert(tree_id, ctx)
    include: dict[str, Any] = {"file": f"{tree_id}.yaml"}
    if params:
        include["params"] = params
    if name is not None and name != btcpp.SUBTREE:
        include["name"] = name
    return {"include": include}


def _header(attrs: dict[str, str], tag: str) -> dict[str, Any]:
    body: dict[str, Any] = {}
    name = attrs.pop("name", None)
    if name is not None and name != tag:
        body["name"] = name
    node_id = attrs.pop(btcpp.ID_ATTR, None)
    if node_id is not None:
        body["id"] = node_id
    return body


def _control(tag: str, element: XmlElement, attrs: dict[str, str],
             children: list[dict[str, Any]], ctx: _Context) -> dict[str, Any] | None:
    body = _header(attrs, tag)
    where = element.location
    marker = attrs.pop(btcpp.KIND_ATTR, None)
    decorator = tag in (btcpp.RETRY, btcpp.TIMEOUT, btcpp.REPEAT, *_DECORATOR_OF)
    if decorator and len(children) != 1:
        ctx.error(where, f"<{tag}> needs exactly one child node, it has {len(children)}")
        return None
    if not decorator and not children:
        ctx.error(where, f"<{tag}> needs at least one child node")
        return None
    kind: str
    if tag in btcpp.SEQUENCE.values() or tag in btcpp.FALLBACK.values():
        kind = "sequence" if tag in btcpp.SEQUENCE.values() else "fallback"
        if marker == "guard" and tag == btcpp.SEQUENCE[False]:
            if len(children) != 2:
                ctx.error(where, f"<{tag} {btcpp.KIND_ATTR}=\"guard\"> needs two children "
                                 f"(condition, child), it has {len(children)}")
                return None
            body.update(condition=children[0], child=children[1])
            kind, children = "guard", []
        elif tag.startswith("Reactive"):
            body["memory"] = False
    elif tag == btcpp.PARALLEL:
        kind = "parallel"
        success = _int_port(attrs, "success_count", -1, where, tag, ctx)
        failure = _int_port(attrs, "failure_count", 1, where, tag, ctx)
        if success is None or failure is None:
            return None
        if failure != 1:
            ctx.error(where, f"<Parallel failure_count=\"{failure}\">: bt-cable's parallel "
                             "fails on the first failure (failure_count=\"1\")")
            return None
        if success == 1 and len(children) > 1:
            body["policy"] = "one"
        elif success not in (-1, len(children), 1):
            ctx.error(where, f"<Parallel success_count=\"{success}\">: bt-cable's parallel "
                             "succeeds on all children (-1) or on one (1)")
            return None
    elif tag == btcpp.RETRY:
        kind = "retry"
        attempts = _count_port(attrs, "num_attempts", where, tag, ctx,
                               "bt-cable retries a bounded number of times (1 or more)")
        if attempts is None:
            return None
        body["attempts"] = attempts
        vary = attrs.pop(btcpp.VARY_ATTR, None)
        if vary is not None:
            try:
                body["vary"] = json.loads(vary)
            except json.JSONDecodeError as exc:
                ctx.error(where, f"<{tag}> {btcpp.VARY_ATTR}: not JSON ({exc.msg})")
                return None
    elif tag == btcpp.TIMEOUT:
        kind = "timeout"
        msec = _int_port(attrs, "msec", None, where, tag, ctx)
        exact = attrs.pop(btcpp.DURATION_ATTR, None)
        if msec is None:
            return None
        param = ctx.tree_param(exact or "")
        if param is not None:  # `_duration="{budget}"`: the tree parameter
            body["duration"] = f"${{{param}}}"
        else:
            try:
                body["duration"] = float(exact) if exact is not None else msec / 1000.0
            except ValueError:
                ctx.error(where, f"<{tag}> {btcpp.DURATION_ATTR}=\"{exact}\": not a number")
                return None
    elif tag == btcpp.REPEAT:
        kind = "repeat"
        count = _count_port(attrs, "num_cycles", where, tag, ctx,
                            "bt-cable repeats a bounded number of times (1 or more)")
        if count is None:
            return None
        body["count"] = count
    else:
        kind = _DECORATOR_OF[tag]
    if not _no_other_ports(attrs, where, tag, ctx):
        return None
    if kind in ("sequence", "fallback", "parallel"):
        body["children"] = children
    elif children:
        body["child"] = children[0]
    return {kind: body}


def _int_port(attrs: dict[str, str], name: str, default: int | None, where: Location,
              tag: str, ctx: _Context) -> int | None:
    text = attrs.pop(name, None)
    if text is None:
        if default is None:
            ctx.error(where, f"<{tag}> needs the port {name}")
        return default
    if ctx.tree_param(text) is not None:
        ctx.error(where, f"<{tag} {name}=\"{text}\">: bt-cable takes a number here")
        return None
    try:
        return int(text)
    except ValueError:
        ctx.error(where, f"<{tag} {name}=\"{text}\">: expected an integer")
        return None


def _count_port(attrs: dict[str, str], name: str, where: Location, tag: str,
                ctx: _Context, bounded: str) -> int | str | None:
    """A required count port (1 or more), or the tree parameter `{name}` it reads."""
    param = ctx.tree_param(attrs.get(name, ""))
    if param is not None:
        del attrs[name]
        return f"${{{param}}}"
    count = _int_port(attrs, name, None, where, tag, ctx)
    if count is not None and count < 1:
        ctx.error(where, f"<{tag} {name}=\"{count}\">: {bounded}")
        return None
    return count


def _no_other_ports(attrs: dict[str, str], where: Location, tag: str, ctx: _Context) -> bool:
    ports = [name for name in attrs if not name.startswith("_")]
    for name in ports:
        ctx.error(where, f"<{tag}> has no port '{name}' that bt-cable can convert")
    return not ports


_ENTRY = re.compile(r"\{([A-Za-z_][\w-]*)\.([A-Za-z_]\w*)\}")
"""A blackboard entry naming a leaf's output: `{clutter.across}`."""


def _is_leaf(tag: str, ctx: _Context) -> bool:
    return tag in ctx.registry and ctx.registry.get(tag).category is Category.LEAF


def _leaf(tag: str, element: XmlElement, attrs: dict[str, str],
          ctx: _Context) -> dict[str, Any] | str | None:
    node_type = ctx.registry.get(tag)
    body = _header(attrs, tag)
    declared = {p.name: p for p in node_type.params}
    outputs = {o.name for o in node_type.outputs}
    ok = True
    for name, text in attrs.items():
        if name.startswith("_"):
            continue  # not a port for BT.CPP either (src/xml_parsing.cpp)
        if name in outputs:
            if text != f"{{{body.get('id')}.{name}}}":
                ctx.error(element.location, f"<{tag}> output '{name}'=\"{text}\": bt-cable "
                          f"writes it to {{<the leaf's _id>.{name}}} only"
                          + ("" if "id" in body else " (this leaf has no _id)"))
                ok = False
            continue
        tree_ref = ctx.tree_param(text) if name in declared else None
        if tree_ref is not None:  # the tree parameter: `${aim}`
            body[name] = f"${{{tree_ref}}}"
            continue
        entry = _ENTRY.fullmatch(text) if name in declared else None
        if entry is not None:
            body[name] = {"from": f"{entry.group(1)}.{entry.group(2)}"}
            continue
        if text.startswith("{") and text.endswith("}") and len(text) >= 3:
            ctx.error(element.location, f"<{tag}> {name}=\"{text}\": blackboard references "
                                        "other than {<leaf id>.<output>} have no bt-cable "
                                        "equivalent (write the value)")
            ok = False
            continue
        param = declared.get(name)
        if param is None:
            ctx.error(element.location, f"<{tag}> has no parameter '{name}'"
                      + did_you_mean(name, declared)
                      + (f" (parameters: {', '.join(declared)})" if declared
                         else " (it takes none)"))
            ok = False
            continue
        value = _value(text, param)
        try:
            param.parse(value)
        except ParameterError as exc:
            ctx.error(element.location, f"parameter '{name}' of {tag}: {exc}")
            ok = False
            continue
        body[name] = value
    if not ok:
        return None
    return {tag: body} if body else tag


def _value(text: str, param: Param) -> Any:
    """A port's text as the YAML value bt-cable's loader reads for `param`."""
    if param.kind is Kind.QUANTITY:
        try:
            return float(text)
        except ValueError:
            return text  # with a unit ("9.5 cm"), the loader's syntax
    if param.kind is Kind.INT:
        try:
            return int(text)
        except ValueError:
            return text
    if param.kind is Kind.BOOL:
        return {"true": True, "false": False}.get(text.lower(), text)
    return text


def write_trees(documents: dict[str, dict[str, Any]], out: Path, source: str) -> list[Path]:
    """Write the main document to `out` and each subtree beside it as `<ID>.yaml`.

    Returns:
        The files written, the main one first.
    """
    paths = []
    for n, (tree_id, document) in enumerate(documents.items()):
        path = out if n == 0 else out.parent / f"{tree_id}.yaml"
        path.write_text(to_yaml(document, source), encoding="utf-8")
        paths.append(path)
    return paths
