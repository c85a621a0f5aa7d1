"""The generated JSON Schema and the node catalogue, both from the registry's declarations."""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import jsonschema
import pytest
import yaml

from bt_cable.language import build_tree, load_tree, meta_of
from bt_cable.language.catalogue import format_catalogue
from bt_cable.language.schema import json_schema
from bt_cable.leaf import Leaf
from bt_cable.nodes import default_registry
from bt_cable.params import Kind, Param
from bt_cable.registry import Category, Registry

GOOD = """\
bt_cable: 1
name: good
params:
  comb.length: 4 cm
root:
  sequence:
    memory: false
    children:
      - Comb: {id: comb, length: "${comb.length}", direction: left, speed: 2 cm/s}
      - Comb: {direction: right, length: 0.05}
      - Flag
      - Flag:
      - include: {file: sub.yaml, params: {depth: 5 cm}, name: Sub}
      - retry:
          attempts: 3
          vary:
            - {n.length: 6 cm}
          child: {NeedsLength: {id: n, length: 4 mm, angle: 30 deg}}
      - timeout: {duration: 500 ms, child: {RunFor: {duration: 1 min}}}
      - guard: {condition: {Flag: {key: clear, retries: 2}}, child: Fail}
      - parallel: {policy: one, children: [Fail, {invert: {child: Fail}}]}
"""


@pytest.fixture
def validator(registry: Registry) -> jsonschema.Draft7Validator:
    schema = json_schema(registry)
    jsonschema.Draft7Validator.check_schema(schema)
    return jsonschema.Draft7Validator(schema)


def test_schema_is_json(registry: Registry) -> None:
    schema = json_schema(registry)
    assert json.loads(json.dumps(schema)) == schema
    assert schema["$schema"] == "http://json-schema.org/draft-07/schema#"


def test_schema_accepts_a_good_tree(validator: jsonschema.Draft7Validator) -> None:
    assert list(validator.iter_errors(yaml.safe_load(GOOD))) == []


@pytest.mark.parametrize(("old", "new", "where"), [
    ("direction: left", "direction: up", "direction"),  # not a choice
    ("length: 0.05", "length: 5 deg", "length"),  # wrong unit
    ("speed: 2 cm/s", "sped: 2 cm/s", "Comb"),  # unknown parameter
    ("- Flag:\n", "- Flgg:\n", "children"),  # unknown node type
    ("attempts: 3", "attempts: three", "attempts"),  # not an integer
    ("policy: one", "policy: both", "policy"),
    ("duration: 500 ms", "duration: 500 m", "duration"),
    ("memory: false", "memory: maybe", "memory"),
    ("bt_cable: 1", "bt_cable: 2", "bt_cable"),
    ("root:", "rot:", ""),
    ("- Comb: {direction: right, length: 0.05}", "- Comb: {length: 0.05}", "Comb"),  # required
])
def test_schema_rejects_a_bad_tree(
    validator: jsonschema.Draft7Validator, old: str, new: str, where: str
) -> None:
    assert old in GOOD
    errors = list(validator.iter_errors(yaml.safe_load(GOOD.replace(old, new, 1))))
    assert errors
    assert any(where in "/".join(map(str, e.absolute_path)) or where in e.message
               for error in errors for e in [error, *(error.context or [])])


def test_quantity_schema_has_unit_pattern_and_reference(registry: Registry) -> None:
    schema = json_schema(registry)
    body = schema["definitions"]["node.Comb"]["properties"]["Comb"]
    length = body["properties"]["length"]
    number, text, ref, data = length["anyOf"]
    assert number == {"type": "number", "minimum": 0.001, "maximum": 0.5}
    assert text["pattern"].endswith(r"\s*(cm|mm|um|m)?\s*$")
    for value, ok in [("5 cm", True), ("5cm", True), (".5 mm", True), ("1e-3 m", True),
                      ("5 deg", False), ("cm", False)]:
        assert bool(re.match(text["pattern"], value)) is ok, value
    assert re.match(ref["pattern"], "${comb.length}")
    validator = jsonschema.Draft7Validator(data)
    assert validator.is_valid({"from": "clutter.start_offset"})
    assert not validator.is_valid({"from": "clutter"})
    assert not validator.is_valid({"from": "clutter.x", "scale": 2})
    assert length["default"] == 0.04
    assert "length [m; units: m, cm, mm, um]" in length["description"]
    assert body["required"] == ["direction"]
    assert body["properties"]["direction"]["anyOf"][0] == {"enum": ["left", "right"]}


def test_schema_of_default_registry_is_valid() -> None:
    jsonschema.Draft7Validator.check_schema(json_schema(default_registry()))


def _speed_row(text: str) -> str:
    return next(line for line in text.splitlines() if line.strip().startswith("speed"))


def test_catalogue_lists_params_with_units(registry: Registry) -> None:
    text = format_catalogue(registry)
    assert "  Comb (leaf): Succeeds at once; records the length it ran with." in text
    assert "length [m; units: m, cm, mm, um]" in text
    assert "range 0.001 m .. 0.5 m" in text
    assert "default 0.02 m/s" in _speed_row(text)
    assert "choices left | right" in text
    assert "  selector (composite): Alias of fallback. [same as fallback]" in text
    assert "  timeout (decorator): Fail, stopping the child, after a duration" in text
    retry_block = re.split(r"\n  (?=\S)", text.split("  retry (decorator)")[1])[0]
    assert "attempts" in retry_block and "int" in retry_block and "default 3" in retry_block
    assert "vary" in retry_block and "optional" in retry_block


def test_catalogue_covers_every_registered_type(registry: Registry) -> None:
    text = format_catalogue(registry)
    for node_type in registry:
        assert f"  {node_type.name} ({node_type.category.value}): " in text
    assert text.index("Composites:") < text.index("Decorators:") < text.index("Leaves:")


def _all_refs(value: Any) -> list[str]:
    if isinstance(value, dict):
        return [v for k, v in value.items() if k == "$ref"] + [
            r for v in value.values() for r in _all_refs(v)]
    if isinstance(value, list):
        return [r for v in value for r in _all_refs(v)]
    return []


def test_schema_refs_resolve(registry: Registry) -> None:
    schema = json_schema(registry)
    for ref in _all_refs(schema):
        assert ref.startswith("#/definitions/")
        assert ref.removeprefix("#/definitions/") in schema["definitions"]


def test_every_default_leaf_loads_and_builds_with_its_defaults(tmp_path: Path) -> None:
    registry = default_registry()
    leaves = [t for t in registry if t.category is Category.LEAF]
    for node_type in leaves:
        body = {p.name: _example(p) if p.required else p.default
                for p in node_type.params}
        path = tmp_path / f"{node_type.name}.yaml"
        path.write_text(yaml.safe_dump({"bt_cable": 1, "root": {node_type.name: body}}))
        behaviour = build_tree(load_tree(path, registry=registry))
        meta = meta_of(behaviour)
        assert meta is not None and meta.path == f"/{node_type.name}"
        assert isinstance(behaviour, Leaf)
        assert validate_tree(json_schema(registry), path)


def _example(param: Param) -> Any:
    if param.kind is Kind.CHOICE:
        return param.choices[0]
    if param.kind is Kind.QUANTITY:
        return param.minimum if param.minimum is not None else 0.0
    if param.kind is Kind.INT:
        return int(param.minimum) if param.minimum is not None else 0
    if param.kind is Kind.BOOL:
        return False
    return "x"


def validate_tree(schema: dict[str, Any], path: Path) -> bool:
    return jsonschema.Draft7Validator(schema).is_valid(yaml.safe_load(path.read_text()))
