"""The FakeCell test double itself: motion at commanded speed, twists, wall, faults."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fake_cell import FakeCell

from bt_cable.errors import BackendError
from bt_cable.robots.interface import Fault, FaultKind, MotionState


def test_pose_move_at_the_commanded_speed(cell: FakeCell) -> None:
    arm = cell.chopstick_arm
    target = arm.tool_pose().translated_local([0.0, 0.0, 0.05])
    arm.move_tool(target, linear_speed=0.02, angular_speed=1.0)
    cell.advance(1.0)
    assert arm.motion_state() is MotionState.MOVING
    assert arm.tool_pose().error_to(target)[0] == pytest.approx(0.03)
    cell.advance(1.5)
    assert arm.motion_state() is MotionState.REACHED and arm.tool_pose() == target


def test_twist_integration_in_the_tool_frame(cell: FakeCell) -> None:
    arm = cell.gripper_arm
    start = arm.tool_pose()
    arm.servo_twist(np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.5]))
    for _ in range(10):
        cell.advance(0.1)
    moved = start.inverse() @ arm.tool_pose()
    np.testing.assert_allclose(moved.translation, [0.0, 0.0, 0.01], atol=1e-12)
    assert moved.rotation[0, 0] == pytest.approx(math.cos(0.5))


def test_wall_face_hole_and_block(cell: FakeCell) -> None:
    wall = cell.wall
    cell.place_gripper_tip(5e-3, 0.0, 1e-3)  # on the face, 1 mm in
    assert cell.gripper_arm.wrench_tool()[2] == pytest.approx(-5.0)
    cell.place_gripper_tip(0.0, 0.0, 0.01)  # inside the opening
    assert np.allclose(cell.gripper_arm.wrench_tool(), 0.0)
    cell.place_gripper_tip(0.5e-3, 0.0, 0.01)  # against the side wall
    assert cell.gripper_arm.wrench_tool()[0] == pytest.approx(-wall.lateral_stiffness * 0.2e-3)
    wall.blocked_at = 0.005
    assert cell.gripper_arm.wrench_tool()[2] == pytest.approx(-wall.stiffness * 0.005)


def test_faults_and_bad_commands(cell: FakeCell) -> None:
    arm = cell.chopstick_arm
    arm.inject_fault(Fault(FaultKind.PROTECTIVE_STOP, "protective stop"))
    arm.move_tool(arm.tool_pose().translated_local([0, 0, 0.1]), linear_speed=0.1,
                  angular_speed=1.0)
    cell.advance(1.0)
    assert arm.motion_state() is MotionState.FAULT
    with pytest.raises(BackendError, match="speeds must be > 0"):
        arm.move_tool(arm.tool_pose(), linear_speed=0.0, angular_speed=1.0)
    with pytest.raises(BackendError, match="6 finite values"):
        arm.servo_twist(np.zeros(3))
    with pytest.raises(BackendError, match="dt > 0"):
        cell.advance(0.0)
    cell.safe_stop()
    cell.safe_stop()
    assert cell.safe_stops == 2
