"""JSON Schema (draft-07) of the tree format, generated from the registry's declarations."""

from __future__ import annotations

from typing import Any

from bt_cable.language.describe_params import details, kind_text
from bt_cable.language.header import AUTONOMY_LEVELS, FORMAT_VERSION
from bt_cable.params import Kind, Param
from bt_cable.registry import Category, NodeType, Registry, SlotKind

NUMBER = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
REFERENCE: dict[str, Any] = {
    "type": "string",
    "pattern": r"^\s*\$\{[^{}]*\}\s*$",
    "description": "A tree parameter reference: ${name}.",
}
DATA_REF: dict[str, Any] = {
    "type": "object",
    "additionalProperties": False,
    "required": ["from"],
    "properties": {"from": {"type": "string",
                            "pattern": r"^[A-Za-z_][A-Za-z0-9_\-]*\.[A-Za-z_][A-Za-z0-9_]*$"}},
    "description": "Another leaf's output, read when this leaf starts: {from: <id>.<output>}.",
}
NODE_REF = {"$ref": "#/definitions/node"}
_SCALAR = {"type": ["string", "number", "boolean"]}
_SPECIAL = set(".^$*+?()[]{}|\\/")


def _escape(text: str) -> str:
    """Escape a unit for a regex valid in both ECMA 262 (editors) and Python (jsonschema)."""
    return "".join(f"\\{c}" if c in _SPECIAL else c for c in text)


def unit_pattern(param: Param) -> str:
    """The string form of a quantity: number, optional space, optional unit of its dimension."""
    if param.dimension is None:
        raise ValueError(f"parameter '{param.name}' is not a quantity")
    units = sorted(param.dimension.units, key=len, reverse=True)
    return rf"^\s*{NUMBER}\s*({'|'.join(_escape(u) for u in units)})?\s*$"


def param_schema(param: Param) -> dict[str, Any]:
    """The schema of one declared parameter (a `${ref}` and a `{from: id.key}` are always
    accepted too)."""
    value: dict[str, Any]
    if param.kind is Kind.QUANTITY:
        number: dict[str, Any] = {"type": "number"}
        if param.minimum is not None:
            number["minimum"] = param.minimum
        if param.maximum is not None:
            number["maximum"] = param.maximum
        options: list[dict[str, Any]] = [number, {"type": "string",
                                                  "pattern": unit_pattern(param)}]
    elif param.kind is Kind.INT:
        integer: dict[str, Any] = {"type": "integer"}
        if param.minimum is not None:
            integer["minimum"] = param.minimum
        if param.maximum is not None:
            integer["maximum"] = param.maximum
        options = [integer]
    elif param.kind is Kind.BOOL:
        options = [{"type": "boolean"}]
    elif param.kind is Kind.CHOICE:
        options = [{"enum": list(param.choices)}]
    else:
        options = [{"type": "string"}]
    # Strings take references as they are; other kinds accept "${name}" beside their type.
    value = ({"anyOf": [options[0], DATA_REF]} if param.kind is Kind.STRING
             else {"anyOf": [*options, REFERENCE, DATA_REF]})
    value["description"] = f"{param.doc} ({kind_text(param)}; {', '.join(details(param))})"
    if not param.required:
        value["default"] = param.default
    return value


def _body_schema(node_type: NodeType) -> dict[str, Any]:
    properties: dict[str, Any] = {
        "name": {"type": "string", "minLength": 1, "description": "Display name."},
        "id": {"type": "string", "pattern": r"^[A-Za-z_][A-Za-z0-9_\-]*$",
               "description": "Node id, unique in its file (retry 'vary' keys use it)."},
    }
    required = [p.name for p in node_type.params if p.required]
    for param in node_type.params:
        properties[param.name] = param_schema(param)
    for slot in node_type.slots:
        if slot.kind is SlotKind.NODES:
            properties[slot.name] = {"type": "array", "items": NODE_REF, "minItems": 1,
                                     "description": slot.doc}
        elif slot.kind is SlotKind.NODE:
            properties[slot.name] = {**NODE_REF, "description": slot.doc}
        else:
            properties[slot.name] = {
                "type": "array",
                "description": slot.doc,
                "items": {
                    "type": "object",
                    "propertyNames": {"pattern": r"^[A-Za-z_][A-Za-z0-9_\-]*\.[^.]+$"},
                    "additionalProperties": _SCALAR,
                },
            }
        if slot.required:
            required.append(slot.name)
    body: dict[str, Any] = {
        "type": "object" if required else ["object", "null"],
        "additionalProperties": False,
        "properties": properties,
        "description": node_type.doc,
    }
    if required:
        body["required"] = required
    return body


def _node_schema(node_type: NodeType) -> dict[str, Any]:
    description = f"{node_type.name} ({node_type.category.value}): {node_type.doc}"
    if node_type.outputs:
        description += " Outputs: " + "; ".join(
            f"{o.name} ({o.type_text()}): {o.doc}" for o in node_type.outputs)
    schema: dict[str, Any] = {
        "type": "object",
        "description": description,
        "properties": {node_type.name: _body_schema(node_type)},
        "required": [node_type.name],
        "additionalProperties": False,
    }
    if node_type.outputs:  # an annotation (ignored by validators): for tools and editors
        schema["x-bt-cable-outputs"] = {
            o.name: {"type": o.kind.value, "unit": o.unit, "choices": list(o.choices),
                     "description": o.doc} for o in node_type.outputs}
    return schema


def _include_schema() -> dict[str, Any]:
    return {
        "type": "object",
        "description": "A subtree from another tree file.",
        "properties": {"include": {
            "type": "object",
            "additionalProperties": False,
            "required": ["file"],
            "properties": {
                "file": {"type": "string", "minLength": 1,
                         "description": "Tree file, relative to this file."},
                "params": {"type": "object",
                           "additionalProperties": {"anyOf": [_SCALAR, DATA_REF]},
                           "description": "Overrides of the included file's params."},
                "name": {"type": "string", "minLength": 1,
                         "description": "Display name of the included root."},
            },
        }},
        "required": ["include"],
        "additionalProperties": False,
    }


def json_schema(registry: Registry) -> dict[str, Any]:
    """The JSON Schema (draft-07) of tree files using `registry`'s node types."""
    definitions: dict[str, Any] = {}
    alternatives: list[dict[str, Any]] = []
    bare: list[str] = []
    for node_type in registry:
        key = f"node.{node_type.name}"
        definitions[key] = _node_schema(node_type)
        alternatives.append({"$ref": f"#/definitions/{key}"})
        if node_type.category is Category.LEAF and not any(p.required for p in node_type.params):
            bare.append(node_type.name)
    definitions["include"] = _include_schema()
    alternatives.append({"$ref": "#/definitions/include"})
    if bare:
        alternatives.append({"type": "string", "enum": bare,
                             "description": "A leaf without required parameters."})
    definitions["node"] = {"anyOf": alternatives}
    return {
        "$schema": "http://json-schema.org/draft-07/schema#",
        "$id": "https://bt-cable.invalid/tree.schema.json",
        "title": "bt-cable behaviour tree",
        "type": "object",
        "additionalProperties": False,
        "required": ["bt_cable", "root"],
        "properties": {
            "bt_cable": {"const": FORMAT_VERSION, "description": "Format version."},
            "name": {"type": "string", "minLength": 1,
                     "description": "Tree name (default: the file stem)."},
            "doc": {"type": "string", "description": "One-line description."},
            "autonomy": {"enum": list(AUTONOMY_LEVELS),
                         "description": "Autonomy level: leaves that need a higher one ask "
                                        "the operator before acting (bt-run --autonomy "
                                        "overrides)."},
            "params": {
                "type": "object",
                "description": "Tree parameters; nodes use them as \"${name}\".",
                "propertyNames": {"pattern": r"^[A-Za-z_][A-Za-z0-9_.\-]*$"},
                "additionalProperties": _SCALAR,
            },
            "root": {**NODE_REF, "description": "The root node."},
        },
        "definitions": definitions,
    }
