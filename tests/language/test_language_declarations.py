"""Node declarations: keyword Params checked where written, one registry, values parsed once."""

from __future__ import annotations

import pickle
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import py_trees
import pytest
from language_doubles import FakeClock, TestComb

from bt_cable.data import Output
from bt_cable.errors import BtCableError, DeclarationError, ParameterError, RegistryError
from bt_cable.language.builder import build_tree
from bt_cable.language.loader import load_tree
from bt_cable.leaf import Leaf
from bt_cable.nodes.decorators import ForceFailure, ForceSuccess, Invert, Repeat, Retry, Timeout
from bt_cable.params import LENGTH, Kind, Param, ParamValues
from bt_cable.registry import Category, DeclaredNode, Registry, Slot, SlotKind

Status = py_trees.common.Status


# -- a Param declaration is refused where it is written ---------------------------------
@pytest.mark.parametrize(("kwargs", "message"), [
    ({"unit": LENGTH, "default": 0.04},
     "parameter 'length': doc= must be a one-line description"),
    ({"default": 0.04, "doc": "stroke length"},
     "parameter 'length': the declaration needs unit= (a quantity), choices= or kind="),
    ({"kind": Kind.QUANTITY, "default": 0.04, "doc": "stroke length"},
     "parameter 'length': the declaration needs unit= (its Dimension)"),
    ({"unit": LENGTH, "default": 0.5, "min": 0.002, "max": 0.2, "doc": "stroke length"},
     "parameter 'length': default=0.5 does not fit its own declaration: 0.5 m is above the "
     "maximum 0.2 m"),
    ({"unit": LENGTH, "default": 0.001, "min": 0.002, "max": 0.2, "doc": "stroke length"},
     "parameter 'length': default=0.001 does not fit its own declaration: 0.001 m is below "
     "the minimum 0.002 m"),
    ({"unit": LENGTH, "min": 0.2, "max": 0.002, "doc": "stroke length"},
     "parameter 'length': min=0.2 is above max=0.002"),
    ({"unit": LENGTH, "default": "4 cm", "doc": "stroke length"},
     "parameter 'length': default='4 cm' must be the value in SI (0.04)"),
    ({"choices": ("left", "right"), "default": "up", "doc": "direction"},
     "parameter 'length': default='up' does not fit its own declaration: expected one of "
     "left, right; got 'up'"),
    ({"kind": Kind.BOOL, "min": 0, "doc": "flag"},
     "parameter 'length': min= is for quantities and integers, not a bool"),
    ({"unit": "m", "doc": "stroke length"},
     "parameter 'length': unit= must be a Dimension such as LENGTH, got 'm'"),
])
def test_a_wrong_param_declaration_is_refused_with_what_is_wrong(
        kwargs: dict[str, Any], message: str) -> None:
    with pytest.raises(DeclarationError) as error:
        Param("length", **kwargs)
    assert str(error.value) == message


def test_a_param_is_declared_with_keywords_only() -> None:
    with pytest.raises(TypeError):
        Param("length", "stroke length", Kind.QUANTITY, LENGTH, 0.04)  # type: ignore[misc]
    param = Param("length", unit=LENGTH, default=0.04, min=0.002, max=0.2, doc="stroke")
    assert (param.kind, param.dimension, param.default, param.minimum, param.maximum) == (
        Kind.QUANTITY, LENGTH, 0.04, 0.002, 0.2)
    assert not param.required
    assert Param("count", kind=Kind.INT, min=1, doc="runs").required


def test_a_param_survives_pickling_as_worker_processes_need() -> None:
    for param in (Param("count", kind=Kind.INT, min=1, doc="runs"),
                  Param("length", unit=LENGTH, default=0.04, min=0.0, doc="stroke")):
        copy = pickle.loads(pickle.dumps(param))
        assert copy == param and copy.required is param.required
        assert copy.parse("3 cm" if param.dimension else 2) == param.parse(
            "3 cm" if param.dimension else 2)


def test_an_output_follows_the_same_rules() -> None:
    assert Output("across", choices=("left", "right"), doc="d").kind is Kind.CHOICE
    with pytest.raises(DeclarationError, match=r"^output 'x': doc= must be a one-line"):
        Output("x", unit=LENGTH)
    with pytest.raises(DeclarationError, match=r"^output 'x': the declaration needs unit="):
        Output("x", doc="a length [m]")


# -- a node type's declaration is refused when it is registered ----------------------------
def _leaf(doc: str | None = "Does nothing.", **attributes: Any) -> type[Leaf]:
    return type("Bad", (Leaf,), {"__doc__": doc, "step": lambda self: Status.SUCCESS,
                                 **attributes})


@pytest.mark.parametrize(("cls", "message"), [
    (_leaf(None), "the class needs a docstring; its first line is the catalogue's one-line "
                  "doc"),
    (_leaf(PARAMS=[Param("a", kind=Kind.INT, default=1, doc="a")]),
     "PARAMS must be a tuple of Param"),
    (_leaf(PARAMS=(Param("a", kind=Kind.INT, default=1, doc="a"),
                   Param("a", kind=Kind.BOOL, default=True, doc="b"))),
     "parameter or slot a declared twice"),
    (_leaf(PARAMS=(Param("id", kind=Kind.STRING, default="x", doc="a"),)),
     "id is reserved for every node"),
    (_leaf(SLOTS=(Slot("vary", SlotKind.VARY, "overrides"),)), "slots without a node slot"),
])
def test_a_wrong_node_declaration_is_refused_at_registration(cls: type, message: str) -> None:
    with pytest.raises(DeclarationError) as error:
        Registry().register(cls, "Bad")
    assert str(error.value).startswith("node type 'Bad' (")
    assert message in str(error.value)


def test_the_category_follows_from_the_slots_and_names_are_unique() -> None:
    registry = Registry()
    registry.register(TestComb, "Comb")
    registry.register(Retry)
    registry.register(Invert)
    assert registry.get("Comb").category is Category.LEAF
    assert (registry.get("retry").category, registry.get("retry").max_children) == (
        Category.DECORATOR, 1)
    with pytest.raises(RegistryError, match="node type 'Comb' is already registered"):
        registry.register(TestComb, "Comb")


# -- values are parsed once, by the loader ------------------------------------------------
def test_a_leaf_gets_the_loaders_values_without_parsing_them_again(
        tmp_path: Path, registry: Registry, monkeypatch: pytest.MonkeyPatch) -> None:
    path = tmp_path / "t.yaml"
    path.write_text("bt_cable: 1\nroot:\n  Comb: {length: 5 cm, direction: right}\n")
    spec = load_tree(path, registry=registry)
    assert isinstance(spec.root.params, ParamValues)
    assert spec.root.params["length"] == pytest.approx(0.05)
    parsed: list[str] = []
    original = Param.parse

    def counting(self: Param, value: Any) -> Any:
        parsed.append(self.name)
        return original(self, value)

    monkeypatch.setattr(Param, "parse", counting)
    leaf = build_tree(spec)
    assert isinstance(leaf, TestComb)
    assert leaf.base_params is spec.root.params
    assert parsed == []  # nothing parsed or range-checked a second time
    by_hand = TestComb("c", {"length": "5 cm", "direction": "right"})
    assert sorted(parsed) == ["direction", "length"]  # built by hand: parsed here
    assert dict(by_hand.base_params) == dict(leaf.base_params)


def test_a_leaf_built_by_hand_is_checked_against_its_declaration() -> None:
    with pytest.raises(ParameterError, match=r"0\.9 m is above the maximum 0\.5 m"):
        TestComb("c", {"length": 0.9, "direction": "left"})
    with pytest.raises(ParameterError, match="missing required parameter 'direction'"):
        TestComb("c", {})


def test_a_control_node_built_by_hand_is_checked_by_its_declaration() -> None:
    child = TestComb("c", {"direction": "left"})
    with pytest.raises(ParameterError) as error:
        Retry("r", child, attempts=0)
    assert str(error.value) == "retry 'r': parameter 'attempts': 0 is below the minimum 1"
    with pytest.raises(ParameterError, match="timeout 't': parameter 'duration': expected a "
                                             "time"):
        Timeout("t", child, duration="soon")
    with pytest.raises(ParameterError, match="repeat 'n': parameter 'count': expected an "
                                             "integer"):
        Repeat("n", child, count=True)


# -- start() returns a status -------------------------------------------------------------
class _StartFails(Leaf):
    """Fails in start(), before anything is commanded."""

    steps = 0

    def start(self) -> Status:
        return self.fail("cannot start: no tool")

    def step(self) -> Status:
        _StartFails.steps += 1
        return Status.RUNNING


class _StartLies(Leaf):
    """Returns SUCCESS from start() without finishing."""

    def start(self) -> Status:
        return Status.SUCCESS

    def step(self) -> Status:
        return Status.RUNNING


def test_a_start_that_fails_ends_the_activation_without_a_step() -> None:
    leaf = _StartFails("s")
    leaf.setup(robot=SimpleNamespace(clock=FakeClock()))
    leaf.tick_once()
    assert leaf.status is Status.FAILURE
    assert leaf.outcome is not None and leaf.outcome.reason == "cannot start: no tool"
    assert _StartFails.steps == 0


def test_a_start_whose_status_contradicts_its_outcome_is_an_error() -> None:
    leaf = _StartLies("s")
    leaf.setup(robot=SimpleNamespace(clock=FakeClock()))
    with pytest.raises(BtCableError) as error:
        leaf.initialise()
    assert str(error.value) == (
        "_StartLies 's': start() returned SUCCESS but did not call succeed() or fail(); it "
        "returns Status.RUNNING, or self.succeed(...) / self.fail(...)")


# -- invert and force_* are py_trees' decorators --------------------------------------------
@pytest.mark.parametrize(("cls", "library"), [
    (Invert, py_trees.decorators.Inverter),
    (ForceSuccess, py_trees.decorators.FailureIsSuccess),
    (ForceFailure, py_trees.decorators.SuccessIsFailure),
])
def test_invert_and_force_reuse_py_trees(cls: type[DeclaredNode], library: type) -> None:
    assert issubclass(cls, library)
