"""Every leaf: registered, documented, declared parameters, one tick per update, no sim imports."""

from __future__ import annotations

import ast
import importlib
import importlib.resources
import inspect

import pytest
from fake_cell import FakeCell

import bt_cable.leaves
from bt_cable.leaf import Leaf, Status
from bt_cable.params import Kind
from bt_cable.registry import REGISTRY, Category

LEAF_NAMES = sorted(bt_cable.leaves.__all__)


def test_every_exported_leaf_is_registered_under_its_name() -> None:
    registered = {t.name for t in REGISTRY if t.category is Category.LEAF}
    assert set(LEAF_NAMES) <= registered
    for name in LEAF_NAMES:
        node_type = REGISTRY.get(name)
        assert node_type.node_class is getattr(bt_cable.leaves, name)
        assert node_type.doc and node_type.doc.endswith((".", "?")), name


@pytest.mark.parametrize("name", LEAF_NAMES)
def test_parameters_are_declared_with_units_and_valid_defaults(name: str) -> None:
    node_type = REGISTRY.get(name)
    for param in node_type.params:
        assert param.doc, f"{name}.{param.name} has no doc"
        assert not param.required, f"{name}.{param.name} has no default"
        if param.kind is Kind.QUANTITY:
            assert param.dimension is not None
            assert param.minimum is not None and param.maximum is not None
            assert param.minimum <= param.default <= param.maximum, f"{name}.{param.name}"
        assert param.parse(param.default) == param.default
    leaf = node_type.node_class(name, {})
    assert isinstance(leaf, Leaf)


ACTIVE = ["MoveToPort", "Insert", "Rotate", "Comb", "Withdraw", "Open", "Close",
          "MoveToPreInsert", "ViewPort", "RetractGripper", "ReleaseTransceiver", "Approach",
          "Search", "InsertTransceiver"]


@pytest.mark.parametrize("name", ACTIVE)
def test_one_update_does_one_tick_of_work(name: str) -> None:
    """An update returns at once: no backend time passes and nothing moves."""
    cell = FakeCell()
    if name in {"Open", "Close"}:
        cell.chopstick._opening = 0.3 if name == "Close" else 0.0
    if name in {"Insert", "Rotate", "Comb", "Withdraw"}:
        cell.place_chopstick_tip(0.0, 0.0, -0.14)
    if name in {"Search"}:
        cell.place_gripper_tip(0.0, 0.0, -0.002)
    leaf = REGISTRY.get(name).node_class(name, {})
    leaf.setup(robot=cell)
    poses = (cell.chopstick_arm.tool_pose(), cell.gripper_arm.tool_pose())
    leaf.tick_once()
    assert leaf.status == Status.RUNNING, leaf.feedback_message
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    assert cell.clock.now() == 0.0 and cell.advance_calls == 0
    assert (cell.chopstick_arm.tool_pose(), cell.gripper_arm.tool_pose()) == poses


def test_leaves_import_neither_simulator_nor_drivers() -> None:
    forbidden = ("mujoco", "ur_rtde", "rtde_control", "rtde_receive", "bt_cable.sim",
                 "bt_cable.robots.drivers", "pyrealsense2")
    package = importlib.resources.files("bt_cable.leaves")
    sources = {p.name: p.read_text() for p in package.iterdir() if p.name.endswith(".py")}
    sources["operator.py"] = inspect.getsource(importlib.import_module("bt_cable.operator"))
    assert len(sources) >= 9
    for filename, text in sources.items():
        for node in ast.walk(ast.parse(text)):
            names = ([a.name for a in node.names] if isinstance(node, ast.Import)
                     else [node.module or ""] if isinstance(node, ast.ImportFrom) else [])
            for module in names:
                assert not module.startswith(forbidden), f"{filename} imports {module}"

