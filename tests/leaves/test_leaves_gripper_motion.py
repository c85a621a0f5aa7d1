"""Gripper arm moves: pre-insert pose, camera view, retract, release."""

from __future__ import annotations

import numpy as np
import pytest
from fake_cell import FakeCell, run_leaf

from bt_cable.leaf import Status
from bt_cable.leaves import MoveToPreInsert, ReleaseTransceiver, RetractGripper, ViewPort
from bt_cable.robots.interface import Fault, FaultKind


def test_move_to_pre_insert_places_the_tip_in_front_of_the_port(cell: FakeCell, make) -> None:
    leaf = make(MoveToPreInsert, standoff="2 cm", lateral="-1 mm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    pose = cell.gripper_arm.tool_pose()
    np.testing.assert_allclose(cell.port_pose.inverse().apply(pose.translation),
                               [-0.001, 0.0, -0.02], atol=1e-4)
    np.testing.assert_allclose(pose.rotation, cell.port_pose.rotation, atol=1e-3)


def test_view_port_puts_the_camera_on_the_port_axis(cell: FakeCell, make) -> None:
    leaf = make(ViewPort, distance="12 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    camera = cell.camera.pose_world_camera()
    np.testing.assert_allclose(cell.port_pose.inverse().apply(camera.translation),
                               [0.0, 0.0, -0.12], atol=1e-4)
    np.testing.assert_allclose(camera.rotation[:, 2], cell.port_pose.rotation[:, 2], atol=1e-3)


def test_view_port_fails_when_the_camera_cannot_capture(cell: FakeCell, make) -> None:
    cell.camera.fail_with = "device lost"
    leaf = make(ViewPort)
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "ViewPort cannot locate the camera: capture failed: device lost"
    assert cell.gripper_arm.commands == []


def test_retract_gripper(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, 0.03)
    assert run_leaf(make(RetractGripper, distance="8 cm"), cell) == Status.SUCCESS
    z = cell.port_pose.inverse().apply(cell.gripper_arm.tool_pose().translation)[2]
    assert z == pytest.approx(-0.05, abs=1e-4)


def test_retract_gripper_stalls_when_held(cell: FakeCell, make) -> None:
    cell.gripper_arm.inject_stall(after=0.002)
    leaf = make(RetractGripper, distance="8 cm")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "RetractGripper stalled at 0.2 cm of 8.0 cm"


def test_release_opens_the_fingers(cell: FakeCell, make) -> None:
    leaf = make(ReleaseTransceiver)
    assert cell.gripper.is_holding()
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert not cell.gripper.is_holding()


def test_release_stuck_fingers_time_out(cell: FakeCell, make) -> None:
    cell.gripper.stuck = True
    leaf = make(ReleaseTransceiver, timeout="1 s")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "ReleaseTransceiver: gripper still holding after 1.0 s " \
        "(fingers at 18.5 mm)"
    assert cell.clock.now() == pytest.approx(1.0, abs=0.011)


def test_release_gripper_fault(cell: FakeCell, make) -> None:
    cell.gripper.inject_fault(Fault(FaultKind.LOST_LINK, "no comms"))
    leaf = make(ReleaseTransceiver)
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "ReleaseTransceiver cannot start: gripper fault: no comms"
