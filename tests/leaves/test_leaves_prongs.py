"""Open and Close against the fake chopstick hinge."""

from __future__ import annotations

import math

import pytest
from fake_cell import FakeCell, run_leaf

from bt_cable.leaf import Status
from bt_cable.leaves import Close, Open
from bt_cable.robots.interface import Fault, FaultKind


def test_open_reaches_the_angle_at_the_servo_speed(cell: FakeCell, make) -> None:
    leaf = make(Open, angle="40 deg", speed="20 deg/s")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert math.degrees(cell.chopstick.opening()) == pytest.approx(40.0, abs=0.5)
    assert cell.clock.now() == pytest.approx(2.0, abs=0.05)
    assert cell.chopstick.commands == [(pytest.approx(math.radians(40.0)),
                                        pytest.approx(math.radians(20.0)))]


def test_close_returns_to_zero(cell: FakeCell, make) -> None:
    cell.chopstick._opening = math.radians(30.0)
    assert run_leaf(make(Close), cell) == Status.SUCCESS
    assert math.degrees(cell.chopstick.opening()) < 0.5


def test_open_blocked_by_cables_stalls_with_the_angle_reached(cell: FakeCell, make) -> None:
    cell.chopstick.resist_at = math.radians(22.0)
    leaf = make(Open, angle="40 deg")
    assert run_leaf(leaf, cell) == Status.FAILURE
    assert leaf.outcome.reason == "Open stalled at 22.0 deg of 40.0 deg"
    assert leaf.outcome.evidence["opening"] == pytest.approx(math.radians(22.0))
    # halted where it stands: the command now holds the measured opening
    assert cell.chopstick.target_opening() == pytest.approx(math.radians(22.0))


def test_open_held_just_short_by_cables_counts_as_open(cell: FakeCell, make) -> None:
    cell.chopstick.resist_at = math.radians(38.9)
    leaf = make(Open, angle="40 deg")
    assert run_leaf(leaf, cell) == Status.SUCCESS
    assert leaf.outcome.reason == "prongs at 38.9 deg (held 1.1 deg short by contact)"


def test_open_servo_fault(cell: FakeCell, make) -> None:
    leaf = make(Open)
    leaf.tick_once()
    cell.advance(0.1)
    cell.chopstick.inject_fault(Fault(FaultKind.DEVICE_ERROR, "servo overload", {"current": 1.8}))
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "Open stopped by chopstick fault at 6.0 deg of 40.0 deg: " \
        "servo overload"
    assert leaf.outcome.evidence["fault_current"] == 1.8


def test_open_halt_holds_the_current_opening(cell: FakeCell, make) -> None:
    leaf = make(Open, angle="60 deg")
    for _ in range(30):
        leaf.tick_once()
        cell.advance(0.01)
    leaf.stop(Status.INVALID)
    held = cell.chopstick.opening()
    cell.advance(1.0)
    assert cell.chopstick.opening() == pytest.approx(held)
    assert 10.0 < math.degrees(held) < 30.0


def test_open_angle_out_of_range_is_rejected() -> None:
    from bt_cable.errors import ParameterError

    with pytest.raises(ParameterError, match="above the maximum"):
        Open("Open", {"angle": "120 deg"})


def test_a_finished_open_reset_later_does_not_hold_the_hinge(cell: FakeCell, make) -> None:
    first = make(Open, angle="10 deg")
    assert run_leaf(first, cell) == Status.SUCCESS
    second = make(Open, angle="50 deg")
    second.tick_once()
    first.stop(Status.INVALID)
    assert cell.chopstick.target_opening() == pytest.approx(math.radians(50.0))
