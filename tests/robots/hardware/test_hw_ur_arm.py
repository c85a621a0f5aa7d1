"""UrRtdeArm's logic over fake ur_rtde interfaces: config, motion, fault detection."""

from __future__ import annotations

import gc
import math
import threading
import time
import weakref
from typing import Any

import numpy as np
import pytest
from ur_arm_fakes import (
    LIMITS,
    Q_HOME,
    FakeControl,
    FakeDashboard,
    FakeReceive,
    ManualClock,
    MonotonicClock,
    arm_config,
    fake_pair,
)

from bt_cable.errors import ConfigurationError, RecoveryError
from bt_cable.robots.hardware import ur_arm
from bt_cable.robots.hardware.rtde_client import RtdeClient
from bt_cable.robots.hardware.safety import SafetyEnvelope
from bt_cable.robots.hardware.ur_arm import ArmConnectionError, UrRtdeArm
from bt_cable.robots.ik.diff_ik import DiffIK
from bt_cable.robots.interface import FaultKind, MotionState
from bt_cable.robots.pose import Pose, rotation_about
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

DT = 0.002


def make_arm(clock: ManualClock | None = None, dashboard: list[FakeDashboard] | None = None,
             dashboard_refusals: int = 0,
             **overrides: object) -> tuple[UrRtdeArm, FakeControl, FakeReceive, ManualClock]:
    control = FakeControl()
    receive = FakeReceive(control=control)
    control.receive = receive
    clock = clock or ManualClock()

    def connect_dashboard(config: object) -> FakeDashboard:
        client = FakeDashboard(receive, refusals=dashboard_refusals)
        if dashboard is not None:
            dashboard.append(client)
        return client

    arm = UrRtdeArm(arm_config(**overrides), SafetyEnvelope(LIMITS), clock,
                    control_factory=lambda c: control, receive_factory=lambda c: receive,
                    dashboard_factory=connect_dashboard, autostart=False)
    return arm, control, receive, clock


def run(arm: UrRtdeArm, clock: ManualClock, seconds: float) -> None:
    for _ in range(round(seconds / DT)):
        clock.t += DT
        arm.servo_cycle()


def hang(control: FakeControl, method: str) -> tuple[threading.Event, threading.Event]:
    """Make `control.<method>` block until released, as ur_rtde does on a silent controller.

    Returns (blocked, release): set once a call is inside, and the event that lets it go.
    """
    blocked, release = threading.Event(), threading.Event()
    real = getattr(control, method)

    def hanging(*args: Any) -> Any:
        blocked.set()
        release.wait(10.0)
        return real(*args)

    setattr(control, method, hanging)
    return blocked, release


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"servo_lookahead": 0.5}, "servo_lookahead must be in"),
    ({"servo_gain": 50.0}, "servo_gain must be in"),
    ({"watchdog_min_hz": 600.0}, "watchdog_min_hz 600.0 must be below"),
    ({"stale_timeout": 0.001}, "shorter than two data periods"),
    ({"base_pose_world": "here"}, "base_pose_world must be a Pose"),
    ({"name": ""}, "name must not be empty"),
])
def test_config_validation(kwargs: dict[str, object], message: str) -> None:
    with pytest.raises(ConfigurationError, match=message):
        arm_config(**kwargs)


def test_connect_sets_watchdog_and_reports_connection_errors() -> None:
    arm, control, _, _ = make_arm()
    assert control.watchdog_hz == 2.0
    arm.close()

    def refuse(config: object) -> object:
        raise RuntimeError("Could not connect to: 127.0.0.9 at 30004, verify the IP")

    with pytest.raises(ArmConnectionError, match="connect control interface: Could not") as e:
        UrRtdeArm(arm_config(host="127.0.0.9"), SafetyEnvelope(LIMITS), ManualClock(),
                  control_factory=refuse, receive_factory=lambda c: FakeReceive())
    assert e.value.host == "127.0.0.9"
    stuck = FakeReceive(advance=False)
    with pytest.raises(ArmConnectionError, match="no fresh data"):
        UrRtdeArm(arm_config(connect_timeout=0.05), SafetyEnvelope(LIMITS), ManualClock(),
                  control_factory=lambda c: FakeControl(), receive_factory=lambda c: stuck)


def test_move_tool_reaches_the_target_with_every_setpoint_checked() -> None:
    arm, control, _, clock = make_arm()
    start = arm.tool_pose()
    target = start.translated_local([0.04, -0.02, 0.03]).rotated_local([0, 0, 1], 0.2)
    arm.move_tool(target, linear_speed=0.1, angular_speed=0.5)
    assert arm.motion_state() is MotionState.MOVING
    run(arm, clock, 1.5)
    assert arm.motion_state() is MotionState.REACHED, arm.fault()
    dp, dr = arm.tool_pose().error_to(target)
    assert dp < 1e-3 and dr < math.radians(0.5)
    steps = np.diff(np.array(control.servo_q), axis=0)
    assert np.max(np.abs(steps)) / DT <= LIMITS.max_joint_speed
    assert control.kicks == 0  # each servoJ feeds the watchdog (see the test below)


def test_the_control_script_sees_every_servoj_and_its_watchdog_is_fed() -> None:
    """Nothing a cycle sends after its servoJ overwrites the servoJ's command register.

    The control script reads input_int_register_0 once per 2 ms controller cycle. When a
    servo cycle's packages all arrive within one controller cycle (back to back, as they
    are sent), the script sees the last command written: a kickWatchdog ("no command")
    after each servoJ hid every servoJ, and the arm stood still on a loaded machine. The
    servoJ's own package writes that register, the watchdog's variable, so it feeds the
    watchdog.
    """
    arm, control, _, clock = make_arm()
    target = arm.tool_pose().translated_local([0.0, 0.0, 0.02])
    arm.move_tool(target, linear_speed=0.05, angular_speed=0.5)
    for cycle in range(round(0.2 / DT)):
        clock.t += DT
        arm.servo_cycle()
        # What the script reads at the next controller cycle: this cycle's servoJ.
        assert len(control.servo_q) == cycle + 1
        assert control.command_register == 11, f"cycle {cycle}: the script misses the servoJ"
    # Holding still, the cycles still stream (the same setpoint), feeding the watchdog.
    arm.stop()
    run(arm, clock, 0.5)
    sent = len(control.servo_q)
    run(arm, clock, 0.1)
    assert len(control.servo_q) - sent == round(0.1 / DT) and control.command_register == 11


def test_joint_space_move_and_twist() -> None:
    arm, control, _, clock = make_arm()
    target = arm.tool_pose().translated_local([0.1, 0.05, -0.05])
    arm.move_tool_joint_space(target, linear_speed=0.2, angular_speed=0.5)
    run(arm, clock, 4.0)
    assert arm.motion_state() is MotionState.REACHED, arm.fault()
    assert arm.tool_pose().error_to(target)[0] < 1e-3
    p0 = arm.tool_pose().translation.copy()
    arm.servo_twist(np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0]))
    run(arm, clock, 0.5)
    moved = arm.tool_pose().translation - p0
    axis = arm.tool_pose().rotation[:, 2]
    assert float(moved @ axis) == pytest.approx(0.025, abs=2e-3)
    arm.stop()
    run(arm, clock, 0.5)
    assert arm.motion_state() is MotionState.IDLE
    last = np.array(control.servo_q[-5:])
    assert np.allclose(last, last[0])  # holding: the same setpoint


def test_rejected_commands_send_nothing_and_fault_with_the_data() -> None:
    arm, control, _, clock = make_arm()
    run(arm, clock, 0.02)
    n = len(control.servo_q)
    arm.move_tool(Pose.from_translation([0.2, 0.2, 1.5]), linear_speed=0.1, angular_speed=0.5)
    fault = arm.fault()
    assert fault is not None and "workspace" in fault.reason and fault.evidence["z"] == 1.5
    run(arm, clock, 0.02)
    assert len(control.servo_q) == n and "servoStop" in control.calls
    assert arm.motion_state() is MotionState.FAULT
    arm.clear_fault()
    arm.move_tool(arm.tool_pose(), linear_speed=0.5, angular_speed=0.5)
    assert arm.violations[-1].check == "tcp_speed"


@pytest.mark.parametrize(("inject", "kind", "reason"), [
    (lambda r: setattr(r, "protective", True), FaultKind.PROTECTIVE_STOP, "protective stop"),
    (lambda r: setattr(r, "emergency", True), FaultKind.EMERGENCY_STOP, "emergency stop"),
    (lambda r: setattr(r, "connected", False), FaultKind.LOST_LINK, "lost link"),
    (lambda r: setattr(r, "program_running", False), FaultKind.WATCHDOG,
     "control script not running"),
    (lambda r: setattr(r, "force_base", np.array([0.0, 0.0, 90.0, 0.0, 0.0, 0.0])),
     FaultKind.SAFETY_ENVELOPE, "force"),
])
def test_controller_faults_stop_the_stream(inject: object, kind: FaultKind, reason: str) -> None:
    arm, control, receive, clock = make_arm()
    arm.servo_twist(np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]))
    run(arm, clock, 0.05)
    n = len(control.servo_q)
    inject(receive)  # type: ignore[operator]
    run(arm, clock, 0.05)
    fault = arm.fault()
    assert fault is not None and fault.kind is kind and reason in fault.reason
    assert arm.motion_state() is MotionState.FAULT
    assert len(control.servo_q) <= n + 1  # at most the setpoint of the cycle in flight
    if kind is FaultKind.LOST_LINK:  # nothing to command: the controller's watchdog stops it
        assert "servoStop" not in control.calls
    else:
        assert control.calls[:2] == ["servoStop", "stopJ"]


def test_stale_data_is_detected_from_the_timestamp() -> None:
    arm, _, receive, clock = make_arm(stale_timeout=0.05)
    run(arm, clock, 0.02)
    receive.advance = False
    cycle_until_faulted(arm, clock)
    fault = arm.fault()
    assert fault is not None and fault.kind is FaultKind.STALE_DATA
    assert fault.evidence["stale_for"] > 0.05


def test_rejected_and_slow_servo_commands() -> None:
    arm, control, _, clock = make_arm()
    control.accept = False
    run(arm, clock, 0.01)
    fault = arm.fault()
    assert fault is not None and fault.kind is FaultKind.COMMAND_REFUSED
    assert "servoJ rejected" in fault.reason
    arm2, control2, _, clock2 = make_arm(command_timeout=0.02)
    control2.servo_delay = 0.05
    run(arm2, clock2, 0.004)
    fault = arm2.fault()
    assert fault is not None and fault.kind is FaultKind.COMMAND_TIMEOUT
    assert fault.reason.startswith("command timeout: servoJ took")
    assert fault.evidence["limit"] == 0.02


def test_a_servo_command_still_blocked_is_reported_before_it_returns() -> None:
    """The tree sees the timeout while ur_rtde is still waiting, not when it gives up."""
    arm, control, _, clock = make_arm(command_timeout=0.05)
    blocked, release = hang(control, "servoJ")
    cycle = threading.Thread(target=arm.servo_cycle)
    cycle.start()
    try:
        assert blocked.wait(5.0)
        # Polled from this (the tree's) thread while servoJ stays blocked: the fault
        # appears once the call has been in flight past the limit, not on its return.
        deadline = time.monotonic() + 10.0
        while arm.motion_state() is not MotionState.FAULT and time.monotonic() < deadline:
            assert cycle.is_alive()
            time.sleep(0.001)
        assert arm.motion_state() is MotionState.FAULT
        fault = arm.fault()
        assert fault is not None and cycle.is_alive()  # servoJ has not returned
        assert fault.reason.startswith("command timeout: servoJ has not returned after")
        assert fault.evidence["elapsed"] > 0.05 and fault.evidence["limit"] == 0.05
    finally:
        release.set()
        cycle.join(5.0)
    run(arm, clock, 0.01)  # once it returns, the first reason stays
    fault = arm.fault()
    assert fault is not None and "has not returned" in fault.reason
    assert len(control.servo_q) == 1  # nothing streamed after the fault


def recover_until_ready(arm: UrRtdeArm, clock: ManualClock, limit: float = 2.0) -> int:
    """Call recover() between servo cycles until it says ready; the number of calls."""
    calls = 0
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        calls += 1
        if arm.recover():
            return calls
        run(arm, clock, 0.004)
        time.sleep(0.005)
    raise AssertionError(f"not recovered after {calls} calls: {arm.fault()}")


def test_recover_unlocks_a_protective_stop_after_the_delay_and_restarts_the_script() -> None:
    clients: list[FakeDashboard] = []
    arm, control, receive, clock = make_arm(dashboard=clients, protective_unlock_delay=0.2)
    assert arm.recover()  # no fault: ready at once, nothing sent
    assert not clients and "reuploadScript" not in control.calls
    arm.servo_twist(np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]))
    run(arm, clock, 0.02)
    receive.protective = True
    run(arm, clock, 0.01)
    assert arm.fault() is not None and arm.fault().reason == "protective stop"
    t_fault = receive.timestamp  # the delay runs on the controller's clock
    assert not arm.recover() and not clients  # too early: the controller would refuse
    recover_until_ready(arm, clock)
    assert receive.timestamp - t_fault >= 0.2
    assert clients[0].answers == ["Protective stop releasing"]
    assert control.calls.count("reuploadScript") == 1 and control.watchdog_hz == 2.0
    assert arm.fault() is None and arm.motion_state() is MotionState.IDLE
    n = len(control.servo_q)
    arm.servo_twist(np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0]))
    run(arm, clock, 0.02)
    assert len(control.servo_q) > n  # streaming again
    arm.close()
    assert clients[0].answers[-1] == "disconnect"


def test_a_refused_unlock_is_asked_again_then_reported() -> None:
    """Refused as too early: asked again while the controller's own 5 s rule may explain
    it (its clock can run behind the RTDE timestamps), reported once it cannot."""
    clients: list[FakeDashboard] = []
    arm, _, receive, clock = make_arm(dashboard=clients, dashboard_refusals=3,
                                      protective_unlock_delay=0.2)
    receive.protective = True
    run(arm, clock, 0.01)
    assert arm.fault() is not None and arm.fault().kind is FaultKind.PROTECTIVE_STOP
    for _ in range(200):
        if arm.recover():
            break
        run(arm, clock, 0.01)
    assert arm.fault() is None and clients[0].refused == 3
    assert clients[0].answers[0] == "Protective stop releasing"
    arm2, _, receive2, clock2 = make_arm(dashboard_refusals=10**6, protective_unlock_delay=0.2)
    receive2.protective = True
    run(arm2, clock2, 0.01)
    calls = 0
    with pytest.raises(RecoveryError, match="refused to unlock the protective stop"):
        while calls < 1000:
            calls += 1
            arm2.recover()
            run(arm2, clock2, 0.01)
    assert calls > 1  # asked again before giving up
    assert arm2.fault() is not None and arm2.fault().kind is FaultKind.PROTECTIVE_STOP


def test_recover_restarts_a_stopped_script_and_clears_software_faults() -> None:
    arm, control, receive, clock = make_arm()
    receive.program_running = False  # the RTDE watchdog fired
    run(arm, clock, 0.01)
    assert arm.fault() is not None and "control script not running" in arm.fault().reason
    recover_until_ready(arm, clock)
    assert control.calls.count("reuploadScript") == 1 and arm.fault() is None
    arm.move_tool(Pose.from_translation([0.2, 0.2, 1.5]), linear_speed=0.1, angular_speed=0.5)
    assert "workspace" in arm.fault().reason
    assert arm.recover() and arm.fault() is None  # the script still runs: just cleared
    assert control.calls.count("reuploadScript") == 1


def test_recover_refuses_an_emergency_stop() -> None:
    arm, control, receive, clock = make_arm()
    run(arm, clock, 0.01)
    receive.emergency = True
    run(arm, clock, 0.01)
    with pytest.raises(RecoveryError, match="release the e-stop"):
        arm.recover()
    assert arm.fault() is not None and arm.fault().kind is FaultKind.EMERGENCY_STOP
    assert "reconnect" not in control.calls and "reuploadScript" not in control.calls


def cycle_until_faulted(arm: UrRtdeArm, clock: ManualClock, limit: float = 5.0) -> None:
    """Run servo cycles (the clock stepping DT each) until the arm latches a fault, or
    `limit` [s] of wall time has passed (the receive thread delivers on its own)."""
    deadline = time.monotonic() + limit
    while arm.fault() is None and time.monotonic() < deadline:
        clock.t += DT
        arm.servo_cycle()
        time.sleep(0.002)


def recover_link(arm: UrRtdeArm, clock: ManualClock, limit: float = 20.0) -> int:
    """Call recover() until ready, waiting on the reconnect thread in between."""
    calls = 0
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        calls += 1
        if arm.recover():
            return calls
        job = arm._reconnect_job
        if job is not None and job.thread is not None:
            job.thread.join(limit)
        else:
            run(arm, clock, 0.004)
            time.sleep(0.01)  # between reconnect attempts (0.5 s apart)
    raise AssertionError(f"not recovered after {calls} calls: {arm.fault()}")


def test_recover_reconnects_after_a_lost_link_and_holds_the_measured_pose() -> None:
    arm, control, receive, clock = make_arm()
    arm.servo_twist(np.array([0.02, 0.0, 0.0, 0.0, 0.0, 0.0]))
    run(arm, clock, 0.02)
    receive.connected = control.connected = False  # the cable is pulled
    receive.program_running = False  # the controller's watchdog stopped the script
    run(arm, clock, 0.01)
    fault = arm.fault()
    assert fault is not None and fault.kind is FaultKind.LOST_LINK
    sent = len(control.servo_q)
    # Meanwhile the arm coasted (or the controller restarted) elsewhere.
    moved = Q_HOME + np.array([0.02, -0.01, 0.0, 0.0, 0.0, 0.01])
    control.servo_q.append(list(moved))
    recover_link(arm, clock)
    assert receive.reconnects == 1 and control.calls.count("reconnect") == 1
    assert control.watchdog_hz == 2.0 and arm.fault() is None
    assert arm.motion_state() is MotionState.IDLE
    run(arm, clock, 0.01)
    # No jump: the stream restarts at the measured joints, not the last setpoint.
    assert np.allclose(control.servo_q[sent + 1], moved)
    arm.servo_twist(np.array([0.0, 0.02, 0.0, 0.0, 0.0, 0.0]))
    run(arm, clock, 0.02)
    step = np.abs(np.diff(np.array(control.servo_q[sent + 1:]), axis=0)).max()
    assert step < 0.01 and arm.fault() is None  # streaming again, in small steps
    arm.close()
    assert "stopScript" in control.calls  # healthy again: the script is ended on close


def unplug(reconnect_timeout: float) -> tuple[UrRtdeArm, FakeReceive, ManualClock]:
    """An arm that ran briefly, then lost its controller for good (cable out, unreachable)."""
    arm, control, receive, clock = make_arm(reconnect_timeout=reconnect_timeout)
    run(arm, clock, 0.01)
    receive.connected = control.connected = False
    receive.reachable = False
    run(arm, clock, 0.01)
    return arm, receive, clock


def test_a_crash_in_ur_rtde_is_a_lost_link_and_recover_builds_a_fresh_interface() -> None:
    """ur_rtde 1.6.5 can crash its process when the link drops (docs/hardware.md, "Lost
    links and ur_rtde crashes"): the control interface lives in a child process, so the
    crash ends that process, not this one, and recover() builds a fresh interface in a
    fresh process (ur_rtde's reconnect() is never called on the old one)."""
    receive = FakeReceive()
    clients: list[RtdeClient] = []

    def control_factory(config: object) -> RtdeClient:
        clients.append(RtdeClient("rtde_child_fakes:CrashingControl", (30,),
                                  what="test_arm control interface (127.0.0.1)"))
        return clients[-1]

    clock = ManualClock()
    arm = UrRtdeArm(arm_config(), SafetyEnvelope(LIMITS), clock,
                    control_factory=control_factory, receive_factory=lambda c: receive,
                    autostart=False)
    try:
        _, _, first = clients[0].counts()
        run(arm, clock, 0.1)  # holding streams a servoJ every cycle: the 30th crashes
        fault = arm.fault()
        assert fault is not None and fault.kind is FaultKind.LOST_LINK
        assert "servoJ failed: test_arm control interface (127.0.0.1): the ur_rtde client " \
               "process ended (killed by SIGSEGV)" in fault.reason
        recover_link(arm, clock)
        assert arm.fault() is None and receive.reconnects == 1
        run(arm, clock, 0.02)
        servos, watchdog_hz, second = clients[0].counts()
        assert second != first and clients[0].starts == 2 and len(clients) == 1
        assert watchdog_hz == 2.0 and servos == 10 and arm.fault() is None  # streaming again
    finally:
        arm.close()
    assert not clients[0].alive  # close() ended the child


def test_recover_keeps_trying_an_unreachable_controller_then_says_so() -> None:
    arm, receive, clock = unplug(reconnect_timeout=1.0)
    assert arm.fault() is not None and arm.fault().kind is FaultKind.LOST_LINK
    with pytest.raises(RecoveryError, match=r"could not reconnect within 1 s \(.*Could not "
                                            r"connect.*check the cable"):
        recover_link(arm, clock)
    assert arm.fault() is not None and arm.fault().kind is FaultKind.LOST_LINK
    receive.reachable = True  # plugged in again: a later RecoverArm reconnects
    recover_link(arm, clock)
    assert arm.fault() is None and receive.reconnects == 1


def test_close_destroys_the_ur_rtde_interfaces_while_the_arm_is_still_referenced() -> None:
    """ur_rtde 1.6.5's destructors sleep 0.5 s each holding the GIL: run whenever the last
    reference to a closed arm goes (a garbage collection pass in a later test, a tree
    still holding it), they stall every Python thread, another arm's servo thread too,
    long enough for that arm's RTDE watchdog to stop its control script. close() ends them."""
    refs: list[weakref.ref[Any]] = []

    def made(fake: Any) -> Any:  # only the arm holds the fakes
        refs.append(weakref.ref(fake))
        return fake

    arm = UrRtdeArm(arm_config(), SafetyEnvelope(LIMITS), ManualClock(),
                    control_factory=lambda c: made(FakeControl()),
                    receive_factory=lambda c: made(FakeReceive()), autostart=False)
    arm.servo_cycle()
    assert all(r() is not None for r in refs)
    arm.close()
    assert [r() for r in refs] == [None, None]  # gone at close(), the arm still referenced
    arm.close()  # and closing twice stays safe


def test_a_failed_reconnect_leaves_no_reference_cycle_holding_the_arm() -> None:
    """The reconnect thread's error must not keep its own frame (and so the arm) alive."""
    arm, _, _ = unplug(reconnect_timeout=5.0)
    gc.disable()  # only reference counting may free the arm
    try:
        assert not arm.recover()  # starts the reconnect thread
        job = arm._reconnect_job
        assert job is not None and job.thread is not None
        job.thread.join(5.0)
        assert isinstance(job.error, RuntimeError)  # the controller could not be reached
        del job
        assert not arm.recover()  # the failed attempt is concluded: retried later
        arm.close()
        ref = weakref.ref(arm)
        del arm
        assert ref() is None
    finally:
        gc.enable()


def test_a_stale_receive_interface_is_disconnected_before_it_reconnects() -> None:
    arm, control, receive, clock = make_arm(stale_timeout=0.05)
    run(arm, clock, 0.01)
    receive.advance = False
    cycle_until_faulted(arm, clock)
    assert arm.fault() is not None and arm.fault().kind is FaultKind.STALE_DATA
    receive.advance = True
    recover_link(arm, clock)  # FakeReceive.reconnect() refuses a live interface
    assert receive.reconnects == 1 and "reconnect" not in control.calls
    assert arm.fault() is None


def test_wrench_is_reported_in_the_tool_frame() -> None:
    base = Pose(rotation_about([0, 0, 1], 0.7), np.array([0.1, 0.2, 0.0]))
    arm, _, receive, clock = make_arm(base_pose_world=base)
    f_base = np.array([3.0, -4.0, 5.0, 0.1, 0.2, -0.3])
    receive.force_base = f_base
    run(arm, clock, 0.01)
    R_world_tool = arm.tool_pose().rotation
    R_base_tool = base.rotation.T @ R_world_tool
    w = arm.wrench_tool()
    assert np.allclose(R_base_tool @ w[:3], f_base[:3])
    assert np.allclose(R_base_tool @ w[3:], f_base[3:])
    # The tool pose is in the world frame: the base calibration applies.
    plain = DiffIK(build_pinocchio_model(pose_tool0_tcp=Pose.from_translation([0, 0, 0.15])))
    assert np.allclose(arm.tool_pose().matrix(), (base @ plain.fk(Q_HOME)).matrix())


def test_close_stops_the_script_only_over_a_live_link() -> None:
    arm, control, _, _ = make_arm()
    arm.close()
    assert control.calls[-2:] == ["stopScript", "disconnect"]
    arm.close()  # twice is fine
    arm2, control2, receive2, clock2 = make_arm()
    receive2.connected = False
    run(arm2, clock2, 0.01)
    arm2.close()
    assert "stopScript" not in control2.calls and control2.calls[-1] == "disconnect"


def test_close_never_disconnects_under_a_blocked_call(monkeypatch: pytest.MonkeyPatch
                                                      ) -> None:
    """Disconnecting ur_rtde while another thread is inside servoJ is a use after free."""
    monkeypatch.setattr(ur_arm, "_CLOSE_JOIN_TIMEOUT", 0.2)
    control, receive = fake_pair()
    blocked, release = hang(control, "servoJ")
    arm = UrRtdeArm(arm_config(), SafetyEnvelope(LIMITS), MonotonicClock(),
                    control_factory=lambda c: control, receive_factory=lambda c: receive)
    thread = arm._thread
    assert thread is not None and blocked.wait(5.0)
    arm.close()  # the servo thread does not end within the (shortened) join timeout
    assert thread.is_alive()
    assert "disconnect" not in control.calls and receive.connected
    release.set()
    thread.join(5.0)
    assert not thread.is_alive()
    arm.close()  # again, once the call has returned: now it disconnects
    assert control.calls[-1] == "disconnect" and not receive.connected


def test_recover_waits_for_the_stop_commands_of_the_servo_thread() -> None:
    """The control interface sees one caller at a time: no upload during servoStop."""
    arm, control, receive, clock = make_arm()
    blocked, release = hang(control, "servoStop")
    run(arm, clock, 0.01)
    receive.program_running = False  # the script stopped: the servo thread sends its stops
    cycle = threading.Thread(target=arm.servo_cycle)
    cycle.start()
    assert blocked.wait(5.0)
    # recover() must queue on the control lock: see it try, then check it waits there.
    waiting = threading.Event()
    lock = arm._control_lock

    class Watched:
        def __enter__(self) -> None:
            if not lock.acquire(blocking=False):
                waiting.set()
                lock.acquire()

        def __exit__(self, *exc: object) -> None:
            lock.release()

    arm._control_lock = Watched()  # type: ignore[assignment]
    recovering = threading.Thread(target=arm.recover)
    recovering.start()
    try:
        assert waiting.wait(5.0)  # recover() reached the lock the servo thread holds
        assert recovering.is_alive() and "reuploadScript" not in control.calls
    finally:
        release.set()
        cycle.join(5.0)
        recovering.join(5.0)
    assert control.calls == ["servoStop", "stopJ", "reuploadScript"]
