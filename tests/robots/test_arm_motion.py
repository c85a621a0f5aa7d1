"""The motion state both arms share: commands, references, motion state, fault latching."""

from __future__ import annotations

import numpy as np
import pytest

from bt_cable.robots.arm_motion import ArmMode, ArmMotion, joint_move_duration, within
from bt_cable.robots.interface import Fault, FaultKind, MotionState
from bt_cable.robots.pose import Pose
from bt_cable.robots.trajectory import JointPath, ToolPath


def test_commands_move_the_state_machine() -> None:
    motion = ArmMotion()
    assert motion.state() is MotionState.IDLE
    start, target = Pose.from_translation([0.5, 0.0, 1.0]), Pose.from_translation([0.6, 0.0, 1.0])
    motion.follow_path(ToolPath.plan(start, target, 0.0, 0.1, 1.0))
    assert motion.mode is ArmMode.PATH and motion.state() is MotionState.MOVING
    motion.reached = True
    assert motion.state() is MotionState.REACHED
    motion.follow_joint_path(JointPath(np.zeros(6), np.ones(6), target, 1.0, 2.0))
    assert motion.state() is MotionState.MOVING  # a new command is not reached yet
    motion.hold()
    assert motion.state() is MotionState.IDLE and motion.path is None
    motion.mode = ArmMode.STOPPING
    assert motion.state() is MotionState.IDLE


def test_the_first_fault_stays_until_cleared() -> None:
    motion = ArmMotion()
    first = Fault(FaultKind.PROTECTIVE_STOP, "protective stop", {"force": 160.0})
    assert motion.latch(first)
    assert not motion.latch(Fault(FaultKind.IK_INFEASIBLE, "IK infeasible"))
    assert motion.fault is first and motion.state() is MotionState.FAULT
    motion.clear_fault()
    assert motion.fault is None and motion.state() is MotionState.IDLE


def test_references_follow_the_mode() -> None:
    motion = ArmMotion()
    here = Pose.from_translation([0.4, 0.1, 1.1])
    assert motion.reference(0.0, lambda: here) is here
    target = Pose.from_translation([0.4, 0.3, 1.1])
    motion.follow_path(ToolPath.plan(here, target, 0.0, 0.1, 1.0))
    end = motion.path.t0 + motion.path.duration if motion.path else 0.0
    np.testing.assert_allclose(motion.reference(end + 1.0, lambda: here).translation,
                               target.translation)
    goal = np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0])
    motion.follow_joint_path(JointPath(np.zeros(6), goal, target, 0.0, 1.0))

    def fk(q: np.ndarray) -> Pose:
        return Pose.from_translation([q[0], 0.0, 0.0])

    assert motion.reference(2.0, lambda: here, fk).translation[0] == pytest.approx(0.1)
    assert motion.reference(2.0, lambda: here) is here  # no FK: the backend's own pose


def test_a_twist_integrates_from_the_reference_it_started_at() -> None:
    motion = ArmMotion()
    start = Pose.from_translation([0.5, 0.0, 1.0])
    motion.follow_twist(np.array([0.1, 0.0, 0.0, 0.0, 0.0, 0.0]), lambda: start)
    assert motion.state() is MotionState.MOVING
    for _ in range(10):
        ref = motion.advance_twist(0.01)
    np.testing.assert_allclose(ref.translation - start.translation,
                               start.rotation @ [0.01, 0.0, 0.0], atol=1e-12)
    # A new twist while twisting goes on from the integrated reference, not from "now".
    motion.follow_twist(np.zeros(6), lambda: start)
    assert motion.twist_ref is ref
    with pytest.raises(ValueError, match="follow_twist first"):
        ArmMotion().advance_twist(0.01)


def test_joint_move_duration_is_set_by_the_slowest_limit() -> None:
    q0, q1 = np.zeros(6), np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])
    kwargs = {"linear_speed": 0.1, "angular_speed": 1.0, "joint_speed": 1.0}
    assert joint_move_duration(0.05, 0.1, q0, q1, **kwargs) == pytest.approx(0.5)  # joints
    assert joint_move_duration(0.2, 0.1, q0, q1, **kwargs) == pytest.approx(2.0)  # the TCP
    assert joint_move_duration(0.05, 0.1, q0, q1, other=(3.0,), **kwargs) == 3.0
    assert within(Pose.from_translation([0.0, 0.0, 0.0005]), Pose.identity(), (1e-3, 0.01))
    assert not within(Pose.from_translation([0.0, 0.0, 0.002]), Pose.identity(), (1e-3, 0.01))
