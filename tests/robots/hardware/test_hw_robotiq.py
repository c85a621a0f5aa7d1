"""Robotiq 2F-85 driver against the loopback URCap server on 127.0.0.1 (real sockets)."""

from __future__ import annotations

import socket
import time
from collections.abc import Callable, Iterator

import pytest

from bt_cable.robots.hardware.robotiq import (
    OBJ_CONTACT_CLOSING,
    RobotiqConfig,
    RobotiqError,
    RobotiqGripper,
)
from bt_cable.robots.hardware.robotiq_server import RobotiqServer

XCVR_WIDTH = 0.0184  # a QSFP module held across its width [m]


def _wait_until(predicate: Callable[[], bool], timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return predicate()


@pytest.fixture
def server() -> Iterator[RobotiqServer]:
    with RobotiqServer(object_width=XCVR_WIDTH) as srv:
        yield srv


@pytest.fixture
def gripper(server: RobotiqServer) -> Iterator[RobotiqGripper]:
    grip = RobotiqGripper(RobotiqConfig("127.0.0.1", server.port, timeout=2.0, speed=0.03))
    grip.connect()
    yield grip
    grip.close()


def test_width_position_mapping_round_trips() -> None:
    cfg = RobotiqConfig("127.0.0.1")
    assert cfg.width_to_position(0.085) == 0 and cfg.width_to_position(0.0) == 255
    assert cfg.width_to_position(0.2) == 0 and cfg.width_to_position(-1.0) == 255
    for pos in (0, 17, 128, 200, 255):
        assert cfg.width_to_position(cfg.position_to_width(pos)) == pos
    assert cfg.position_to_width(128) == pytest.approx(0.085 * 127 / 255)
    assert cfg.force_to_register(20.0) == 0 and cfg.force_to_register(235.0) == 255
    assert cfg.force_to_register(1000.0) == 255
    calibrated = RobotiqConfig("127.0.0.1", open_position=3, closed_position=230)
    assert calibrated.position_to_width(3) == pytest.approx(0.085)
    assert calibrated.position_to_width(230) == 0.0


def test_config_rejects_bad_values() -> None:
    with pytest.raises(RobotiqError, match=r"open_position < closed_position"):
        RobotiqConfig("127.0.0.1", open_position=200, closed_position=100)
    with pytest.raises(RobotiqError, match=r"port must be in 1\.\.65535"):
        RobotiqConfig("127.0.0.1", port=70000)


def test_connect_activates_and_enables_motion(server: RobotiqServer,
                                              gripper: RobotiqGripper) -> None:
    assert "SET ACT 1" in server.commands and "SET GTO 1" in server.commands
    assert server.commands.index("SET ACT 1") < server.commands.index("SET GTO 1")
    assert gripper.get("STA") == 3
    assert gripper.fault() is None
    assert gripper.width() == pytest.approx(0.085)


def test_grip_closes_onto_the_object_and_release_opens(server: RobotiqServer,
                                                       gripper: RobotiqGripper) -> None:
    gripper.release()
    gripper.grip(force=40.0)
    sent = server.commands[-2]
    assert sent.startswith(f"SET POS 255 SPE {round(255 * 10 / 130)} FOR ")
    assert int(sent.split()[-1]) == round(255 * 20 / 215)
    # Motion takes time (about 2 s at 3 cm/s): right after the command they are still open.
    assert gripper.width() > XCVR_WIDTH + 0.01
    assert _wait_until(gripper.is_holding)
    assert gripper.width() == pytest.approx(XCVR_WIDTH, abs=0.085 / 255)
    assert gripper.get("OBJ") == OBJ_CONTACT_CLOSING
    gripper.release()
    assert server.commands[-2].startswith("SET POS 0 ")
    assert _wait_until(lambda: gripper.width() > 0.084)
    assert not gripper.is_holding()


def test_nothing_to_hold_closes_fully(server: RobotiqServer, gripper: RobotiqGripper) -> None:
    server.object_width = None
    gripper.grip(force=100.0)
    assert _wait_until(lambda: gripper.width() < 1e-3)
    assert not gripper.is_holding()


def test_gripper_fault_code_is_reported(server: RobotiqServer,
                                        gripper: RobotiqGripper) -> None:
    server.inject_fault(0x0E)
    fault = gripper.fault()
    assert fault is not None and "0x0e" in fault.reason and "overcurrent" in fault.reason
    assert fault.evidence["flt"] == 14.0
    server.inject_fault(0)
    assert gripper.fault() is None


def test_dropped_connection_becomes_a_fault(server: RobotiqServer,
                                            gripper: RobotiqGripper) -> None:
    server.drop_connections()
    width = gripper.width()  # the last known value, not an exception
    assert width == pytest.approx(0.085)
    fault = gripper.fault()
    assert fault is not None and "gripper link" in fault.reason
    assert f"127.0.0.1:{server.port}" in fault.reason
    gripper.grip(force=50.0)  # ignored while faulted, no exception
    assert gripper.fault() is fault


def test_silent_server_times_out_into_a_fault(server: RobotiqServer) -> None:
    grip = RobotiqGripper(RobotiqConfig("127.0.0.1", server.port, timeout=0.3))
    grip.connect()
    try:
        server.silent = True
        assert not grip.is_holding()
        fault = grip.fault()
        assert fault is not None and "did not answer" in fault.reason
    finally:
        grip.close()


def test_connect_errors_name_the_address() -> None:
    with socket.socket() as probe:  # a port nothing listens on
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    grip = RobotiqGripper(RobotiqConfig("127.0.0.1", port, timeout=0.5))
    with pytest.raises(RobotiqError, match=rf"127\.0\.0\.1:{port}.*URCap"):
        grip.connect()


def test_activation_timeout_is_an_error() -> None:
    with RobotiqServer(activation_time=60.0) as srv:
        grip = RobotiqGripper(RobotiqConfig("127.0.0.1", srv.port, activation_timeout=0.2))
        with pytest.raises(RobotiqError, match=r"did not activate within 0.2 s \(STA 1"):
            grip.connect()
