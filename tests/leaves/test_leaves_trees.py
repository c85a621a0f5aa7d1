"""The shipped trees (trees/*.yaml) load, and run to completion on the FakeCell."""

from __future__ import annotations

import importlib.resources
from typing import Any

import numpy as np
import py_trees
import pytest
from fake_cell import FakeCell

from bt_cable.language.builder import build_tree
from bt_cable.language.loader import load_tree
from bt_cable.leaf import Leaf
from bt_cable.leaves import chopstick, insertion
from bt_cable.operator import ScriptedOperator
from bt_cable.robots.interface import Fault, FaultKind

TREES = importlib.resources.files("bt_cable.trees")
POLICIES = {
    "p1_empty": ["MoveToPort", "Insert", "Open"],
    "p2_empty": ["MoveToPort", "Insert", "Rotate", "Open"],
    "p3_empty": ["MoveToPort", "Insert", "Comb", "Open"],
    "p4_empty": ["MoveToPort", "Insert", "Comb", "Rotate", "Open"],
    "p1_occupied": ["MoveToPort", "Insert", "Open", "Comb", "Open"],
    "p2_occupied": ["MoveToPort", "Insert", "Rotate", "Open", "Comb", "Open"],
    "p3_occupied": ["MoveToPort", "Insert", "Comb", "Open", "Comb", "Open"],
    "p4_occupied": ["MoveToPort", "Insert", "Comb", "Rotate", "Open", "Comb", "Open"],
}


ADAPTIVE = {
    "adaptive": ["ViewPort", "ViewPort", "RecoverArm", "AssessClutter", "MoveToPort",
                 "Insert", "Comb", "Rotate", "Open", "IsPortClear"],
    "adaptive_declutter": ["RecoverArm", "AssessClutter", "MoveToPort", "Insert", "Comb",
                           "Rotate", "Open", "IsPortClear"],
    "adaptive_occupied": ["ViewPort", "ViewPort", "RecoverArm", "AssessClutter",
                          "MoveToPort", "Insert", "Comb", "Rotate", "Open", "Comb", "Open",
                          "IsPortClear"],
}


def _sideways_cable() -> np.ndarray:
    """A mask with one cable running sideways across the middle of the image."""
    mask = np.zeros((240, 320), dtype=bool)
    mask[112:124, :] = True
    return mask


def run_tree(name: str, cell: FakeCell, overrides: dict[str, str] | None = None,
             operator: Any = None) -> tuple[Any, list[Leaf]]:
    root = build_tree(load_tree(str(TREES / f"{name}.yaml"), overrides))
    tree = py_trees.trees.BehaviourTree(root)
    tree.setup(robot=cell, operator=operator)
    finished: list[Leaf] = []
    while True:
        tree.tick()
        if root.status != py_trees.common.Status.RUNNING:
            break
        cell.advance(0.02)
        assert cell.clock.now() < 600.0
    finished = [b for b in root.iterate() if isinstance(b, Leaf) and b.outcome is not None]
    return root, finished


def test_every_tree_file_has_a_test() -> None:
    names = {p.name[:-5] for p in TREES.iterdir() if p.name.endswith(".yaml")}
    assert names == {*POLICIES, "full_task", "insert_only", *ADAPTIVE,
                     "full_task_adaptive"}


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_policy_runs_its_primitives_in_order(name: str) -> None:
    root, _ = run_tree(name, FakeCell())
    assert root.status == py_trees.common.Status.SUCCESS
    assert [leaf.NODE_TYPE for leaf in root.iterate() if isinstance(leaf, Leaf)] == \
        POLICIES[name]


@pytest.mark.parametrize("offset", [(0.0, 0.0), (1.2e-3, -0.8e-3), (-1.5e-3, 1.5e-3)])
def test_full_task_inserts_when_the_port_is_clear(offset: tuple[float, float]) -> None:
    cell = FakeCell(port_offset=offset)
    root, leaves = run_tree("full_task", cell)
    assert root.status == py_trees.common.Status.SUCCESS
    inserted = next(leaf for leaf in leaves if leaf.NODE_TYPE == "InsertTransceiver")
    assert inserted.outcome.evidence["depth"] >= 0.04
    tip = cell.port_pose.inverse().apply(cell.gripper_arm.tool_pose().translation)
    assert -0.03 < tip[2] < -0.02  # in about 5.1-5.4 cm past the face, then retracted 8 cm
    assert not cell.gripper.is_holding()


@pytest.mark.parametrize("offset", [(0.0, 0.0), (-2.0e-3, 1.0e-3)])
def test_insert_only_seats_the_module_from_a_look_at_the_port(
        offset: tuple[float, float]) -> None:
    cell = FakeCell(port_offset=offset)
    root, leaves = run_tree("insert_only", cell)
    assert root.status == py_trees.common.Status.SUCCESS
    assert [leaf.NODE_TYPE for leaf in leaves] == [
        "ViewPort", "ViewPort", "RetractGripper", "MoveToPreInsert", "MoveToPreInsert",
        "Approach", "Search", "Align", "InsertTransceiver", "ReleaseTransceiver",
        "RetractGripper"]
    assert not cell.gripper.is_holding()


def test_full_task_retries_with_varied_comb_then_asks(monkeypatch: pytest.MonkeyPatch) -> None:
    lengths: list[tuple[float, str]] = []
    original = chopstick.Comb.plan

    def spy(self: chopstick.Comb, start: Any) -> Any:
        lengths.append((self.params["length"], self.params["direction"]))
        return original(self, start)

    monkeypatch.setattr(chopstick.Comb, "plan", spy)
    cell = FakeCell()
    occluded = np.ones((240, 320), dtype=bool)
    # Every capture sees cables until the operator has been asked: LookFromAfar, then per
    # P4 attempt StandBack, LookAtPort, IsPortClear and the reset's StandBack, then the
    # operator's LookAtPort; the check after the operator sees the port clear.
    cell.camera.queue = [occluded] * 14
    operator = ScriptedOperator(["continue"])
    root, _ = run_tree("full_task", cell, operator=operator)
    assert root.status == py_trees.common.Status.SUCCESS
    # P4 combs down onto the port, then up (from below), then left across the hanging
    # cables; no P3 after them.
    assert lengths == [(pytest.approx(0.008), "down"), (pytest.approx(0.008), "up"),
                       (pytest.approx(0.025), "left")]
    assert len(operator.questions) == 1 and cell.camera.captures == 15


def test_full_task_recovers_the_chopstick_arm_once_the_operator_agrees(
        monkeypatch: pytest.MonkeyPatch) -> None:
    cell = FakeCell()
    original = chopstick.Comb.plan
    stop = Fault(FaultKind.PROTECTIVE_STOP, "protective stop", {"safety_mode": 3.0})

    def stopped_in_the_first_comb(self: chopstick.Comb, start: Any) -> Any:
        if not cell.chopstick_arm.recover_steps and "recover" not in \
                cell.chopstick_arm.commands:
            cell.chopstick_arm.inject_fault(stop)
            cell.chopstick_arm.recover_steps = [False, True]  # the 5 s unlock rule, then ready
        return original(self, start)

    monkeypatch.setattr(chopstick.Comb, "plan", stopped_in_the_first_comb)
    operator = ScriptedOperator(["continue"])
    root, leaves = run_tree("full_task", cell, operator=operator)
    assert root.status == py_trees.common.Status.SUCCESS
    assert len(operator.questions) == 1
    assert "The chopstick arm stopped: protective stop." in operator.questions[0]
    recovered = [leaf for leaf in leaves if leaf.NODE_TYPE == "RecoverArm"]
    assert [leaf.outcome.reason for leaf in recovered] == \
        ["chopstick arm recovered from: protective stop"]  # the last activation is kept
    assert cell.chopstick_arm.commands.count("recover") == 2
    assert cell.chopstick_arm.fault() is None and not cell.gripper.is_holding()


def test_full_task_takes_the_chopstick_out_before_the_module_goes_in(
        monkeypatch: pytest.MonkeyPatch) -> None:
    cell = FakeCell()
    seen: list[tuple[float, float]] = []  # (chopstick tip, module front) along port z [m]
    original = insertion.Approach.start

    def spy(self: insertion.Approach) -> Any:
        inv = cell.port_pose.inverse()
        seen.append((float(inv.apply(cell.chopstick_arm.tool_pose().translation)[2]),
                     float(inv.apply(cell.gripper_arm.tool_pose().translation)[2])))
        return original(self)

    monkeypatch.setattr(insertion.Approach, "start", spy)
    root, leaves = run_tree("full_task", cell)
    assert root.status == py_trees.common.Status.SUCCESS
    names = [leaf.name for leaf in leaves]
    order = ["BackOutAbovePort", "MoveOntoAxis", "InBetweenTheProngs",
             "ChopstickOutOfTheWay", "Approach", "InsertTransceiver", "CloseOutside"]
    assert [n for n in names if n in order] == order
    (tip, front), = seen
    assert tip < -0.15  # the prongs withdrawn past the gripper body's way in ...
    assert front == pytest.approx(-0.01, abs=2e-3)  # ... with the module 1 cm before the port


def test_full_task_aborts_when_nobody_helps() -> None:
    cell = FakeCell()
    cell.camera.cable_mask = np.ones((240, 320), dtype=bool)
    root, leaves = run_tree("full_task", cell)
    assert root.status == py_trees.common.Status.FAILURE
    failed = [leaf for leaf in leaves if leaf.NODE_TYPE == "EscalateToOperator"]
    assert failed and failed[0].outcome.reason == "operator auto chose abort"
    assert cell.gripper.is_holding()  # never tried to insert into an occluded port


@pytest.mark.parametrize("name", sorted(ADAPTIVE))
def test_adaptive_tree_parts_with_what_it_measured(name: str) -> None:
    cell = FakeCell()
    views = 2 if name != "adaptive_declutter" else 0
    cell.camera.queue = [_sideways_cable()] * (views + 1)  # then clear for IsPortClear
    root, leaves = run_tree(name, cell)
    assert root.status == py_trees.common.Status.SUCCESS
    assert [leaf.NODE_TYPE for leaf in leaves if leaf.NODE_TYPE != "Close"] == ADAPTIVE[name]
    assess = next(leaf for leaf in leaves if leaf.NODE_TYPE == "AssessClutter")
    comb = next(leaf for leaf in leaves if leaf.NODE_TYPE == "Comb")
    rotate = next(leaf for leaf in leaves if leaf.NODE_TYPE == "Rotate")
    # Sideways cables: combed up or down across them, the opening turned onto port y.
    assert comb.params["direction"] == assess.written["across"] in ("up", "down")
    assert comb.inputs["direction"].ref == "clutter.across"
    assert rotate.params["angle"] == pytest.approx(np.pi / 2, abs=np.radians(3))


def test_adaptive_plans_the_next_attempt_from_what_the_last_one_left() -> None:
    cell = FakeCell()
    residual = np.zeros((240, 320), dtype=bool)
    residual[:, 150:158] = True  # what the first attempt left hangs down
    # Views, first assessment, the failed check; what is left (prongs still open); then
    # clear for the last check.
    cell.camera.queue = [_sideways_cable()] * 4 + [residual]
    root, leaves = run_tree("adaptive", cell)
    assert root.status == py_trees.common.Status.SUCCESS
    order = [(leaf.NODE_TYPE, leaf.bt_meta.node_id) for leaf in leaves
             if leaf.NODE_TYPE in ("AssessClutter", "Close", "Withdraw")]
    # What is left is measured before the chopstick closes and backs out (the cables it
    # holds would spring back).
    assert order == [("AssessClutter", "clutter"), ("AssessClutter", "residual"),
                     ("Close", None), ("Withdraw", None)]
    assessed = {leaf.bt_meta.node_id: leaf for leaf in leaves
                if leaf.NODE_TYPE == "AssessClutter"}
    assert assessed["clutter"].written["across"] in ("up", "down")  # the sideways cables
    assert assessed["residual"].written["across"] in ("left", "right")  # the hanging one
    second = [leaf for leaf in leaves if "/OnTheResidual/" in leaf.bt_meta.path]
    kinds = {leaf.NODE_TYPE: leaf for leaf in reversed(second)}  # the first of each kind
    move, insert, comb, rotate = (kinds[k] for k in ("MoveToPort", "Insert", "Comb", "Rotate"))
    for leaf, param, output in ((move, "aim_distance", "aim_distance"),
                                (move, "lateral", "start_lateral"),
                                (insert, "depth", "insert_depth"),
                                (comb, "direction", "across"),
                                (rotate, "angle", "open_roll")):
        assert leaf.inputs[param].ref == f"residual.{output}"
        assert leaf.params[param] == assessed["residual"].written[output]
    assert comb.params["direction"] in ("left", "right")  # across the cable that was left
    assert cell.camera.captures == 6  # views, assess, check, what is left, check
