"""RecoverArm: ask the operator, then bring a faulted arm back (over the FakeCell)."""

from __future__ import annotations

import pytest
from fake_cell import FakeCell

from bt_cable.errors import RecoveryError
from bt_cable.leaf import Status
from bt_cable.leaves import RecoverArm
from bt_cable.operator import ScriptedOperator
from bt_cable.robots.interface import Fault, FaultKind

STOP = Fault(FaultKind.PROTECTIVE_STOP, "protective stop", {"safety_mode": 3.0, "time": 1.0})


def recover_leaf(cell: FakeCell, operator: object = None, **params: object) -> RecoverArm:
    leaf = RecoverArm("RecoverArm", params)
    leaf.setup(robot=cell, operator=operator)
    return leaf


def tick_until_done(leaf: RecoverArm, cell: FakeCell, ticks: int = 50) -> int:
    for n in range(1, ticks + 1):
        leaf.tick_once()
        if leaf.status != Status.RUNNING:
            return n
        cell.advance(0.1)
    raise AssertionError("still running")


def test_no_fault_succeeds_at_once_without_asking(cell: FakeCell) -> None:
    operator = ScriptedOperator([])
    leaf = recover_leaf(cell, operator)
    assert tick_until_done(leaf, cell) == 1
    assert leaf.status == Status.SUCCESS and leaf.outcome.reason == "chopstick arm: no fault"
    assert operator.questions == [] and "recover" not in cell.chopstick_arm.commands


def test_asks_naming_the_fault_then_recovers_over_several_ticks(cell: FakeCell) -> None:
    arm = cell.gripper_arm
    arm.inject_fault(STOP)
    arm.recover_steps = [False, False, True]  # e.g. waiting for the 5 s unlock rule
    operator = ScriptedOperator(["continue"], polls_before_answer=2)
    leaf = recover_leaf(cell, operator, arm="gripper")
    assert tick_until_done(leaf, cell) == 5  # the answer on tick 3, then 3 recover() calls
    assert leaf.status == Status.SUCCESS
    assert leaf.outcome.reason == "gripper arm recovered from: protective stop"
    assert leaf.outcome.evidence["recovery_time"] == pytest.approx(0.2)
    assert leaf.outcome.evidence["fault_safety_mode"] == 3.0
    assert "The gripper arm stopped: protective stop." in operator.questions[0]
    assert arm.fault() is None and arm.commands.count("recover") == 3
    assert cell.chopstick_arm.commands == []  # the other arm is left alone


def test_abort_or_silence_leaves_the_arm_stopped(cell: FakeCell) -> None:
    cell.chopstick_arm.inject_fault(STOP)
    leaf = recover_leaf(cell, ScriptedOperator(["abort"]))
    tick_until_done(leaf, cell)
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == ("operator scripted chose abort: the chopstick arm stays "
                                   "stopped (protective stop)")
    assert "recover" not in cell.chopstick_arm.commands
    quiet = recover_leaf(cell, ScriptedOperator([None]), timeout="1 s")
    tick_until_done(quiet, cell)
    assert quiet.status == Status.FAILURE
    assert quiet.outcome.reason.startswith("no operator answer within 1.0 s;")
    assert cell.chopstick_arm.fault() is STOP
    unattended = recover_leaf(cell)  # no operator: nobody agrees, nothing is cleared
    tick_until_done(unattended, cell)
    assert unattended.status == Status.FAILURE and cell.chopstick_arm.fault() is STOP


def test_what_software_cannot_clear_fails_with_what_to_do(cell: FakeCell) -> None:
    arm = cell.chopstick_arm
    arm.inject_fault(Fault(FaultKind.EMERGENCY_STOP, "emergency stop", {}))
    arm.recover_steps = [RecoveryError("chopstick: release the e-stop at the pendant")]
    leaf = recover_leaf(cell, ask=False)
    tick_until_done(leaf, cell)
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "cannot recover: chopstick: release the e-stop at the pendant"
    plain = recover_leaf(cell, ask=False)  # an arm without recovery: the interface default
    tick_until_done(plain, cell)
    assert plain.outcome.reason.startswith("cannot recover: chopstick_arm: this arm cannot clear")


def test_gives_up_after_the_recovery_timeout(cell: FakeCell) -> None:
    cell.chopstick_arm.inject_fault(STOP)
    cell.chopstick_arm.recover_steps = [False] * 40
    leaf = recover_leaf(cell, ask=False, recovery_timeout="1 s")
    tick_until_done(leaf, cell)
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "chopstick arm not recovered within 1.0 s (protective stop)"
