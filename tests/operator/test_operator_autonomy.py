"""Autonomy levels: which leaves ask before acting, and what a declined leaf does."""

from __future__ import annotations

import numpy as np
import py_trees
import pytest
from fake_cell import FakeCell, run_leaf

from bt_cable.autonomy import AutonomyLevel, AutonomyPolicy, apply_autonomy
from bt_cable.errors import ConfigurationError
from bt_cable.leaf import Status
from bt_cable.leaves import InsertTransceiver, IsPortClear
from bt_cable.leaves.chopstick import Insert
from bt_cable.operator import ScriptedOperator


def insert_leaf(cell: FakeCell, autonomy: str | None,
                operator: ScriptedOperator | None) -> Insert:
    cell.place_chopstick_tip(0.0, 0.0, -0.14)
    leaf = Insert("Insert", {"depth": "6 cm", "speed": "3 cm/s", "face_clearance": "1 cm"})
    leaf.setup(robot=cell, operator=operator, autonomy=autonomy)
    return leaf


def tip_z_port(cell: FakeCell) -> float:
    return float(cell.port_pose.inverse().apply(cell.chopstick_arm.tool_pose().translation)[2])


def test_insert_at_low_asks_and_declined_fails_without_moving() -> None:
    cell = FakeCell()
    operator = ScriptedOperator(["abort"], polls_before_answer=2)
    leaf = insert_leaf(cell, "low", operator)
    assert run_leaf(leaf, cell, dt=0.1) == Status.FAILURE
    assert leaf.outcome is not None and leaf.outcome.reason == "operator declined"
    assert operator.questions == [
        "About to Insert with depth=0.06 m, speed=0.03 m/s, face_clearance=0.01 m: proceed?"]
    assert tip_z_port(cell) == pytest.approx(-0.14, abs=1e-6)  # never commanded


def test_insert_at_low_confirmed_then_runs_timed_from_the_confirmation() -> None:
    cell = FakeCell()
    leaf = insert_leaf(cell, "low", ScriptedOperator(["continue"], polls_before_answer=5))
    assert run_leaf(leaf, cell, dt=0.1) == Status.SUCCESS
    assert tip_z_port(cell) == pytest.approx(-0.08, abs=1e-4)
    assert cell.clock.now() == pytest.approx(0.5 + 2.0, abs=0.06)  # wait, then 6 cm at 3 cm/s


def test_insert_at_full_does_not_ask() -> None:
    cell = FakeCell()
    operator = ScriptedOperator([])  # would raise if asked
    leaf = insert_leaf(cell, "full", operator)
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert operator.questions == []


def test_without_a_policy_nothing_asks() -> None:
    cell = FakeCell()
    operator = ScriptedOperator([])
    assert run_leaf(insert_leaf(cell, None, operator), cell) == Status.SUCCESS


def test_unanswered_confirmation_times_out_and_fails() -> None:
    cell = FakeCell()
    cell.place_chopstick_tip(0.0, 0.0, -0.14)
    leaf = Insert("Insert", {"face_clearance": "1 cm"})
    leaf.setup(robot=cell, operator=ScriptedOperator([None]),
               autonomy=AutonomyPolicy(AutonomyLevel.OFF, timeout=3.0))
    assert run_leaf(leaf, cell, dt=0.5) == Status.FAILURE
    assert leaf.outcome is not None
    assert leaf.outcome.reason == "no operator confirmation within 3 s"


def test_interrupting_a_leaf_that_waits_withdraws_the_question() -> None:
    cell = FakeCell()
    leaf = insert_leaf(cell, "off", ScriptedOperator([None]))
    leaf.tick_once()
    pending = leaf._confirmation.pending if leaf._confirmation else None
    assert leaf.status == Status.RUNNING and pending is not None
    leaf.stop(Status.INVALID)
    assert pending.cancelled
    np.testing.assert_allclose(tip_z_port(cell), -0.14, atol=1e-6)


def test_levels_per_leaf_type() -> None:
    high = AutonomyPolicy.parse("high")
    assert not high.needs_confirmation(Insert)  # chopstick motions: from high
    assert AutonomyPolicy.parse("low").needs_confirmation(Insert)
    assert high.needs_confirmation(InsertTransceiver)  # insertion states: only at full
    assert not AutonomyPolicy.parse("full").needs_confirmation(InsertTransceiver)
    assert not AutonomyPolicy.parse("off").needs_confirmation(IsPortClear)  # checks never
    custom = AutonomyPolicy(AutonomyLevel.HIGH, levels={"Insert": AutonomyLevel.FULL})
    assert custom.needs_confirmation(Insert)


def test_apply_autonomy_to_a_built_tree_counts_the_askers() -> None:
    root = py_trees.composites.Sequence("Root", memory=True, children=[
        Insert("Insert", {}), IsPortClear("Check", {}), InsertTransceiver("Seat", {})])
    assert apply_autonomy(root, "high") == 1
    assert apply_autonomy(root, "low") == 2


def test_unknown_level_names_the_choices() -> None:
    with pytest.raises(ConfigurationError, match="expected one of off, low, high, full"):
        AutonomyPolicy.parse("medium")
