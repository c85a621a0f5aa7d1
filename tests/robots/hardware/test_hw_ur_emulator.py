"""The real ur_rtde client against the UR controller emulator on loopback.

Each test starts its own emulator (a child process: ur_rtde holds the GIL while it
blocks) on its own 127.0.0.x address.
"""

from __future__ import annotations

import gc
import re
import time
from collections.abc import Iterator

import numpy as np
import pytest
from ur_arm_fakes import LIMITS, Q_HOME, MonotonicClock, arm_config

from bt_cable.robots.hardware.emulator.process import EmulatorProcess
from bt_cable.robots.hardware.safety import SafetyEnvelope
from bt_cable.robots.hardware.ur_arm import UrRtdeArm
from bt_cable.robots.ik.diff_ik import DiffIK
from bt_cable.robots.interface import Fault, FaultKind, MotionState
from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

rtde_control = pytest.importorskip("rtde_control")
rtde_receive = pytest.importorskip("rtde_receive")
dashboard_client = pytest.importorskip("dashboard_client")

TIMEOUT = 20.0  # generous: a loaded 2-core machine


def wait_until(predicate: object, timeout: float = TIMEOUT) -> bool:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():  # type: ignore[operator]
            return True
        time.sleep(0.01)
    return bool(predicate())  # type: ignore[operator]


@pytest.fixture()
def emulator(request: pytest.FixtureRequest) -> Iterator[EmulatorProcess]:
    host = getattr(request, "param", "127.0.0.21")
    emu = EmulatorProcess(host, q_init=Q_HOME)
    yield emu
    emu.close()


def connect_arm(host: str) -> UrRtdeArm:
    # The emulator is a child process a loaded machine may not schedule for a while:
    # limits well above such gaps (a real controller link is held to the defaults).
    config = arm_config(host=host, stale_timeout=2.0, watchdog_min_hz=1.0)
    return UrRtdeArm(config, SafetyEnvelope(LIMITS), MonotonicClock())


def emulator_tcp(emu: EmulatorProcess) -> Pose:
    ik = DiffIK(build_pinocchio_model(pose_tool0_tcp=Pose.from_translation([0.0, 0.0, 0.15])))
    return ik.fk(emu.joint_positions())


def assert_frozen(emu: EmulatorProcess) -> None:
    """The emulated arm has stopped and stays where it is."""
    assert emu.wait_for("stopped", TIMEOUT)
    q0 = emu.joint_positions()
    time.sleep(0.3)
    assert np.array_equal(emu.joint_positions(), q0)
    assert not np.any(emu.joint_velocities())


def start_long_move(arm: UrRtdeArm) -> Pose:
    target = arm.tool_pose().translated_local([0.0, 0.1, 0.0])
    arm.move_tool(target, linear_speed=0.05, angular_speed=0.5)
    assert wait_until(lambda: arm.tool_pose().error_to(target)[0] < 0.095)
    return target


@pytest.mark.parametrize("emulator", ["127.0.0.21"], indirect=True)
def test_real_client_handshake_dashboard_and_default_recipe(emulator: EmulatorProcess) -> None:
    db = dashboard_client.DashboardClient("127.0.0.21")
    db.connect()
    assert "5.11" in db.polyscopeVersion()
    assert db.isInRemoteControl()
    assert "RUNNING" in str(db.robotmode())
    assert not db.running()
    db.disconnect()
    # The receive interface's default recipe: every variable must be known.
    r = rtde_receive.RTDEReceiveInterface("127.0.0.21")
    assert wait_until(lambda: r.getTimestamp() > 0.0)
    assert np.allclose(r.getActualQ(), Q_HOME)
    r.disconnect()
    # The control interface uploads its script; the emulator runs it.
    c = rtde_control.RTDEControlInterface("127.0.0.21")
    assert c.isProgramRunning()
    assert any("rtde_control" in p for p in emulator.call("programs_received"))
    assert c.setWatchdog(5.0)
    c.stopScript()
    c.disconnect()
    kinds = [e.kind for e in emulator.events()]
    assert "watchdog" in kinds and "program" in kinds
    assert "is in remote control" in emulator.call("dashboard_commands")


@pytest.mark.parametrize("emulator", ["127.0.0.22"], indirect=True)
def test_move_tool_on_the_emulator_reaches_the_target(emulator: EmulatorProcess) -> None:
    arm = connect_arm("127.0.0.22")
    try:
        target = arm.tool_pose().translated_local([0.04, -0.03, 0.02]).rotated_local(
            [0, 0, 1], 0.15)
        arm.move_tool(target, linear_speed=0.1, angular_speed=0.5)
        assert wait_until(lambda: arm.motion_state() is not MotionState.MOVING)
        assert arm.motion_state() is MotionState.REACHED, arm.fault()
        dp, _ = emulator_tcp(emulator).error_to(target)  # measured on the emulator side
        assert dp < 3e-3
        assert arm.commands_sent > 100
    finally:
        arm.close()
    assert not emulator.call("program_running_now")  # close() ended the control script


def check_fault(arm: UrRtdeArm, *reasons: str) -> Fault:
    assert wait_until(lambda: arm.fault() is not None)
    fault = arm.fault()
    assert fault is not None
    assert fault.reason.startswith(reasons), fault
    assert arm.motion_state() is MotionState.FAULT
    return fault


@pytest.mark.parametrize("emulator", ["127.0.0.23"], indirect=True)
def test_link_dropped_mid_motion(emulator: EmulatorProcess) -> None:
    arm = connect_arm("127.0.0.23")
    try:
        start_long_move(arm)
        emulator.call("drop_link")
        check_fault(arm, "lost link", "stale data")
        assert_frozen(emulator)
        # The watchdog (1 Hz) stopped the control script on the controller.
        assert wait_until(lambda: bool(emulator.events("watchdog")[1:]))
        assert not emulator.call("program_running_now")
    finally:
        arm.close()


@pytest.mark.parametrize("emulator", ["127.0.0.24"], indirect=True)
def test_stale_data_stops_the_arm(emulator: EmulatorProcess) -> None:
    arm = connect_arm("127.0.0.24")
    try:
        start_long_move(arm)
        emulator.call("freeze_data", True)
        fault = check_fault(arm, "stale data")
        assert fault.evidence["stale_for"] > 0.5
        assert_frozen(emulator)
    finally:
        arm.close()


@pytest.mark.parametrize(("emulator", "inject", "reason"), [
    ("127.0.0.25", "protective_stop", "protective stop"),
    ("127.0.0.36", "emergency_stop", "emergency stop"),
], indirect=["emulator"])
def test_safety_stops_are_faults(emulator: EmulatorProcess, inject: str, reason: str) -> None:
    arm = connect_arm(emulator.host)
    try:
        start_long_move(arm)
        emulator.call(inject, "test: collision")
        check_fault(arm, reason)
        assert_frozen(emulator)
    finally:
        arm.close()


@pytest.mark.parametrize("emulator", ["127.0.0.33"], indirect=True)
def test_recover_after_a_protective_stop_then_move_again(emulator: EmulatorProcess) -> None:
    """Unlocked over the real dashboard client 5 s after the stop, script re-uploaded."""
    arm = connect_arm("127.0.0.33")
    try:
        start_long_move(arm)
        emulator.call("protective_stop", "test: cable snag")
        check_fault(arm, "protective stop")
        assert_frozen(emulator)
        stopped_at = time.monotonic()
        assert not arm.recover()  # within 5 s: not even asked (the controller refuses)
        db = dashboard_client.DashboardClient("127.0.0.33")
        db.connect()
        with pytest.raises(RuntimeError, match="Cannot unlock protective stop until 5s"):
            db.unlockProtectiveStop()  # the controller's rule, as the emulator keeps it
        db.disconnect()
        assert not any(e.detail == "unlocked" for e in emulator.events("protective_stop"))
        assert wait_until(arm.recover)
        assert time.monotonic() - stopped_at >= 5.0 - 0.5  # the stop was seen a bit late
        assert any(e.detail == "unlocked" for e in emulator.events("protective_stop"))
        assert arm.fault() is None
        target = arm.tool_pose().translated_local([0.0, 0.0, 0.02])
        arm.move_tool(target, linear_speed=0.05, angular_speed=0.5)
        assert wait_until(lambda: arm.motion_state() is MotionState.REACHED), arm.fault()
        assert emulator_tcp(emulator).error_to(target)[0] < 3e-3
    finally:
        arm.close()


@pytest.mark.parametrize("emulator", ["127.0.0.26"], indirect=True)
def test_controller_not_answering_is_a_command_timeout(emulator: EmulatorProcess) -> None:
    arm = connect_arm("127.0.0.26")
    try:
        start_long_move(arm)
        emulator.call("hang_script", True)
        check_fault(arm, "command timeout", "servoJ rejected")
        assert_frozen(emulator)
    finally:
        arm.close()


@pytest.mark.parametrize("emulator", ["127.0.0.27"], indirect=True)
def test_watchdog_stops_a_speedl_after_a_lost_link(emulator: EmulatorProcess) -> None:
    """DESIGN.md: a running speedL continues on a lost link; only the watchdog stops it."""
    c = rtde_control.RTDEControlInterface("127.0.0.27")
    try:
        assert c.speedL([0.0, 0.0, 0.02, 0.0, 0.0, 0.0], 0.5, 0.0)
        assert emulator.wait_for("moving", TIMEOUT)
        emulator.call("drop_link")
        time.sleep(0.5)
        assert np.any(emulator.joint_velocities())  # no watchdog: still moving
        emulator.call("restore_link")
    finally:
        c.disconnect()
    emulator.call("set_joint_positions", Q_HOME)
    c = rtde_control.RTDEControlInterface("127.0.0.27")
    try:
        assert c.setWatchdog(5.0)
        assert c.speedL([0.0, 0.0, 0.02, 0.0, 0.0, 0.0], 0.5, 0.0)
        assert emulator.wait_for("moving", TIMEOUT)
        emulator.call("drop_link")
        assert_frozen(emulator)
        assert any("no update of input_int_register_0" in e.detail
                   for e in emulator.events("watchdog"))
    finally:
        c.disconnect()


def test_two_arms_on_two_loopback_addresses() -> None:
    with EmulatorProcess("127.0.0.28", q_init=Q_HOME) as left, \
            EmulatorProcess("127.0.0.29", q_init=Q_HOME) as right:
        arms = [connect_arm("127.0.0.28"), connect_arm("127.0.0.29")]
        try:
            targets = [a.tool_pose().translated_local([0.0, 0.0, d])
                       for a, d in zip(arms, (0.03, -0.03), strict=True)]
            for a, t in zip(arms, targets, strict=True):
                a.move_tool(t, linear_speed=0.1, angular_speed=0.5)
            assert wait_until(lambda: all(a.motion_state() is MotionState.REACHED
                                          for a in arms)), [a.fault() for a in arms]
            for emu, t in zip((left, right), targets, strict=True):
                assert emulator_tcp(emu).error_to(t)[0] < 3e-3
        finally:
            for a in arms:
                a.close()


def test_one_hung_controller_does_not_stall_the_other_arm() -> None:
    """Arm A's servoJ blocks in ur_rtde for 4 s; arm B keeps streaming, A reports early."""
    with EmulatorProcess("127.0.0.31", q_init=Q_HOME) as emu_a, \
            EmulatorProcess("127.0.0.32", q_init=Q_HOME) as emu_b:
        a, b = connect_arm("127.0.0.31"), connect_arm("127.0.0.32")
        try:
            start_long_move(a)
            target_b = start_long_move(b)
            emu_a.call("hang_script", True)
            start = time.monotonic()
            sent, last_change, longest_gap = b.commands_sent, start, 0.0
            while a.fault() is None and time.monotonic() - start < TIMEOUT:
                time.sleep(0.005)
                now = time.monotonic()
                if b.commands_sent != sent:
                    sent, last_change = b.commands_sent, now
                longest_gap = max(longest_gap, now - last_change)
            fault = a.fault()
            assert fault is not None
            # Seen by the tree while the call is still blocked (ur_rtde waits 4 s; limit 2 s).
            # The hung script blocks every control call: on a loaded machine the servo
            # thread may be inside kickWatchdog, the cycle's other call, when it hangs.
            assert re.match(r"command timeout: (servoJ|kickWatchdog) has not returned",
                            fault.reason), fault
            assert longest_gap < 1.0  # B's stream never stopped for long (4 s if it had)
            assert wait_until(lambda: b.motion_state() is MotionState.REACHED), b.fault()
            assert b.fault() is None  # B finishes its move while A stays hung
            assert emulator_tcp(emu_b).error_to(target_b)[0] < 3e-3
        finally:
            a.close()
            b.close()


def test_collecting_a_closed_arm_does_not_stall_a_running_one() -> None:
    """ur_rtde's destructors hold the GIL 0.5 s each. A closed arm that a reference cycle
    keeps (a tree, a traceback) is freed by the garbage collector at some later moment,
    here in the middle of another arm's move: that must not stop the other arm's stream
    for the 1 s its RTDE watchdog allows (close() has already destroyed the interfaces)."""
    with EmulatorProcess("127.0.0.41", q_init=Q_HOME), \
            EmulatorProcess("127.0.0.42", q_init=Q_HOME) as emu:
        old = connect_arm("127.0.0.41")
        old.close()
        cycle: list[object] = [old]
        cycle.append(cycle)
        del old
        arm = connect_arm("127.0.0.42")
        try:
            target = start_long_move(arm)
            del cycle
            gc.collect()
            assert wait_until(lambda: arm.motion_state() is MotionState.REACHED), arm.fault()
            assert emulator_tcp(emu).error_to(target)[0] < 3e-3
            assert not emu.events("watchdog")[1:]  # set once, never fired
        finally:
            arm.close()


def test_emulator_program_serves_and_rejects_bad_hosts(capsys: pytest.CaptureFixture[str]
                                                       ) -> None:
    from bt_cable.robots.hardware.emulator.__main__ import main

    assert main(["--host", "127.0.0.30", "--duration", "0.3"]) == 0
    assert "UR controller emulator on 127.0.0.30" in capsys.readouterr().out
    assert main(["--host", "10.0.0.1", "--duration", "0.1"]) == 2
    assert "must be a loopback address" in capsys.readouterr().err


def test_control_script_register_protocol() -> None:
    """The emulated script: command in input_int_register_0, state in output_int_register_0."""
    from bt_cable.robots.hardware.emulator import robot

    m = robot.ControllerModel(Q_HOME)
    m.start_program("rtde_control", 0)

    def send(cmd: int, doubles: dict[int, float] | None = None, async_: int = 0) -> None:
        values: dict[str, object] = {"input_int_register_0": cmd,
                                     "input_int_register_1": async_}
        for i, v in (doubles or {}).items():
            values[f"input_double_register_{i}"] = v
        m.apply_inputs(values)

    m.step()
    assert m.regs.out_int[0] == robot.SCRIPT_READY
    send(robot.CMD_SET_WATCHDOG, {0: 10.0})
    m.step()
    assert m.regs.out_int[0] == robot.SCRIPT_DONE and m.watchdog_min_frequency == 10.0
    send(robot.CMD_NO_CMD)
    m.step()
    assert m.regs.out_int[0] == robot.SCRIPT_READY
    target = Q_HOME + np.array([0.05, 0, 0, 0, 0, 0])
    for _ in range(300):
        send(robot.CMD_SERVOJ, {**dict(enumerate(target)), 9: 0.1, 10: 300.0})
        m.step()
        assert m.regs.out_int[0] == robot.SCRIPT_READY  # real-time: always ready
    assert m.q[0] == pytest.approx(target[0], abs=1e-4)
    # No input for longer than 1 / 10 Hz: the watchdog stops the program and the arm.
    for _ in range(100):
        m.step()
    assert not m.program_running and not np.any(m.qd)
    assert m.events[-1].kind == "program" and "RTDE watchdog" in m.events[-1].detail


def test_rtde_recipes_not_found_and_in_use() -> None:
    """Raw RTDE over a socket: typed recipes, NOT_FOUND, IN_USE between connections."""
    import socket
    import struct

    from bt_cable.robots.hardware.emulator import protocol as rtde
    from bt_cable.robots.hardware.emulator.controller import UrControllerEmulator

    with UrControllerEmulator("127.0.0.35") as emu:
        def connect() -> socket.socket:
            s = socket.create_connection(("127.0.0.35", emu.ports["rtde"]), timeout=5.0)
            s.sendall(rtde.frame(rtde.REQUEST_PROTOCOL_VERSION, struct.pack(">H", 2)))
            assert rtde.read_package(s) == (rtde.REQUEST_PROTOCOL_VERSION, b"\x01")
            return s

        a, b = connect(), connect()
        a.sendall(rtde.frame(rtde.CONTROL_PACKAGE_SETUP_OUTPUTS,
                             struct.pack(">d", 125.0) + b"timestamp,actual_q,no_such_thing"))
        kind, body = rtde.read_package(a)
        assert kind == rtde.CONTROL_PACKAGE_SETUP_OUTPUTS
        assert body[1:].decode() == "DOUBLE,VECTOR6D,NOT_FOUND"
        a.sendall(rtde.frame(rtde.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_5"))
        assert rtde.read_package(a)[1] == b"\x01INT32"
        b.sendall(rtde.frame(rtde.CONTROL_PACKAGE_SETUP_INPUTS, b"input_int_register_5"))
        assert rtde.read_package(b)[1] == b"\x01IN_USE"
        a.close()
        b.close()


def recover_and_move(arm: UrRtdeArm, emulator: EmulatorProcess) -> None:
    """`recover()` until ready (real ur_rtde against the emulator), then a move reaches."""
    assert wait_until(arm.recover, TIMEOUT), arm.fault()
    assert arm.fault() is None and emulator.call("program_running_now")
    # No jump: the arm holds where the emulator measures it, not at the last setpoint.
    assert emulator_tcp(emulator).error_to(arm.tool_pose())[0] < 1e-3
    target = arm.tool_pose().translated_local([0.0, 0.0, 0.02])
    arm.move_tool(target, linear_speed=0.05, angular_speed=0.5)
    assert wait_until(lambda: arm.motion_state() is not MotionState.MOVING)
    assert arm.motion_state() is MotionState.REACHED, arm.fault()
    assert emulator_tcp(emulator).error_to(target)[0] < 3e-3


@pytest.mark.parametrize("emulator", ["127.0.0.37"], indirect=True)
def test_recover_after_an_rtde_watchdog_stop_then_move_again(emulator: EmulatorProcess) -> None:
    """The PC's inputs stop reaching the controller: its watchdog ends the script."""
    arm = connect_arm("127.0.0.37")
    try:
        start_long_move(arm)
        emulator.call("drop_inputs", True)
        fault = check_fault(arm, "control script not running", "servoJ rejected")
        assert fault.kind in (FaultKind.WATCHDOG, FaultKind.COMMAND_REFUSED)
        assert any("stopping the program" in e.detail for e in emulator.events("watchdog"))
        assert_frozen(emulator)
        emulator.call("drop_inputs", False)
        uploads = len(emulator.call("programs_received"))
        recover_and_move(arm, emulator)
        assert len(emulator.call("programs_received")) == uploads + 1  # uploaded once
    finally:
        arm.close()


@pytest.mark.parametrize("emulator", ["127.0.0.38"], indirect=True)
def test_recover_after_a_lost_link_then_move_again(emulator: EmulatorProcess) -> None:
    """ur_rtde's reconnect() on both interfaces; the watchdog had ended the script."""
    arm = connect_arm("127.0.0.38")
    try:
        start_long_move(arm)
        emulator.call("drop_link")
        check_fault(arm, "lost link", "stale data", "command timeout")
        assert wait_until(lambda: not emulator.call("program_running_now"))
        assert not arm.recover()  # the link is still down: reconnecting, not yet ready
        emulator.call("restore_link")
        recover_and_move(arm, emulator)
        assert [e.detail for e in emulator.events("link")][-1] == "restored"
    finally:
        arm.close()
    assert not emulator.call("program_running_now")  # healthy again: close() ended it


def test_recover_after_the_controller_restarted_starts_from_the_measured_pose() -> None:
    """A new controller where the arm stands elsewhere: the stream starts there."""
    emu = EmulatorProcess("127.0.0.39", q_init=Q_HOME)
    arm = connect_arm("127.0.0.39")
    try:
        emu.close()
        check_fault(arm, "lost link", "stale data", "command timeout")
        moved = Q_HOME + np.array([0.05, -0.03, 0.02, 0.0, 0.0, 0.04])
        emu = EmulatorProcess("127.0.0.39", q_init=moved)
        assert wait_until(arm.recover, TIMEOUT), arm.fault()
        assert np.allclose(arm.joint_positions(), moved, atol=1e-3)  # measured, not the old
        recover_and_move(arm, emu)
    finally:
        arm.close()
        emu.close()


@pytest.mark.parametrize("emulator", ["127.0.0.40"], indirect=True)
def test_recover_arm_refuses_an_emergency_stop(emulator: EmulatorProcess) -> None:
    from types import SimpleNamespace

    from bt_cable.leaf import Status
    from bt_cable.leaves import RecoverArm

    arm = connect_arm("127.0.0.40")
    try:
        start_long_move(arm)
        emulator.call("emergency_stop", "test: a person pressed it")
        check_fault(arm, "emergency stop")
        leaf = RecoverArm("RecoverArm", {"ask": False})
        leaf.setup(robot=SimpleNamespace(chopstick_arm=arm, clock=MonotonicClock()))
        for _ in range(3):
            leaf.tick_once()
            if leaf.status != Status.RUNNING:
                break
        assert leaf.status == Status.FAILURE
        assert "cannot recover" in leaf.outcome.reason
        assert "release the e-stop, power the arm on" in leaf.outcome.reason
        assert arm.fault() is not None and arm.fault().kind is FaultKind.EMERGENCY_STOP
        assert not emulator.call("program_running_now")
        assert len(emulator.call("programs_received")) == 1  # nothing uploaded again
    finally:
        arm.close()
