"""Chopstick arm primitives against the kinematic FakeCell: success, failures, halt, limits."""

from __future__ import annotations

import math

import numpy as np
import pytest
from fake_cell import FakeCell, run_leaf

from bt_cable.leaf import Status
from bt_cable.leaves import Comb, Insert, MoveToPort, Rotate, Withdraw
from bt_cable.robots.interface import Fault, FaultKind, MotionState


def port_coords(cell: FakeCell) -> np.ndarray:
    return cell.port_pose.inverse().apply(cell.chopstick_arm.tool_pose().translation)


def at_pre_insert(cell: FakeCell, standoff: float = 0.14) -> None:
    cell.place_chopstick_tip(0.0, 0.0, -standoff)


def test_move_to_port_aligns_the_tool_with_the_port(cell: FakeCell, make) -> None:
    leaf = make(MoveToPort, standoff="10 cm", lateral="1 cm", vertical="-2 cm",  # 2 cm up
                tilt="0 deg", aim_distance="0 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    pose = cell.chopstick_arm.tool_pose()
    np.testing.assert_allclose(port_coords(cell), [0.01, -0.02, -0.10], atol=1e-4)
    np.testing.assert_allclose(pose.rotation[:, 2], cell.port_pose.rotation[:, 2], atol=1e-3)
    assert leaf.outcome.reason == "at the pre-insert pose 10.0 cm before the aim point"


def test_move_to_port_roll_turns_the_prongs(cell: FakeCell, make) -> None:
    assert run_leaf(make(MoveToPort, roll="90 deg", tilt="0 deg"), cell) == Status.SUCCESS
    x_tool = cell.chopstick_arm.tool_pose().rotation[:, 0]
    np.testing.assert_allclose(x_tool, cell.port_pose.rotation[:, 1], atol=1e-3)


def test_move_to_port_tilt_aims_at_the_port_from_the_side(cell: FakeCell, make) -> None:
    leaf = make(MoveToPort, standoff="10 cm", tilt="30 deg", aim_distance="7 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    pose = cell.chopstick_arm.tool_pose()
    port = cell.port_pose
    axis_port = port.rotation.T @ pose.rotation[:, 2]
    np.testing.assert_allclose(axis_port, [0.5, 0.0, np.sqrt(3) / 2], atol=1e-3)
    # The tip is 10 cm from the aim point (7 cm before the port) along that axis, on the
    # port -x side.
    np.testing.assert_allclose(port_coords(cell), [0.0, 0.0, -0.07] - 0.10 * axis_port,
                               atol=1e-4)


def test_insert_moves_along_the_tool_axis_by_depth(cell: FakeCell, make) -> None:
    at_pre_insert(cell)
    leaf = make(Insert, depth="6 cm", speed="3 cm/s", face_clearance="1 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    np.testing.assert_allclose(port_coords(cell), [0.0, 0.0, -0.08], atol=1e-4)
    assert leaf.outcome.evidence["depth"] == pytest.approx(0.06, abs=1e-4)
    assert leaf.outcome.reason == "inserted 6.0 cm"
    assert cell.clock.now() == pytest.approx(2.0, abs=0.05)  # 6 cm at 3 cm/s


def test_insert_refuses_open_prongs(cell: FakeCell, make) -> None:
    at_pre_insert(cell)
    cell.chopstick._opening = math.radians(20.0)
    leaf = make(Insert)
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason.startswith("Insert needs closed prongs; opening is 20.0 deg")
    assert leaf.outcome.evidence["opening"] == pytest.approx(math.radians(20.0))
    assert cell.chopstick_arm.commands == []


def test_insert_refuses_to_reach_the_switch_face(cell: FakeCell, make) -> None:
    at_pre_insert(cell, standoff=0.05)
    leaf = make(Insert, depth="8 cm", face_clearance="1 cm")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == ("Insert of 8.0 cm would bring the tip to -3.0 cm before the "
                                   "port plane (keep at least 1.0 cm)")
    assert cell.chopstick_arm.commands == []


def test_insert_held_within_2_mm_of_its_depth_counts_as_done(cell: FakeCell,
                                                              make) -> None:
    at_pre_insert(cell)
    cell.chopstick_arm.inject_stall(after=0.0785)
    leaf = make(Insert, depth="8 cm", face_clearance="1 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert leaf.outcome.reason == "inserted 7.8 cm (held 0.2 cm short by contact)"
    assert cell.chopstick_arm.commands[-1] == "stop"


def test_insert_stall_reports_the_depth_reached(cell: FakeCell, make) -> None:
    at_pre_insert(cell)
    cell.chopstick_arm.inject_stall(after=0.031)
    leaf = make(Insert, depth="8 cm", face_clearance="1 cm")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "Insert stalled at 3.1 cm of 8.0 cm"
    ev = leaf.outcome.evidence
    assert ev["depth"] == pytest.approx(0.031, abs=1e-4)
    assert ev["goal"] == pytest.approx(0.08)
    assert {"force_z", "force_lateral", "off_axis", "elapsed"} <= set(ev)
    assert cell.chopstick_arm.commands[-1] == "stop"
    # stalled at t ~ 1.55 s, detected one stall window later
    assert cell.clock.now() == pytest.approx(1.55 + 1.0, abs=0.05)


def test_insert_time_limit_on_the_backend_clock(cell: FakeCell, make) -> None:
    at_pre_insert(cell)
    cell.chopstick_arm.speed_scale = 0.3  # slow but progressing: no stall
    leaf = make(Insert, depth="8 cm", speed="2 cm/s", face_clearance="1 cm")
    assert run_leaf(leaf, cell) == Status.FAILURE
    limit = 1.5 * 0.08 / 0.02 + 2.0
    assert leaf.outcome.evidence["time_limit"] == pytest.approx(limit)
    assert cell.clock.now() == pytest.approx(limit, abs=0.02)
    assert leaf.outcome.reason.startswith("Insert timed out at 4.8 cm of 8.0 cm after 8.0 s")
    assert cell.chopstick_arm.motion_state() is MotionState.IDLE


def test_insert_arm_fault_is_reported_with_its_evidence(cell: FakeCell, make) -> None:
    at_pre_insert(cell)
    leaf = make(Insert)
    for _ in range(50):
        leaf.tick_once()
        cell.advance(0.01)
    cell.chopstick_arm.inject_fault(Fault(FaultKind.PROTECTIVE_STOP, "protective stop",
                                          {"joint": 3.0}))
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason.startswith("Insert stopped by chopstick_arm fault at 1.0 cm of")
    assert leaf.outcome.reason.endswith("protective stop")
    assert leaf.outcome.evidence["fault_joint"] == 3.0


def test_insert_cannot_start_on_a_faulted_arm(cell: FakeCell, make) -> None:
    cell.chopstick_arm.inject_fault(Fault(FaultKind.LOST_LINK, "lost link"))
    leaf = make(Insert)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "Insert cannot start: chopstick_arm fault: lost link"


@pytest.mark.parametrize(("direction", "expected"), [
    ("left", [-0.04, 0.0]), ("right", [0.04, 0.0]), ("up", [0.0, -0.04]), ("down", [0.0, 0.04]),
])
def test_comb_moves_laterally_in_the_port_plane(cell: FakeCell, make, direction: str,
                                                 expected: list[float]) -> None:
    cell.place_chopstick_tip(0.0, 0.0, -0.04)
    leaf = make(Comb, length="4 cm", direction=direction)
    assert run_leaf(leaf, cell) == Status.SUCCESS
    np.testing.assert_allclose(port_coords(cell), [*expected, -0.04], atol=1e-4)
    assert leaf.outcome.reason == f"combed 4.0 cm {direction}"


def test_comb_held_back_fails_by_default_and_reports_its_travel(cell: FakeCell,
                                                                  make) -> None:
    cell.place_chopstick_tip(0.0, 0.0, -0.04)
    cell.chopstick_arm.inject_stall(after=0.021)
    leaf = make(Comb, length="5 cm", direction="left")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "Comb stalled at 2.1 cm of 5.0 cm"
    assert leaf.outcome.evidence["travel"] == pytest.approx(0.021, abs=1e-4)


def test_comb_held_back_past_min_travel_succeeds_saying_how_far(cell: FakeCell,
                                                                make) -> None:
    cell.place_chopstick_tip(0.0, 0.0, -0.04)
    cell.chopstick_arm.inject_stall(after=0.042)
    leaf = make(Comb, length="5 cm", direction="left", min_travel="4 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert leaf.outcome.reason == "combed 4.2 cm left (held 0.8 cm short by contact)"
    assert leaf.outcome.evidence["travel"] == pytest.approx(0.042, abs=1e-4)


def test_comb_held_back_short_of_min_travel_fails(cell: FakeCell, make) -> None:
    cell.place_chopstick_tip(0.0, 0.0, -0.04)
    cell.chopstick_arm.inject_stall(after=0.035)
    leaf = make(Comb, length="5 cm", direction="left", min_travel="4 cm")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "Comb stalled at 3.5 cm of 5.0 cm"


def test_comb_keeps_the_tool_orientation(cell: FakeCell, make) -> None:
    cell.place_chopstick_tip(0.0, 0.0, -0.04)
    cell.chopstick_arm.set_pose(cell.chopstick_arm.tool_pose().rotated_local([0, 0, 1], 0.7))
    before = cell.chopstick_arm.tool_pose().rotation
    assert run_leaf(make(Comb), cell) == Status.SUCCESS
    np.testing.assert_allclose(cell.chopstick_arm.tool_pose().rotation, before, atol=1e-9)


@pytest.mark.parametrize("angle_deg", [90.0, -45.0])
def test_rotate_turns_about_the_tool_axis_in_place(cell: FakeCell, make,
                                                   angle_deg: float) -> None:
    at_pre_insert(cell)
    start = cell.chopstick_arm.tool_pose()
    leaf = make(Rotate, angle=f"{angle_deg} deg", speed="45 deg/s")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    pose = cell.chopstick_arm.tool_pose()
    np.testing.assert_allclose(pose.translation, start.translation, atol=1e-9)
    np.testing.assert_allclose(pose.rotation[:, 2], start.rotation[:, 2], atol=1e-9)
    assert leaf.outcome.evidence["angle"] == pytest.approx(math.radians(angle_deg), abs=1e-3)
    assert cell.clock.now() == pytest.approx(abs(angle_deg) / 45.0, abs=0.05)


def test_rotate_stall_is_reported_in_degrees(cell: FakeCell, make) -> None:
    at_pre_insert(cell)
    leaf = make(Rotate, angle="90 deg")
    for _ in range(100):  # 1 s at 30 deg/s
        leaf.tick_once()
        cell.advance(0.01)
    cell.chopstick_arm.speed_scale = 0.0  # cables hold the tool
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "Rotate stalled at 30.0 deg of 90.0 deg"


def test_withdraw_backs_out_along_minus_z(cell: FakeCell, make) -> None:
    cell.place_chopstick_tip(0.01, 0.0, -0.04)
    leaf = make(Withdraw, distance="10 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    np.testing.assert_allclose(port_coords(cell), [0.01, 0.0, -0.14], atol=1e-4)


@pytest.mark.parametrize("cls", [MoveToPort, Insert, Rotate, Comb, Withdraw])
def test_halt_on_interruption_stops_the_arm(cell: FakeCell, make, cls: type) -> None:
    if cls is not MoveToPort:
        at_pre_insert(cell)
    leaf = make(cls)
    for _ in range(20):
        leaf.tick_once()
        cell.advance(0.01)
    assert leaf.status == Status.RUNNING
    leaf.stop(Status.INVALID)
    assert cell.chopstick_arm.commands[-1] == "stop"
    assert cell.chopstick_arm.motion_state() is MotionState.IDLE
    pose = cell.chopstick_arm.tool_pose()
    cell.advance(0.5)
    assert cell.chopstick_arm.tool_pose() == pose


def test_params_are_reread_on_each_activation(cell: FakeCell, make) -> None:
    """Retry `vary` sets overrides between activations; the next one must use them."""
    cell.place_chopstick_tip(0.0, 0.0, -0.04)
    leaf = make(Comb, length="2 cm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    leaf.set_overrides({"length": 0.05})
    assert run_leaf(leaf, cell) == Status.SUCCESS
    np.testing.assert_allclose(port_coords(cell), [-0.07, 0.0, -0.04], atol=1e-4)


@pytest.mark.parametrize("cls", [Insert, Withdraw])
def test_a_finished_leaf_reset_later_leaves_the_next_command_alone(cell: FakeCell, make,
                                                                    cls: type) -> None:
    """py_trees sends INVALID to finished children when a parent resets; no stop then."""
    at_pre_insert(cell)
    done = make(cls, depth="2 cm") if cls is Insert else make(cls, distance="2 cm")
    assert run_leaf(done, cell) == Status.SUCCESS
    follower = make(Comb)
    follower.tick_once()
    done.stop(Status.INVALID)
    assert cell.chopstick_arm.commands[-1] == "move_tool"
    assert cell.chopstick_arm.motion_state() is MotionState.MOVING
