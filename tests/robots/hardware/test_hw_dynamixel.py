"""Chopstick hinge: the real dynamixel_sdk against an X-series emulator on a pty."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator

import pytest

from bt_cable.robots.hardware.dynamixel_emulator import (
    DynamixelEmulator,
    add_stuffing,
    crc16,
    remove_stuffing,
)
from bt_cable.robots.hardware.dynamixel_hinge import (
    ADDR_PROFILE_VELOCITY,
    ADDR_TORQUE_ENABLE,
    GOAL_POSITION_ADDR,
    DynamixelError,
    DynamixelHinge,
    HingeConfig,
    speed_to_profile,
)
from bt_cable.robots.interface import FaultKind

TICK = 2 * math.pi / 4096  # [rad]


def _wait_until(predicate: Callable[[], bool], timeout: float = 30.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


@pytest.fixture
def emulator() -> Iterator[DynamixelEmulator]:
    with DynamixelEmulator(dxl_id=3, initial_position=1000) as emu:
        yield emu


@pytest.fixture
def hinge(emulator: DynamixelEmulator) -> Iterator[DynamixelHinge]:
    # The emulator answers from a thread of this process: on a loaded machine a status
    # packet can be late, so allow more tries than a real bus needs (default 3).
    config = HingeConfig(port=emulator.port_name, baudrate=57600, dxl_id=3,
                         zero_position=1000, direction=1, max_angle=math.pi / 2,
                         max_comm_failures=20)
    tool = DynamixelHinge(config)
    tool.connect()
    yield tool
    tool.close()


def test_crc_matches_the_sdk() -> None:
    from dynamixel_sdk import PacketHandler

    handler = PacketHandler(2.0)
    packet = bytes([0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00])
    assert crc16(packet) == handler.updateCRC(0, list(packet), len(packet))
    assert crc16(packet) == 0x151D  # the e-manual example READ packet ends 1D 15
    raw = b"\x03\xff\xff\xfd\x10"
    assert remove_stuffing(add_stuffing(raw)) == raw and add_stuffing(raw) != raw


def test_calibration_maps_angle_to_ticks_both_directions() -> None:
    up = HingeConfig(port="/dev/null", zero_position=1000, direction=1)
    down = HingeConfig(port="/dev/null", zero_position=3000, direction=-1)
    assert up.angle_to_ticks(math.pi / 2) == 2024 and down.angle_to_ticks(math.pi / 2) == 1976
    for cfg in (up, down):
        assert cfg.ticks_to_angle(cfg.angle_to_ticks(0.7)) == pytest.approx(0.7, abs=TICK)
    with pytest.raises(DynamixelError, match=r"outside the servo.s 0\.\.4095"):
        HingeConfig(port="/dev/null", zero_position=100, direction=-1)
    assert speed_to_profile(2 * math.pi) == round(60 / 0.229)
    assert speed_to_profile(1e-6) == 1


def test_connect_enables_torque(emulator: DynamixelEmulator, hinge: DynamixelHinge) -> None:
    assert emulator.read_field(ADDR_TORQUE_ENABLE) == 1
    assert hinge.model_number == 1020
    assert hinge.opening() == pytest.approx(0.0)
    assert hinge.fault() is None


def test_goal_moves_present_position_over_time(emulator: DynamixelEmulator,
                                               hinge: DynamixelHinge) -> None:
    hinge.set_opening(math.radians(60), speed=0.5)
    assert hinge.target_opening() == pytest.approx(math.radians(60))
    assert emulator.read_field(GOAL_POSITION_ADDR) == 1000 + round(4096 / 6)
    assert emulator.read_field(ADDR_PROFILE_VELOCITY) == speed_to_profile(0.5)
    first = hinge.opening()
    assert first < math.radians(59)  # 0.5 rad/s: about 2 s to get there
    assert _wait_until(lambda: hinge.opening() > first + 0.05), hinge.link_fault()
    assert _wait_until(lambda: abs(hinge.opening() - math.radians(60)) <= TICK), \
        hinge.link_fault()
    assert _wait_until(lambda: not hinge.is_moving()), hinge.link_fault()
    hinge.set_opening(0.0, speed=3.0)
    assert _wait_until(lambda: abs(hinge.opening()) <= TICK), hinge.link_fault()


def test_out_of_range_commands_are_errors(hinge: DynamixelHinge) -> None:
    with pytest.raises(DynamixelError, match=r"opening must be in \[0.000, 1.571\] rad"):
        hinge.set_opening(2.0, speed=1.0)
    with pytest.raises(DynamixelError, match="opening speed"):
        hinge.set_opening(0.5, speed=0.0)


def test_hardware_error_is_a_fault(emulator: DynamixelEmulator, hinge: DynamixelHinge) -> None:
    emulator.set_hardware_error(1 << 5)
    fault = hinge.fault()
    assert fault is not None and "overload" in fault.reason
    assert fault.evidence["hardware_error"] == 32.0
    assert emulator.read_field(ADDR_TORQUE_ENABLE) == 0


def test_no_reply_is_a_timeout_fault(emulator: DynamixelEmulator,
                                     hinge: DynamixelHinge) -> None:
    hinge.set_opening(0.3, speed=1.0)
    last = hinge.opening()
    emulator.silent = True
    assert hinge.opening() == last  # the last measurement, no exception
    fault = hinge.fault()
    assert fault is not None and "timeout" in fault.reason.lower()
    assert emulator.port_name in fault.reason and "#3" in fault.reason
    emulator.silent = False
    assert hinge.fault() is fault  # latched until connect()
    hinge.connect()
    assert hinge.fault() is None


def test_wrong_id_or_port_is_an_error(emulator: DynamixelEmulator) -> None:
    tool = DynamixelHinge(HingeConfig(port=emulator.port_name, baudrate=57600, dxl_id=9,
                                      max_comm_failures=1))
    with pytest.raises(DynamixelError, match="no Dynamixel answers as ID 9"):
        tool.connect()
    with pytest.raises(DynamixelError, match="cannot open the hinge servo port"):
        DynamixelHinge(HingeConfig(port="/dev/does-not-exist")).connect()


# A status packet does not say which instruction it answers: one that comes after the
# client's timeout must not be read as the answer to the instruction after it.

def test_a_late_position_is_not_read_as_the_hardware_error(emulator: DynamixelEmulator,
                                                           hinge: DynamixelHinge) -> None:
    # Two answers in a row come late: the present position read and its first retry.
    emulator.answer_late(2)
    assert hinge.opening() == pytest.approx(0.0)
    # The next read (1 byte at address 70) would get the retry's 4-byte position, whose
    # low byte (1000 = 0x3E8) reads as encoder error and overload.
    assert hinge.fault() is None
    assert hinge.link_fault() is None
    assert emulator.late_sent == 2
    assert hinge.discarded_answers == 2


def test_a_late_write_ack_is_not_read_as_a_position(emulator: DynamixelEmulator,
                                                    hinge: DynamixelHinge) -> None:
    # The profile velocity write, its retry and the goal write are answered late: the
    # goal's empty acknowledgement would come as the answer to the position read.
    emulator.answer_late(3)
    hinge.set_opening(0.4, speed=3.0)
    assert emulator.read_field(GOAL_POSITION_ADDR) == 1000 + round(0.4 / TICK)
    assert _wait_until(lambda: abs(hinge.opening() - 0.4) <= TICK), hinge.link_fault()
    assert hinge.fault() is None
    assert emulator.late_sent == 3


def test_answers_always_late_are_a_lost_link_not_values(emulator: DynamixelEmulator,
                                                        hinge: DynamixelHinge) -> None:
    hinge.set_opening(0.3, speed=3.0)
    assert _wait_until(lambda: abs(hinge.opening() - 0.3) <= TICK), hinge.link_fault()
    emulator.answer_late(10_000)
    assert hinge.opening() == pytest.approx(0.3, abs=TICK)  # the last measurement
    fault = hinge.fault()
    assert fault is not None and fault.kind is FaultKind.LOST_LINK, fault
    assert "out of step" in fault.reason and "#3" in fault.reason
    emulator.answer_late(0)
    hinge.connect()  # close() takes the answer still held back, as it ignores its own
    assert hinge.fault() is None
    assert hinge.opening() == pytest.approx(0.3, abs=TICK)


def test_a_late_ack_of_close_is_not_the_next_ping(emulator: DynamixelEmulator,
                                                  hinge: DynamixelHinge) -> None:
    # close()'s torque-off acknowledgement comes after the port was reopened, while
    # connect()'s ping waits: its CRC bytes would read as the model number.
    emulator.answer_late(1)
    hinge.close()
    hinge.connect()
    assert hinge.model_number == 1020
    assert emulator.late_sent == 1 and hinge.discarded_answers >= 1
    assert emulator.read_field(ADDR_TORQUE_ENABLE) == 1
    assert hinge.fault() is None
