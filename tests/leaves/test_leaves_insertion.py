"""The force-guided insertion states against the FakeCell port wall (contact, offset, jam)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import py_trees
import pytest
from fake_cell import FakeCell, run_leaf

from bt_cable.errors import ParameterError, TreeFileError
from bt_cable.language import load_tree
from bt_cable.leaf import Status
from bt_cable.leaves import (
    Align,
    Approach,
    InsertTransceiver,
    MoveToPreInsert,
    Search,
)
from bt_cable.robots.interface import Fault, FaultKind, MotionState

K_WALL = 5000.0  # FakeCell wall stiffness [N/m]


def tip(cell: FakeCell) -> np.ndarray:
    return cell.port_pose.inverse().apply(cell.gripper_arm.tool_pose().translation)


def pressed_on_face(cell: FakeCell, x: float = 0.0, y: float = 0.0,
                    force: float = 5.0) -> None:
    cell.place_gripper_tip(x, y, force / K_WALL)


# -- Approach ---------------------------------------------------------------------------
def test_approach_stops_at_the_contact_force(cell: FakeCell, make) -> None:
    cell.wall.offset = (3e-3, 0.0)  # face, not opening, in front of the tip
    cell.place_gripper_tip(0.0, 0.0, -0.01)
    leaf = make(Approach, speed="5 mm/s", contact_force="5 N")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    ev = leaf.outcome.evidence
    assert -ev["force_z"] >= 5.0
    # 1 cm + 5 N / k, plus up to a tick or two at 5 mm/s for the wrench filter's lag.
    assert 0.011 <= ev["contact_travel"] <= 0.011 + 3e-4
    assert cell.gripper_arm.commands[-1] == "stop"
    assert leaf.outcome.reason.startswith("contact after 1.1 cm, |Fz| 5.")


def test_approach_without_contact_fails_after_max_travel(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, -0.03)
    leaf = make(Approach, max_travel="1 cm", speed="1 cm/s")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "Approach found no contact within 1.0 cm (peak |Fz| 0.0 N " \
        "of 5.0 N)"
    assert leaf.outcome.evidence["travel"] == pytest.approx(0.01, abs=2e-4)


def test_approach_that_goes_straight_into_the_opening_succeeds(cell: FakeCell,
                                                              make) -> None:
    cell.place_gripper_tip(0.0, 0.0, -0.01)  # on the axis: no face in front of the tip
    leaf = make(Approach, speed="5 mm/s", entry_depth="2 mm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert leaf.outcome.reason.startswith("went straight into the opening: 2.")
    assert tip(cell)[2] == pytest.approx(0.002, abs=2e-4)
    search = make(Search)  # nothing left to search for
    assert run_leaf(search, cell) == Status.SUCCESS
    assert search.outcome.reason.startswith("already in the opening")


def test_approach_time_limit(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, -0.03)
    cell.gripper_arm.speed_scale = 0.2
    leaf = make(Approach, max_travel="2 cm", speed="1 cm/s")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason.startswith("Approach timed out after 5.0 s at 1.0 cm of 2.0 cm")
    assert leaf.outcome.evidence["time_limit"] == pytest.approx(1.5 * 2.0 + 2.0)


def test_approach_streams_one_twist_per_tick_without_blocking(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, -0.01)
    leaf = make(Approach, speed="5 mm/s")
    before = cell.gripper_arm.tool_pose()
    leaf.tick_once()
    assert leaf.status == Status.RUNNING
    assert cell.clock.now() == 0.0 and cell.advance_calls == 0
    assert cell.gripper_arm.tool_pose() == before
    assert cell.gripper_arm.commands == ["servo_twist"]
    np.testing.assert_allclose(cell.gripper_arm.last_twist, [0, 0, 0.005, 0, 0, 0])
    leaf.tick_once()
    assert cell.gripper_arm.commands == ["servo_twist", "servo_twist"]


# -- Search -----------------------------------------------------------------------------
@pytest.mark.parametrize("pattern", ["spiral", "raster"])
def test_search_finds_an_offset_opening(cell: FakeCell, make, pattern: str) -> None:
    offset = (1.6e-3, -1.1e-3)
    cell.wall.offset = offset
    pressed_on_face(cell)
    leaf = make(Search, pattern=pattern, step="0.5 mm", radius="3 mm", speed="5 mm/s")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    ev = leaf.outcome.evidence
    found = np.array([ev["offset_x"], ev["offset_y"]])
    assert np.all(np.abs(found - offset) <= cell.wall.capture + 1e-4)  # tip over the opening
    assert ev["pressing"] < 0.3 * 5.0
    assert cell.gripper_arm.commands[-1] == "stop"


def test_search_holds_the_press_force_while_sweeping(cell: FakeCell, make) -> None:
    cell.wall.offset = (2.5e-3, 0.0)
    pressed_on_face(cell, force=2.0)
    leaf = make(Search, radius="3 mm", speed="5 mm/s", press_force="5 N")
    pressing = []
    for _ in range(1500):
        leaf.tick_once()
        if leaf.status != Status.RUNNING:
            break
        cell.advance(0.01)
        pressing.append(-cell.gripper_arm.wrench_tool()[2])
    assert leaf.status == Status.SUCCESS
    drop = next(i for i, f in enumerate(pressing) if i > 100 and f < 3.0)
    settled = np.array(pressing[100:drop - 1])  # after the first second, before the drop
    assert len(settled) > 50 and np.all(np.abs(settled - 5.0) < 0.5)


def test_search_exhausted_reports_the_swept_area(cell: FakeCell, make) -> None:
    cell.wall.offset = (6e-3, 0.0)
    pressed_on_face(cell)
    leaf = make(Search, radius="2 mm", step="0.5 mm", speed="1 cm/s")
    assert run_leaf(leaf, cell) == Status.FAILURE
    reason = leaf.outcome.reason
    assert reason.startswith("Search covered the spiral of radius 2.0 mm (2.5 cm of path) "
                             "without finding the opening: lowest pressing force 5.0 N")
    assert reason.endswith("drop threshold 1.5 N, 0 false drop(s)")
    ev = leaf.outcome.evidence
    assert ev["min_pressing"] > ev["drop_threshold"] == pytest.approx(1.5)
    assert np.hypot(ev["offset_x"], ev["offset_y"]) == pytest.approx(2e-3, abs=3e-4)


def test_search_without_a_face_cannot_press(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, -0.02)
    leaf = make(Search)
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason.startswith("Search could not press: 5.0 mm forward")


def test_search_halt_stops_the_sweep(cell: FakeCell, make) -> None:
    cell.wall.offset = (2.5e-3, 0.0)
    pressed_on_face(cell)
    leaf = make(Search)
    for _ in range(30):
        leaf.tick_once()
        cell.advance(0.01)
    leaf.stop(Status.INVALID)
    assert cell.gripper_arm.commands[-2:] == ["servo_twist", "stop"]
    assert cell.gripper_arm.motion_state() is MotionState.IDLE


# -- Align ------------------------------------------------------------------------------
def test_align_seats_in_the_corner(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, 0.002)  # just inside the opening, centred
    leaf = make(Align, direction="down_left", lateral_force="3 N", speed="1 mm/s")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    x, y, _ = tip(cell)
    assert x < -cell.wall.clearance and y > cell.wall.clearance  # port +y is down
    assert leaf.outcome.evidence["reaction"] >= 3.0
    assert leaf.outcome.reason.startswith("seated down-left after 0.")


def test_align_without_walls_fails_after_max_travel(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, -0.01)
    leaf = make(Align, max_travel="2 mm", press_force="0 N")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "Align pushed 2.0 mm down-left without seating (reaction " \
        "0.0 N of 3.0 N)"


# -- InsertTransceiver ------------------------------------------------------------------
def test_insert_transceiver_reaches_depth_with_lateral_correction(cell: FakeCell,
                                                                  make) -> None:
    cell.place_gripper_tip(0.8e-3, 0.0, 0.001)  # in the opening, 0.5 mm beyond the play
    leaf = make(InsertTransceiver, depth="3 cm", speed="1 cm/s")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    x, _, z = tip(cell)
    assert z == pytest.approx(0.031, abs=2e-4)
    assert abs(x) <= cell.wall.clearance + 0.05e-3  # yielded to the wall
    assert leaf.outcome.reason.startswith("inserted 3.0 cm")


def test_insert_transceiver_without_lateral_gain_stays_pressed_on_the_wall(
        cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.8e-3, 0.0, 0.001)
    leaf = make(InsertTransceiver, depth="1 cm", lateral_gain=0.0)
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert leaf.outcome.evidence["force_lateral"] == pytest.approx(10.0, abs=0.1)


def test_insert_transceiver_jam_in_a_blocked_port(make) -> None:
    cell = FakeCell(port_blocked_at=0.012)
    cell.place_gripper_tip(0.0, 0.0, 0.001)
    leaf = make(InsertTransceiver, robot=cell, depth="4 cm", jam_force="20 N")
    assert run_leaf(leaf, cell) == Status.FAILURE
    reason = leaf.outcome.reason
    assert re.match(r"InsertTransceiver jammed at 1\.5 cm of 4\.0 cm: pressing 2[01]\.\d N "
                    r"above the 20\.0 N jam force for 0\.5 s$", reason), reason
    ev = leaf.outcome.evidence
    assert ev["pressing"] >= 20.0 and ev["depth"] < ev["goal_depth"]
    assert cell.gripper_arm.commands[-1] == "stop"
    # The drive stopped at the jam force: the force never ran away (beyond what the
    # drive covers during the wrench filter's lag).
    assert -cell.gripper_arm.wrench_tool()[2] < 20.0 + K_WALL * 0.005 * 0.06


def test_insert_transceiver_stop_near_the_goal_depth_is_the_end_stop(make) -> None:
    # The "end stop": 1.1 cm ahead of the tip, soft (the drive stops 1.5 cm in).
    cell = FakeCell(port_blocked_at=0.012)
    cell.place_gripper_tip(0.0, 0.0, 0.001)
    leaf = make(InsertTransceiver, robot=cell, depth="1.7 cm", seat_window="3 mm")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert leaf.outcome.reason.startswith("seated at 1.5 cm (end stop within 3.0 mm of 1.7 cm)")
    assert leaf.outcome.evidence["seated"] == 1.0
    # Without the window the same stop is a jam.
    cell = FakeCell(port_blocked_at=0.012)
    cell.place_gripper_tip(0.0, 0.0, 0.001)
    leaf = make(InsertTransceiver, robot=cell, depth="1.7 cm")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason.startswith("InsertTransceiver jammed at 1.5 cm of 1.7 cm")


def test_insert_transceiver_arm_fault(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, 0.001)
    leaf = make(InsertTransceiver)
    leaf.tick_once()
    cell.gripper_arm.inject_fault(Fault(FaultKind.PROTECTIVE_STOP, "protective stop"))
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "InsertTransceiver stopped by gripper_arm fault: " \
        "protective stop"


# -- the whole FSM as a tree --------------------------------------------------------------
def test_insertion_sequence_with_calibration_error(make) -> None:
    cell = FakeCell(port_offset=(1.3e-3, 0.9e-3))
    seq = py_trees.composites.Sequence("Insertion", memory=True, children=[
        make(MoveToPreInsert, robot=cell, standoff="1 cm"),
        make(Approach, robot=cell),
        make(Search, robot=cell, speed="5 mm/s"),
        make(Align, robot=cell),
        make(InsertTransceiver, robot=cell, depth="3 cm", speed="1 cm/s"),
    ])
    assert run_leaf(seq, cell) == Status.SUCCESS
    x, y, z = tip(cell)
    assert z > 0.03
    assert abs(x - 1.3e-3) <= cell.wall.clearance + 0.1e-3
    assert abs(y - 0.9e-3) <= cell.wall.clearance + 0.1e-3


def test_a_finished_state_reset_later_does_not_stop_the_next(cell: FakeCell, make) -> None:
    cell.place_gripper_tip(0.0, 0.0, -0.001)
    first = make(Approach, max_travel="1 mm")
    run_leaf(first, cell)
    second = make(Approach)
    second.tick_once()
    first.stop(Status.INVALID)
    assert cell.gripper_arm.commands[-1] == "servo_twist"


def test_lateral_gain_is_an_admittance_written_and_shown_in_mm_per_s_per_newton() -> None:
    from bt_cable.params import Dimension, parse_quantity
    from bt_cable.recording.nodes import format_value

    param = next(p for p in InsertTransceiver.PARAMS if p.name == "lateral_gain")
    assert param.dimension is Dimension.ADMITTANCE
    assert parse_quantity("0.5 mm/s/N", Dimension.ADMITTANCE) == pytest.approx(5e-4)
    assert format_value(5e-4, param) == "0.5 mm/s/N"
    with pytest.raises(ParameterError, match="unit '%' is a fraction"):
        parse_quantity("5 %", Dimension.ADMITTANCE)


def test_a_sweep_step_wider_than_the_sweep_is_a_located_load_error(tmp_path: Path) -> None:
    # A constraint between two parameters is checked when the file loads, not when the
    # Search starts in the middle of a run.
    path = tmp_path / "search.yaml"
    path.write_text("bt_cable: 1\nroot:\n  Search: {step: 5 mm, radius: 2 mm}\n")
    with pytest.raises(TreeFileError) as caught:
        load_tree(path)
    assert [str(d) for d in caught.value.diagnostics] == [
        f"{path}:3:3: parameters of Search: step 5 mm exceeds the swept width "
        "2 x radius = 4 mm"]
    with pytest.raises(ParameterError, match="exceeds the swept width"):
        Search("Search", {"step": 0.005, "radius": 0.002})
    leaf = Search("Search", {"step": 0.001, "radius": 0.006})
    with pytest.raises(ParameterError, match="exceeds the swept width"):
        leaf.set_overrides({"radius": 0.0002})
