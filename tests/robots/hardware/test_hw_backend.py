"""The hardware cell: devices on loopback (URCap socket, Dynamixel pty), its clock and stops."""

from __future__ import annotations

import contextlib
import math
import re
import shutil
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from device_fixtures import FakeArm, fake_realsense

from bt_cable.backends import BackendOptions
from bt_cable.errors import BackendError
from bt_cable.robots.hardware.backend import (
    HardwareCell,
    WallClock,
    connect_cell,
    create_backend,
)
from bt_cable.robots.hardware.config import CellConfig, parse_cell_config
from bt_cable.robots.hardware.dynamixel_emulator import DynamixelEmulator
from bt_cable.robots.hardware.dynamixel_hinge import ADDR_TORQUE_ENABLE
from bt_cable.robots.hardware.robotiq_server import RobotiqServer
from bt_cable.robots.hardware.safety import SafetyEnvelope
from bt_cable.robots.hardware.ur_arm import UrArmConfig
from bt_cable.robots.interface import Clock, Fault, FaultKind
from bt_cable.robots.pose import Pose

EXAMPLES = Path(__file__).resolve().parents[3] / "examples"


class ManualClock(Clock):
    """A clock that only moves when told (`sleep` moves it)."""

    def __init__(self) -> None:
        self.t = 0.0
        self.sleeps: list[float] = []

    def now(self) -> float:
        return self.t

    def sleep(self, seconds: float) -> None:
        self.sleeps.append(seconds)
        self.t += seconds


#: The servo on a pty answers late when the machine is loaded: tolerate more retries.
SERVO_UNDER_LOAD = "baudrate: 57600\n  max_comm_failures: 50"
#: Arm timing for emulators on a loaded machine (the examples' 20 Hz RTDE watchdog and
#: 0.1 s stale limit are for a real-time controller link; the same as ur_arm_fakes).
ARM_UNDER_LOAD = "\n    stale_timeout: 2 s\n    watchdog_min: 1 Hz\n    command_timeout: 2 s"


def _config(tmp_path: Path, gripper_port: int, servo_port: str) -> CellConfig:
    shutil.copy(EXAMPLES / "segmentation_sim.yaml", tmp_path / "segmentation_sim.yaml")
    text = (EXAMPLES / "cell.yaml").read_text()
    text = text.replace("  host: 192.168.1.102              # the controller running",
                        "  host: 127.0.0.1  #")
    text = text.replace("port: 63352", f"port: {gripper_port}")
    text = text.replace("port: /dev/ttyUSB0", f"port: {servo_port}")
    text = text.replace("baudrate: 1000000", SERVO_UNDER_LOAD)
    text = text.replace("width: 640", "width: 320").replace("height: 480", "height: 240")
    return parse_cell_config(text, tmp_path / "cell.yaml")


@pytest.fixture
def devices() -> Iterator[tuple[RobotiqServer, DynamixelEmulator]]:
    with RobotiqServer(object_width=0.0184) as server, \
            DynamixelEmulator(dxl_id=1, initial_position=2048) as servo:
        yield server, servo


class _Arms:
    def __init__(self) -> None:
        self.made: dict[str, FakeArm] = {}

    def __call__(self, config: UrArmConfig, envelope: SafetyEnvelope, clock: Clock) -> FakeArm:
        assert envelope.limits.max_tcp_speed == pytest.approx(0.25)
        arm = FakeArm(config.name, Pose.from_translation([0.5, -0.2, 0.3]))
        self.made[config.name] = arm
        return arm


def _cell(tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator],
          **kwargs: Any) -> tuple[HardwareCell, _Arms]:
    server, servo = devices
    arms = _Arms()
    image = np.full((240, 320, 3), 40, np.uint8)
    image[100:110, :] = (0, 190, 205)  # an aqua cable across the image
    cell = connect_cell(_config(tmp_path, server.port, servo.port_name), arm_factory=arms,
                        realsense=fake_realsense(image), **kwargs)
    return cell, arms


def _wait_until(predicate: Any, timeout: float = 10.0) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.01)
    return bool(predicate())


def test_an_occupied_port_says_that_its_own_cable_is_counted(
        tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator],
        caplog: pytest.LogCaptureFixture) -> None:
    with caplog.at_level("WARNING", logger="bt_cable.robots.hardware.backend"):
        cell, _ = _cell(tmp_path, devices, port_state="occupied")
    try:
        assert cell.target_port().occupied
        assert "own cable is counted as occlusion" in caplog.text
        assert cell.describe()["own_cable"].startswith("counted as occlusion")
    finally:
        cell.close()


def test_cell_assembles_every_device(tmp_path: Path,
                                     devices: tuple[RobotiqServer, DynamixelEmulator]) -> None:
    server, servo = devices
    cell, arms = _cell(tmp_path, devices)
    try:
        assert set(arms.made) == {"chopstick", "gripper"}
        assert cell.chopstick_arm is arms.made["chopstick"]
        assert "SET ACT 1" in server.commands
        assert servo.read_field(ADDR_TORQUE_ENABLE) == 1
        cell.gripper.grip(force=40.0)
        assert _wait_until(cell.gripper.is_holding)
        cell.chopstick.set_opening(math.radians(30), speed=3.0)
        assert _wait_until(lambda: abs(cell.chopstick.opening() - math.radians(30)) < 0.01)
        frame = cell.camera.capture()
        assert frame.cable_mask[100:110].mean() > 0.9 and frame.cable_mask[:90].mean() < 0.05
        # examples/cell.yaml streams depth: the fake's 1000 units x 1e-4 m per unit.
        assert frame.depth is not None and frame.depth.shape == (240, 320)
        np.testing.assert_allclose(frame.depth, 0.1, rtol=1e-6)
        # The camera rides on the gripper arm: T_world_camera = T_world_tool T_tool_camera.
        np.testing.assert_allclose(frame.camera_pose.translation, [0.5, -0.27, 0.1826])
        port = cell.target_port()
        assert not port.occupied and port.width == pytest.approx(0.01875)
        assert port.pose_world.translation[0] == pytest.approx(0.72)
        assert cell.health() is None
        info = cell.describe()
        assert info["backend"] == "hardware" and info["cell"]["name"] == "example-dual-ur5e"
        assert "own_cable" not in info
    finally:
        cell.close()
    assert arms.made["chopstick"].closed and arms.made["gripper"].closed
    assert servo.read_field(ADDR_TORQUE_ENABLE) == 0  # close() turned the torque off
    cell.close()  # twice is fine


def test_advance_sleeps_to_the_next_tick_and_counts_overruns(
        tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator]) -> None:
    clock = ManualClock()
    cell, _ = _cell(tmp_path, devices, clock=clock)
    cell._sleep = clock.sleep  # the schedule, not the wall clock, is under test
    try:
        cell.advance(0.02)
        clock.t += 0.005  # the tick's own work took 5 ms
        cell.advance(0.02)
        assert clock.sleeps == pytest.approx([0.02, 0.015])
        assert clock.t == pytest.approx(0.04)
        clock.t += 0.1  # a 100 ms stall: more than a period late
        cell.advance(0.02)
        assert cell.tick_stats.overruns == 1 and len(clock.sleeps) == 2
        cell.advance(0.02)  # the schedule restarted from the late tick
        assert clock.sleeps[-1] == pytest.approx(0.02)
        with pytest.raises(BackendError, match="dt must be > 0"):
            cell.advance(0.0)
    finally:
        cell.close()


def test_lost_links_end_the_run(tmp_path: Path,
                                devices: tuple[RobotiqServer, DynamixelEmulator]) -> None:
    server, _ = devices
    cell, arms = _cell(tmp_path, devices)
    try:
        arms.made["chopstick"].fault_now = Fault(FaultKind.PROTECTIVE_STOP, "protective stop")
        assert cell.health() is None  # an arm's own fault is for the leaf to handle
        server.drop_connections()
        cell.gripper.width()
        fault = cell.health()
        assert fault is not None and "gripper link" in fault.reason
        assert cell.health() is fault  # latched
    finally:
        cell.close()
    cell2, arms2 = _cell(tmp_path, devices)
    try:
        arms2.made["gripper"].fault_now = Fault(FaultKind.EMERGENCY_STOP, "emergency stop",
                                                {"safety_mode": 7.0})
        fault = cell2.health()
        assert fault == Fault(FaultKind.EMERGENCY_STOP, "gripper arm: emergency stop",
                              {"safety_mode": 7.0})
    finally:
        cell2.close()


def test_safe_stop_reaches_every_actuator_even_if_one_fails(
        tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator]) -> None:
    cell, arms = _cell(tmp_path, devices)
    try:
        cell.chopstick.set_opening(math.radians(80), speed=0.5)
        arms.made["chopstick"].stop_raises = True
        cell.safe_stop()
        assert arms.made["chopstick"].calls[-1] == "stop"
        assert arms.made["gripper"].calls[-1] == "stop"
        held = cell.chopstick.target_opening()
        assert held < math.radians(80)  # the prongs hold where they were
        time.sleep(0.1)
        assert abs(cell.chopstick.opening() - held) < 0.01
        assert any("chopstick arm stop: OSError" in e for e in cell.devices.stop_errors)
    finally:
        arms.made["chopstick"].stop_raises = False
        cell.close()


def test_a_device_that_cannot_connect_names_itself_and_closes_the_others(
        tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator]) -> None:
    _, servo = devices
    config = _config(tmp_path, 1, servo.port_name)  # nothing listens on port 1
    arms = _Arms()
    with pytest.raises(BackendError, match=r"Robotiq gripper \(127\.0\.0\.1:1\)"):
        connect_cell(config, arm_factory=arms, realsense=fake_realsense(np.zeros((2, 2, 3))))
    assert all(arm.closed for arm in arms.made.values()) and len(arms.made) == 2


def test_create_backend_needs_a_cell_file(tmp_path: Path) -> None:
    with pytest.raises(BackendError, match=r"--backend hardware --cell cell\.yaml"):
        create_backend(BackendOptions())
    with pytest.raises(BackendError, match=r"unknown option.* speed; known: cell_config"):
        create_backend(BackendOptions(extra={"cell_config": "x.yaml", "speed": 1}))
    text = (EXAMPLES / "cell.yaml").read_text().replace(
        "  segmentation: segmentation_sim.yaml", "")
    (tmp_path / "cell.yaml").write_text(text)
    with pytest.raises(BackendError, match=r"camera\.segmentation is not set"):
        create_backend(BackendOptions(extra={"cell_config": str(tmp_path / "cell.yaml")}))


def test_wall_clock_is_monotonic() -> None:
    clock = WallClock()
    a = clock.now()
    assert 0.0 <= a <= clock.now()


PARK_Q = (0.0, -2.2, 2.4, -1.77, -1.5708, 0.0)  # the sim's chopstick park pose [rad]
GRIPPER_PARK_Q = (-1.035, -2.2, 2.4, -1.77, -1.5708, 0.0)


@contextlib.contextmanager
def _emulated_cell(tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator],
                   hosts: tuple[str, str]) -> Iterator[tuple[HardwareCell, Any]]:
    """The whole cell: both arms through ur_rtde to UR controller emulators (child
    processes), the gripper and the servo on loopback; only the camera is a double.
    Yields the cell and the chopstick arm's emulator."""
    from bt_cable.robots.hardware.emulator.process import EmulatorProcess

    server, servo = devices
    with EmulatorProcess(hosts[0], q_init=PARK_Q) as chop_emu, \
            EmulatorProcess(hosts[1], q_init=GRIPPER_PARK_Q):
        shutil.copy(EXAMPLES / "segmentation_sim.yaml", tmp_path / "segmentation_sim.yaml")
        base = (EXAMPLES / "cell.yaml").read_text()
        base = (base.replace("192.168.1.101", hosts[0] + ARM_UNDER_LOAD)
                .replace("  host: 192.168.1.102              # the controller running",
                         "  host: 127.0.0.1  #")
                .replace("192.168.1.102", hosts[1] + ARM_UNDER_LOAD)
                .replace("port: 63352", f"port: {server.port}")
                .replace("port: /dev/ttyUSB0", f"port: {servo.port_name}")
                .replace("baudrate: 1000000", SERVO_UNDER_LOAD)
                .replace("width: 640", "width: 320").replace("height: 480", "height: 240"))
        cell = connect_cell(parse_cell_config(base, tmp_path / "cell.yaml"),
                            realsense=fake_realsense(np.zeros((240, 320, 3), np.uint8)))
        try:
            yield cell, chop_emu
        finally:
            cell.close()


def test_the_whole_cell_on_emulators_with_the_real_clients(
        tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator]) -> None:
    from bt_cable.robots.interface import MotionState

    with _emulated_cell(tmp_path, devices, ("127.0.0.41", "127.0.0.42")) as (cell, chop_emu):
        # The calibrated bases and TCPs put the parked tools where the sim has them.
        np.testing.assert_allclose(cell.chopstick_arm.tool_pose().translation,
                                   [0.2337, 0.3933, 0.1155], atol=1e-3)
        np.testing.assert_allclose(cell.gripper_arm.tool_pose().translation,
                                   [0.2339, -0.3929, 0.0911], atol=1e-3)
        assert cell.health() is None
        target = cell.chopstick_arm.tool_pose().translated_local([0.0, 0.0, 0.02])
        cell.chopstick_arm.move_tool(target, linear_speed=0.05, angular_speed=0.5)
        assert _wait_until(lambda: cell.chopstick_arm.motion_state()
                           is MotionState.REACHED, 20.0)
        assert cell.chopstick_arm.tool_pose().error_to(target)[0] < 2e-3
        chop_emu.call("drop_link")
        assert _wait_until(lambda: cell.chopstick_arm.fault() is not None, 20.0)
        fault = cell.chopstick_arm.fault()
        assert fault is not None and fault.kind in (
            FaultKind.LOST_LINK, FaultKind.STALE_DATA, FaultKind.COMMAND_TIMEOUT)
        # A lost arm link is the leaf's to report (RecoverArm reconnects), not the cell's.
        assert cell.health() is None
        assert cell.gripper_arm.fault() is None


RECOVERING_TREE = """\
bt_cable: 1
name: withdraw_or_recover
root:
  fallback:
    name: WithdrawOrRecover
    children:
      - Withdraw: {id: first, distance: 4 cm, speed: 1 cm/s}
      - sequence:
          name: RecoverThenWithdraw
          children:
            - RecoverArm: {id: recover, arm: chopstick, ask: false}
            - Withdraw: {id: again, distance: 1 cm, speed: 1 cm/s}
"""


def test_a_tree_with_recover_arm_goes_on_after_a_lost_link(
        tmp_path: Path, devices: tuple[RobotiqServer, DynamixelEmulator]) -> None:
    """The link drops mid-move: the leaf fails, RecoverArm reconnects, the run goes on."""
    import threading

    from bt_cable.language.builder import build_tree
    from bt_cable.language.loader import load_tree
    from bt_cable.leaf import Leaf
    from bt_cable.runner import Runner

    (tmp_path / "tree.yaml").write_text(RECOVERING_TREE)
    root = build_tree(load_tree(str(tmp_path / "tree.yaml")))
    with _emulated_cell(tmp_path, devices, ("127.0.0.43", "127.0.0.44")) as (cell, chop_emu):
        arm = cell.chopstick_arm
        problems: list[str] = []

        def pull_the_cable_mid_move() -> None:
            try:
                if not chop_emu.wait_for("moving", 60.0):
                    problems.append("the first Withdraw never moved the arm")
                    return
                chop_emu.call("drop_link")
                if not _wait_until(lambda: arm.fault() is not None, 60.0):
                    problems.append("the arm never saw the lost link")
                chop_emu.call("restore_link")
            except Exception as exc:  # reported by the test below
                problems.append(repr(exc))

        cable = threading.Thread(target=pull_the_cable_mid_move, daemon=True)
        cable.start()
        record = Runner(root, cell, budget_s=120.0).run()
        cable.join(60.0)
        assert not problems, problems
        assert record.outcome == "success", record.reason
        nodes = record.nodes
        first = nodes["/WithdrawOrRecover/Withdraw"]
        again = nodes["/WithdrawOrRecover/RecoverThenWithdraw/Withdraw"]
        recover = nodes["/WithdrawOrRecover/RecoverThenWithdraw/RecoverArm"]
        assert (first.failures, recover.successes, again.successes) == (1, 1, 1), nodes
        withdraws = [b for b in root.iterate() if isinstance(b, Leaf) and
                     b.NODE_TYPE == "Withdraw"]
        reason = withdraws[0].outcome.reason if withdraws[0].outcome else ""
        assert re.search("lost link|stale data|command timeout", reason), reason
        assert arm.fault() is None and cell.health() is None
