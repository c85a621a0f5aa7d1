"""Node-level validation: types, bodies, parameters, children, ids and `vary`."""

from __future__ import annotations

import re
from typing import Any

from bt_cable.errors import Diagnostic, Location, ParameterError
from bt_cable.language.context import FileContext, Resolved
from bt_cable.language.dataflow import read_data_ref
from bt_cable.language.includes import expand_include
from bt_cable.language.references import (
    closest,
    did_you_mean,
    display_name_problem,
    has_partial_reference,
    reference_name,
    unknown_reference_message,
)
from bt_cable.language.spec import NodeSpec
from bt_cable.limits import MAX_TREE_DEPTH, MAX_TREE_NODES
from bt_cable.params import DataRef, Param, ParamValues
from bt_cable.registry import Category, NodeType, Registry, SlotKind
from bt_cable.yaml_source import YMapping, YNode, YScalar, YSequence, describe, plain

RESERVED = ("name", "id")
NODE_ID = re.compile(r"^[A-Za-z_][A-Za-z0-9_\-]*$")
INCLUDE = "include"


class TreeChecker:
    """Validates a tree file and its includes, collecting every problem.

    Args:
        registry: The node types the tree may use.
    """

    def __init__(self, registry: Registry) -> None:
        self.registry = registry
        self.diagnostics: list[Diagnostic] = []
        self._depth = 0
        self._nodes = 0
        #: (id, node type or None when the type is unknown) of every node validated, in
        #: order: what a retry's `vary` may name, even where the subtree has errors.
        self._ids: list[tuple[str, NodeType | None]] = []

    def error(self, loc: Location, message: str) -> None:
        self.diagnostics.append(Diagnostic(loc, message))

    # -- files ----------------------------------------------------------------------------
    def root(self, ctx: FileContext) -> NodeSpec | None:
        """Validate the root node of the file in `ctx`."""
        if ctx.header.root is None:
            return None
        return self.node(ctx.header.root, ctx, default_name=ctx.header.name)

    # -- references -----------------------------------------------------------------------
    def resolve(self, node: YNode, ctx: FileContext) -> Resolved | None:
        """Substitute a whole-value `${ref}`; None (after reporting) if it cannot be."""
        if not isinstance(node, YScalar):
            return Resolved(plain(node))
        name = reference_name(node.value)
        if name is not None:
            if name not in ctx.scope:
                self.error(node.loc, unknown_reference_message(name, ctx.scope))
                return None
            found = ctx.scope[name]
            where = (f"set at {found.origin}" if isinstance(found.origin, Location)
                     else f"set by {found.origin}")
            return Resolved(found.value, f" (from ${{{name}}} = {found.value!r} {where})")
        if has_partial_reference(node.value):
            self.error(node.loc, "a ${...} reference must be the whole value, as in "
                       f"\"${{name}}\"; got {node.value!r}")
            return None
        return Resolved(node.value)

    def parse_param(
        self, param: Param, node: YNode, ctx: FileContext, prefix: str,
        allow_data: bool = True,
    ) -> tuple[bool, Any]:
        """Resolve and parse one parameter value; report `prefix: problem` on failure.

        With `allow_data`, a `{from: id.key}` value (written here, or reached through a
        `${ref}` to an include parameter) becomes a DataRef, checked once the whole tree
        is known (bt_cable/language/dataflow.py).
        """
        ref = read_data_ref(node, prefix)
        if isinstance(ref, Diagnostic):
            self.diagnostics.append(ref)
            return False, None
        resolved = Resolved(ref) if ref is not None else self.resolve(node, ctx)
        if resolved is None:
            return False, None
        if isinstance(resolved.value, DataRef):
            if allow_data:
                return True, resolved.value
            self.error(node.loc, f"{prefix}: a data reference {resolved.value} cannot be "
                       "used here (only as a leaf parameter)")
            return False, None
        try:
            return True, param.parse(resolved.value)
        except ParameterError as error:
            self.error(node.loc, f"{prefix}: {error}{resolved.note}")
            return False, None

    # -- nodes ----------------------------------------------------------------------------
    def node(
        self, ynode: YNode, ctx: FileContext, default_name: str | None = None
    ) -> NodeSpec | None:
        """Validate one node `{type: body}` (or a bare leaf name) and its descendants.

        Nodes nested deeper than MAX_TREE_DEPTH, and every node after the first
        MAX_TREE_NODES, are refused with one located diagnostic each (the last once).
        """
        if self._nodes > MAX_TREE_NODES:
            return None
        self._nodes += 1
        if self._nodes > MAX_TREE_NODES:
            self.error(ynode.loc, f"the tree has more than {MAX_TREE_NODES} nodes (included "
                       "files counted; the limit for trees)")
            return None
        if self._depth >= MAX_TREE_DEPTH:
            self.error(ynode.loc, f"nodes nested more than {MAX_TREE_DEPTH} deep (included "
                       "files counted; the limit for trees)")
            return None
        self._depth += 1
        try:
            return self._node(ynode, ctx, default_name)
        finally:
            self._depth -= 1

    def _node(
        self, ynode: YNode, ctx: FileContext, default_name: str | None
    ) -> NodeSpec | None:
        body: YNode | None
        if isinstance(ynode, YScalar) and isinstance(ynode.value, str) and ynode.value.strip():
            type_key, body = ynode, None
        elif isinstance(ynode, YMapping):
            if len(ynode.items) != 1:
                self._bad_node_mapping(ynode)
                for _, value in ynode.items:
                    self._salvage(value, ctx)
                return None
            type_key, body = ynode.items[0]
        else:
            self.error(ynode.loc, "expected a node ({type: body}, or a leaf name), got "
                       f"{describe(ynode)}")
            return None
        type_name = type_key.value
        if not isinstance(type_name, str):
            self.error(type_key.loc, f"a node type must be a name, got {describe(type_key)}")
            return None
        if type_name == INCLUDE:
            return expand_include(self, type_key, body, ctx)
        if type_name not in self.registry:
            hint = did_you_mean(type_name, [*self.registry.names(), INCLUDE])
            self.error(type_key.loc, f"unknown node type '{type_name}'"
                       + (hint or " (see bt-run --list-nodes)"))
            if isinstance(body, YMapping):
                id_node = body.get("id")
                if isinstance(id_node, YScalar) and isinstance(id_node.value, str):
                    self._ids.append((id_node.value, None))
            if body is not None:
                self._salvage(body, ctx)
            return None
        node_type = self.registry.get(type_name)
        if body is None or (isinstance(body, YScalar) and body.value is None):
            items: tuple[tuple[YScalar, YNode], ...] = ()
        elif isinstance(body, YMapping):
            items = body.items
        else:
            self.error(body.loc, f"the body of {type_name} must be a mapping of its "
                       f"parameters, got {describe(body)}")
            return None
        return self._typed_node(node_type, type_key, dict_of(items), ctx, default_name)

    def _bad_node_mapping(self, ynode: YMapping) -> None:
        if not ynode.items:
            self.error(ynode.loc, "empty node; expected a one-key mapping {type: body}")
            return
        keys = [str(k.value) for k, _ in ynode.items]
        message = (f"a node is a one-key mapping {{type: body}}; found {len(keys)} keys "
                   f"({', '.join(keys)})")
        first_key, first_value = ynode.items[0]
        if isinstance(first_value, YScalar) and first_value.value is None:
            message += f"; is the body indented under '{first_key.value}'?"
        self.error(ynode.items[1][0].loc, message)

    def _salvage(self, body: YNode, ctx: FileContext) -> None:
        """Validate the children inside a body that cannot itself be validated."""
        if not isinstance(body, YMapping):
            return
        for key, value in body.items:
            if key.value == "children" and isinstance(value, YSequence):
                for item in value.items:
                    self.node(item, ctx)
            elif key.value in ("child", "condition") and isinstance(value, YMapping):
                self.node(value, ctx)

    def _typed_node(
        self,
        node_type: NodeType,
        type_key: YScalar,
        body: dict[str, tuple[YScalar, YNode]],
        ctx: FileContext,
        default_name: str | None,
    ) -> NodeSpec | None:
        type_name = node_type.name
        declared = {p.name: p for p in node_type.params}
        slots = {s.name: s for s in node_type.slots}
        ok = True
        for key_name, (key, _) in body.items():
            if key_name in RESERVED or key_name in declared or key_name in slots:
                continue
            ok = False
            self._unknown_key(node_type, key, [*declared, *slots, *RESERVED])
        name = default_name or type_name
        if "name" in body:
            name_node = body["name"][1]
            if (isinstance(name_node, YScalar) and isinstance(name_node.value, str)
                    and name_node.value.strip()):
                name = name_node.value.strip()
                problem = display_name_problem(name)
                if problem is not None:
                    ok = False
                    self.error(name_node.loc, f"'name' of {type_name} {problem}")
            else:
                ok = False
                self.error(name_node.loc, f"'name' of {type_name} must be a non-empty string, "
                           f"got {describe(name_node)}")
        node_id = self._node_id(type_name, body, ctx)
        if "id" in body and node_id is None:
            ok = False
        ids_below = len(self._ids)
        if node_id is not None:
            self._ids.append((node_id, node_type))
        params: dict[str, Any] = {}
        for param in node_type.params:
            if param.name in body:
                good, value = self.parse_param(
                    param, body[param.name][1], ctx, f"parameter '{param.name}' of {type_name}"
                )
                ok = ok and good
                params[param.name] = value
            elif param.required:
                ok = False
                self.error(type_key.loc, f"missing required parameter '{param.name}' of "
                           f"{type_name}")
            else:
                params[param.name] = param.default
        values = ParamValues(node_type.params, params) if ok else None
        if values is not None and not values.data_refs():  # with data: checked at start
            try:
                node_type.check(values)
            except ParameterError as error:
                ok = False
                self.error(type_key.loc, f"parameters of {type_name}: {error}")
        children: list[NodeSpec | None] = []
        vary: list[dict[str, Any]] | None = None
        if node_type.category is Category.LEAF:
            for key_name in ("children", "child"):
                if key_name in body:
                    self.error(body[key_name][0].loc, f"{type_name} is a leaf and takes no "
                               f"children")
                    self._salvage(YMapping((body[key_name],), type_key.loc), ctx)
        elif not slots:
            ok = False
            self.error(type_key.loc, f"{type_name} is registered without slots (children, "
                       "child); it cannot be used in a tree")
        else:
            for slot in slots.values():
                if slot.kind is SlotKind.NODES:
                    children.extend(
                        self._children(type_name, type_key, _value(body, slot.name), ctx)
                    )
                elif slot.kind is SlotKind.NODE:
                    misplaced = "children" in body and "children" not in slots
                    children.append(self._one_child(type_name, type_key, slot.name,
                                                    _value(body, slot.name), ctx, misplaced))
            if "children" in body and "children" not in slots:
                self._salvage(YMapping((body["children"],), type_key.loc), ctx)
            if "vary" in slots:
                vary_value = self._vary(type_name, _value(body, "vary"),
                                        self._ids[ids_below + (node_id is not None):],
                                        params, ctx)
                if vary_value is None:
                    ok = False
                vary = vary_value or []
        if values is None or not ok or any(child is None for child in children) or (
                node_type.category is not Category.LEAF and not children):
            return None
        canonical = node_type.canonical
        return NodeSpec(
            node_type=canonical,
            category=node_type.category,
            name=name,
            node_id=node_id,
            params=values if vary is None else {**values, "vary": vary},
            location=type_key.loc,
            children=tuple(child for child in children if child is not None),
        )

    def _unknown_key(self, node_type: NodeType, key: YScalar, known: list[str]) -> None:
        type_name, key_name = node_type.name, str(key.value)
        if node_type.category is Category.LEAF and key_name in ("children", "child"):
            return  # reported with the children
        if node_type.category is Category.DECORATOR and key_name == "children":
            self.error(key.loc, f"{type_name} takes exactly one 'child', not 'children'")
            return
        if node_type.category is Category.COMPOSITE and key_name == "child":
            self.error(key.loc, f"{type_name} takes 'children' (a list of nodes), not 'child'")
            return
        hint = did_you_mean(key_name, known)
        message = f"unknown parameter '{key_name}' of {type_name}{hint}"
        if not hint:
            message += f" (expected: {', '.join(known)})"
        self.error(key.loc, message)

    def _node_id(
        self, type_name: str, body: dict[str, tuple[YScalar, YNode]], ctx: FileContext
    ) -> str | None:
        if "id" not in body:
            return None
        id_node = body["id"][1]
        value = id_node.value if isinstance(id_node, YScalar) else None
        if not isinstance(value, str) or not NODE_ID.match(value):
            self.error(id_node.loc, f"'id' of {type_name} must be a name of letters, digits, "
                       f"'_' and '-' (such as 'comb1'), got {describe(id_node)}")
            return None
        first = ctx.ids.get(value)
        if first is not None:
            self.error(id_node.loc, f"duplicate id '{value}' (first used at "
                       f"{first.line}:{first.column})")
            return None
        ctx.ids[value] = id_node.loc
        return value

    def _children(
        self, type_name: str, type_key: YScalar, node: YNode | None, ctx: FileContext
    ) -> list[NodeSpec | None]:
        if node is None:
            self.error(type_key.loc, f"{type_name} needs 'children' (a list of at least one "
                       "node)")
            return [None]
        if not isinstance(node, YSequence):
            self.error(node.loc, f"'children' of {type_name} must be a list of nodes, got "
                       f"{describe(node)}")
            return [None]
        if not node.items:
            self.error(node.loc, f"{type_name} needs at least one child")
            return [None]
        return [self.node(item, ctx) for item in node.items]

    def _one_child(
        self, type_name: str, type_key: YScalar, slot: str, node: YNode | None,
        ctx: FileContext, misplaced: bool = False,
    ) -> NodeSpec | None:
        if node is None or (isinstance(node, YScalar) and node.value is None):
            if not misplaced:
                self.error(type_key.loc, f"{type_name} needs exactly one '{slot}' node")
            return None
        if isinstance(node, YSequence):
            self.error(node.loc, f"'{slot}' of {type_name} must be exactly one node, got a "
                       f"list of {len(node.items)}")
            for item in node.items:
                self.node(item, ctx)
            return None
        return self.node(node, ctx)

    # -- retry vary -----------------------------------------------------------------------
    def _vary(
        self,
        type_name: str,
        node: YNode | None,
        below: list[tuple[str, NodeType | None]],
        params: dict[str, Any],
        ctx: FileContext,
    ) -> list[dict[str, Any]] | None:
        """Validate a retry's `vary` against the ids of the nodes `below` it (validated
        already, errors or not), so a wrong id is reported with the subtree's problems."""
        if node is None or (isinstance(node, YScalar) and node.value is None):
            return []
        if not isinstance(node, YSequence):
            self.error(node.loc, f"'vary' of {type_name} must be a list of mappings "
                       f"{{'<id>.<param>': value}}, got {describe(node)}")
            return None
        leaves: dict[str, NodeType] = {}
        others: dict[str, NodeType] = {}
        unknown: set[str] = set()
        for node_id, node_type in below:
            if node_type is None:
                unknown.add(node_id)
            elif node_type.category is Category.LEAF:
                leaves.setdefault(node_id, node_type)
            else:
                others.setdefault(node_id, node_type)
        ok = True
        entries: list[dict[str, Any]] = []
        for entry in node.items:
            if not isinstance(entry, YMapping):
                ok = False
                self.error(entry.loc, f"each 'vary' entry of {type_name} must be a mapping "
                           f"{{'<id>.<param>': value}}, got {describe(entry)}")
                continue
            parsed: dict[str, Any] = {}
            for key, value in entry.items:
                result = self._vary_item(key, value, leaves, others, unknown, ctx)
                if result is None:
                    ok = False
                elif result is not _UNCHECKED:
                    parsed[str(key.value)] = result
            entries.append(parsed)
        attempts = params.get("attempts")
        if isinstance(attempts, int) and len(node.items) > attempts - 1:
            ok = False
            retries = attempts - 1
            self.error(node.loc, f"{type_name} has {len(node.items)} 'vary' entries but "
                       f"attempts: {attempts} allows only {retries} "
                       f"{'retry' if retries == 1 else 'retries'}")
        return entries if ok else None

    def _vary_item(
        self,
        key: YScalar,
        value: YNode,
        leaves: dict[str, NodeType],
        others: dict[str, NodeType],
        unknown: set[str],
        ctx: FileContext,
    ) -> Any:
        text = key.value
        node_id, dot, param_name = text.rpartition(".") if isinstance(text, str) else ("", "", "")
        if not dot or not node_id or not param_name:
            self.error(key.loc, f"vary key {text!r} must be '<id>.<param>' naming a leaf "
                       "below this retry")
            return None
        if node_id in unknown and node_id not in leaves:
            return _UNCHECKED  # a node of unknown type (reported): its parameters are unknown
        if node_id not in leaves:
            if node_id in others:
                other = others[node_id]
                kind = other.canonical
                self.error(key.loc, f"vary key '{text}': '{node_id}' is a {kind}, not a leaf")
                return None
            hint = did_you_mean(node_id, leaves)
            message = f"vary key '{text}': no leaf with id '{node_id}' below this retry{hint}"
            if not hint:
                message += (f" (ids below: {', '.join(sorted(leaves))})" if leaves
                            else " (no leaf below has an id)")
            self.error(key.loc, message)
            return None
        node_type = leaves[node_id]
        declared = {p.name: p for p in node_type.params}
        if param_name not in declared:
            match = closest(param_name, declared)
            hint = f"; did you mean '{node_id}.{match}'?" if match else (
                f" (parameters: {', '.join(declared) or 'none'})")
            self.error(key.loc, f"vary key '{text}': {node_type.name} has no parameter "
                       f"'{param_name}'{hint}")
            return None
        good, parsed = self.parse_param(declared[param_name], value, ctx, f"vary key '{text}'",
                                        allow_data=False)
        return parsed if good else None


_UNCHECKED = object()


def dict_of(items: tuple[tuple[YScalar, YNode], ...]) -> dict[str, tuple[YScalar, YNode]]:
    """A body's items by key name (non-string keys become their text)."""
    return {str(key.value): (key, value) for key, value in items}


def _value(body: dict[str, tuple[YScalar, YNode]], key: str) -> YNode | None:
    item = body.get(key)
    return item[1] if item is not None else None
