"""The safety envelope: limits validation, each check, the guarded arm, and a command fuzz."""

from __future__ import annotations

import math

import numpy as np
import pytest
from ur_arm_fakes import LIMITS, Q_HOME, ManualClock, arm_config, fake_pair

from bt_cable.errors import ConfigurationError
from bt_cable.robots.hardware.safety import (
    EnvelopeGuardedArm,
    SafetyEnvelope,
    SafetyLimits,
    SafetyViolation,
)
from bt_cable.robots.hardware.ur_arm import UrRtdeArm
from bt_cable.robots.ik.diff_ik import DiffIK
from bt_cable.robots.interface import Arm, Fault, MotionState
from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

BOX_MIN = np.array(LIMITS.workspace_min)
BOX_MAX = np.array(LIMITS.workspace_max)


@pytest.fixture(scope="module")
def kinematics() -> DiffIK:
    model = build_pinocchio_model(pose_tool0_tcp=Pose.from_translation([0.0, 0.0, 0.15]))
    return DiffIK(model, frame="tcp")


@pytest.fixture()
def envelope(kinematics: DiffIK) -> SafetyEnvelope:
    return SafetyEnvelope(LIMITS, kinematics, arm="left")


# -- SafetyLimits -----------------------------------------------------------------------
def test_limits_defaults_come_from_the_ur5e_model() -> None:
    assert LIMITS.joint_min[2] == pytest.approx(-math.pi)
    assert LIMITS.joint_max[0] == pytest.approx(2 * math.pi)
    assert LIMITS.max_tcp_speed == 0.25
    assert LIMITS.max_force == 60.0


@pytest.mark.parametrize(("kwargs", "message"), [
    ({"workspace_min": (0, 0, 0), "workspace_max": (1, -1, 1)}, "workspace_min.y = 0.0 must be"),
    ({"workspace_min": (0, 0), "workspace_max": (1, 1, 1)}, "workspace_min [m] must be 3"),
    ({"workspace_min": (0, 0, math.nan), "workspace_max": (1, 1, 1)}, "finite"),
    ({"max_tcp_speed": 0.0}, "max_tcp_speed must be a finite number > 0"),
    ({"max_force": -1.0}, "max_force must be"),
    ({"max_joint_speed": 4.0}, "exceeds the UR5e's joint speed limit"),
    ({"joint_min": (-7.0, 0, 0, 0, 0, 0), "joint_max": (1, 1, 1, 1, 1, 1)}, "exceed the UR5e"),
])
def test_limits_reject_bad_values(kwargs: dict[str, object], message: str) -> None:
    values: dict[str, object] = {"workspace_min": (0, 0, 0), "workspace_max": (1, 1, 1)}
    values.update(kwargs)
    with pytest.raises(ConfigurationError, match=message.replace("[", r"\[").replace(
            "]", r"\]")):
        SafetyLimits(**values)  # type: ignore[arg-type]


# -- each check -------------------------------------------------------------------------
def test_workspace_violation_carries_the_point_and_the_box(envelope: SafetyEnvelope) -> None:
    with pytest.raises(SafetyViolation) as info:
        envelope.check_tool_target(Pose.from_translation([0.2, 0.95, 0.3]))
    v = info.value
    assert v.check == "workspace" and v.arm == "left"
    assert v.value == pytest.approx((0.2, 0.95, 0.3))
    assert v.limit == (*LIMITS.workspace_min, *LIMITS.workspace_max)
    assert "y=0.9500" in str(v) and str(v).startswith("left: safety: workspace")
    fault = v.to_fault()
    assert fault.evidence["y"] == pytest.approx(0.95)
    envelope.check_tool_target(Pose.from_translation([0.2, 0.5, 0.3]))  # inside: no error


def test_joint_limit_and_joint_target(envelope: SafetyEnvelope) -> None:
    q = Q_HOME.copy()
    q[2] = 3.5  # beyond the elbow's +-pi
    with pytest.raises(SafetyViolation) as info:
        envelope.check_joint_target(q)
    assert info.value.check == "joint_limit" and info.value.detail["joint"] == 2.0
    envelope.check_joint_target(Q_HOME)
    q_far = np.array([0.0, -math.pi / 2, 0.0, -math.pi / 2, 0.0, 0.0])  # straight up: z 1.08 m
    with pytest.raises(SafetyViolation, match="workspace: TCP of joint target"):
        envelope.check_joint_target(q_far)


def test_speeds_twist_and_wrench(envelope: SafetyEnvelope) -> None:
    envelope.check_speeds(0.25, 1.0)
    with pytest.raises(SafetyViolation) as info:
        envelope.check_speeds(0.3, 0.5)
    assert (info.value.check, info.value.value, info.value.limit) == ("tcp_speed", 0.3, 0.25)
    with pytest.raises(SafetyViolation, match="tcp_angular_speed"):
        envelope.check_speeds(0.1, 1.5)
    with pytest.raises(SafetyViolation, match="finite and > 0"):
        envelope.check_speeds(math.nan, 0.5)
    pose = Pose.from_translation([0.0, 0.0, 0.5])
    envelope.check_twist([0.0, 0.0, 0.2, 0.0, 0.0, 0.5], pose)
    with pytest.raises(SafetyViolation) as info:
        envelope.check_twist([0.2, 0.2, 0.0, 0.0, 0.0, 0.0], pose)
    assert info.value.check == "tcp_speed" and info.value.value == pytest.approx(0.2828, 1e-3)
    edge = Pose.from_translation([0.0, 0.0, 0.99])
    with pytest.raises(SafetyViolation, match="ahead"):
        envelope.check_twist([0.0, 0.0, 0.2, 0, 0, 0], edge, horizon=0.1)
    envelope.check_wrench([10.0, 0.0, -50.0, 1.0, 0.0, 0.0])
    with pytest.raises(SafetyViolation) as info:
        envelope.check_wrench([40.0, 0.0, -50.0, 0.0, 0.0, 0.0])
    assert info.value.check == "force" and info.value.value == pytest.approx(math.hypot(40, 50))
    with pytest.raises(SafetyViolation, match="torque"):
        envelope.check_wrench([0.0, 0.0, 0.0, 5.0, 5.0, 0.0])


def test_streamed_steps(envelope: SafetyEnvelope, kinematics: DiffIK) -> None:
    dt = 0.002
    q1 = Q_HOME + np.array([0.0005, 0, 0, 0, 0, 0])
    pose = envelope.check_joint_step(Q_HOME, q1, dt)
    assert pose.error_to(kinematics.fk(q1))[0] == pytest.approx(0.0)
    with pytest.raises(SafetyViolation) as info:
        envelope.check_joint_step(Q_HOME, Q_HOME + np.array([0.01, 0, 0, 0, 0, 0]), dt)
    assert info.value.check == "joint_speed" and info.value.value == pytest.approx(5.0)
    # 0.9 rad/s on the wrist is fine for the joints but moves the TCP too fast? Check TCP.
    T0 = kinematics.fk(Q_HOME)
    with pytest.raises(SafetyViolation) as info:
        envelope.check_tool_step(T0, T0.translated_local([0.001, 0.0, 0.0]), dt)
    assert info.value.check == "tcp_speed" and info.value.value == pytest.approx(0.5)
    with pytest.raises(SafetyViolation, match="tcp_angular_speed"):
        envelope.check_tool_step(T0, T0.rotated_local([0, 0, 1], 0.01), dt)
    envelope.check_joint_path(Q_HOME, Q_HOME + 0.1)


def test_joint_checks_need_kinematics() -> None:
    with pytest.raises(ConfigurationError, match="needs kinematics"):
        SafetyEnvelope(LIMITS).check_joint_target(Q_HOME)


# -- the guarded arm --------------------------------------------------------------------
class RecordingArm(Arm):
    """A SimArm-like fake: records commands, holds a pose, reports a wrench."""

    def __init__(self) -> None:
        self.name = "fake"
        self.pose = Pose.from_translation([0.3, 0.0, 0.4])
        self.wrench = np.zeros(6)
        self.commands: list[tuple[str, object, float, float]] = []
        self.stops = 0
        self.state = MotionState.IDLE

    def tool_pose(self) -> Pose:
        return self.pose

    def move_tool(self, target_world: Pose, *, linear_speed: float,
                  angular_speed: float) -> None:
        self.commands.append(("move_tool", target_world, linear_speed, angular_speed))
        self.state = MotionState.MOVING

    def move_tool_joint_space(self, target_world: Pose, *, linear_speed: float,
                              angular_speed: float) -> None:
        self.commands.append(("move_joint", target_world, linear_speed, angular_speed))
        self.state = MotionState.MOVING

    def servo_twist(self, twist_tool: np.ndarray) -> None:
        self.commands.append(("twist", np.array(twist_tool), 0.0, 0.0))
        self.state = MotionState.MOVING

    def motion_state(self) -> MotionState:
        return self.state

    def wrench_tool(self) -> np.ndarray:
        return self.wrench

    def stop(self) -> None:
        self.stops += 1
        self.state = MotionState.IDLE

    def fault(self) -> Fault | None:
        return None


def test_guarded_arm_forwards_valid_and_stops_on_violation() -> None:
    inner = RecordingArm()
    arm = EnvelopeGuardedArm(inner, SafetyEnvelope(LIMITS))
    target = Pose.from_translation([0.3, 0.1, 0.4])
    arm.move_tool(target, linear_speed=0.1, angular_speed=0.5)
    assert len(inner.commands) == 1 and arm.motion_state() is MotionState.MOVING
    arm.move_tool(Pose.from_translation([0.3, 0.1, 1.4]), linear_speed=0.1, angular_speed=0.5)
    assert len(inner.commands) == 1  # not forwarded
    assert inner.stops == 1
    assert arm.motion_state() is MotionState.FAULT
    fault = arm.fault()
    assert fault is not None and fault.reason.startswith("fake: safety: workspace")
    assert fault.evidence["z"] == pytest.approx(1.4)
    # Latched: a valid command is refused too until the fault is cleared.
    arm.move_tool(target, linear_speed=0.1, angular_speed=0.5)
    assert len(inner.commands) == 1
    arm.clear_fault()
    arm.move_tool(target, linear_speed=0.1, angular_speed=0.5)
    assert len(inner.commands) == 2
    # recover(): the wrapped arm first (it has no fault here), then the guard's own.
    arm.move_tool(Pose.from_translation([0.3, 0.1, 1.4]), linear_speed=0.1, angular_speed=0.5)
    assert arm.fault() is not None and arm.recover() and arm.fault() is None
    arm.move_tool(target, linear_speed=0.1, angular_speed=0.5)
    assert len(inner.commands) == 3


def test_guarded_arm_monitors_wrench_and_measured_pose() -> None:
    inner = RecordingArm()
    arm = EnvelopeGuardedArm(inner, SafetyEnvelope(LIMITS))
    arm.servo_twist(np.array([0.0, 0.0, 0.05, 0.0, 0.0, 0.0]))
    assert arm.motion_state() is MotionState.MOVING
    inner.wrench = np.array([0.0, 0.0, -80.0, 0.0, 0.0, 0.0])
    assert arm.wrench_tool()[2] == -80.0
    assert arm.motion_state() is MotionState.FAULT
    assert arm.violations[0].check == "force" and inner.stops == 1
    # Measured pose leaving the box while moving.
    inner2 = RecordingArm()
    arm2 = EnvelopeGuardedArm(inner2, SafetyEnvelope(LIMITS))
    arm2.move_tool(Pose.from_translation([0.5, 0.0, 0.4]), linear_speed=0.1, angular_speed=0.5)
    inner2.pose = Pose.from_translation([0.95, 0.0, 0.4])  # pushed out of the box
    assert arm2.motion_state() is MotionState.FAULT
    assert arm2.violations[0].check == "workspace"


def test_guarded_arm_rejects_fast_twists_and_speeds() -> None:
    inner = RecordingArm()
    arm = EnvelopeGuardedArm(inner, SafetyEnvelope(LIMITS))
    arm.servo_twist(np.array([0.0, 0.3, 0.0, 0.0, 0.0, 0.0]))
    assert arm.violations[-1].check == "tcp_speed" and not inner.commands
    arm.clear_fault()
    arm.move_tool_joint_space(Pose.from_translation([0.3, 0.1, 0.4]), linear_speed=0.1,
                              angular_speed=2.0)
    assert arm.violations[-1].check == "tcp_angular_speed" and not inner.commands


# -- fuzz -------------------------------------------------------------------------------
def _random_pose(rng: np.random.Generator, outside: bool) -> Pose:
    lo, hi = BOX_MIN - (0.5 if outside else 0.0), BOX_MAX + (0.5 if outside else 0.0)
    axis = rng.normal(size=3)
    return Pose.from_translation(rng.uniform(lo, hi)).rotated_local(axis, rng.uniform(-1, 1))


def _inside(p: np.ndarray) -> bool:
    return bool(np.all(p >= BOX_MIN - 1e-9) and np.all(p <= BOX_MAX + 1e-9))


def test_fuzz_guarded_arm_10000_commands() -> None:
    """10,000 primitive-like commands: every forwarded one is inside, every other reported."""
    rng = np.random.default_rng(12345)
    inner = RecordingArm()
    arm = EnvelopeGuardedArm(inner, SafetyEnvelope(LIMITS), twist_horizon=0.1)
    rejected = 0
    for _ in range(10_000):
        kind = rng.integers(3)
        before_cmds, before_viol = len(inner.commands), len(arm.violations)
        speed = float(rng.choice([rng.uniform(0.001, 0.25), rng.uniform(0.25, 1.0),
                                  -0.1, math.nan]))
        ang = float(rng.uniform(0.01, 1.5))
        if kind == 0:
            arm.move_tool(_random_pose(rng, bool(rng.random() < 0.3)), linear_speed=speed,
                          angular_speed=ang)
        elif kind == 1:
            arm.move_tool_joint_space(_random_pose(rng, bool(rng.random() < 0.3)),
                                      linear_speed=speed, angular_speed=ang)
        else:
            tw = rng.normal(scale=0.15, size=6)
            arm.servo_twist(tw)
        forwarded = len(inner.commands) > before_cmds
        reported = len(arm.violations) > before_viol
        assert forwarded != reported  # exactly one of the two
        if forwarded:
            name, what, lin, angular = inner.commands[-1]
            if name == "twist":
                tw = np.asarray(what)
                assert np.linalg.norm(tw[:3]) <= LIMITS.max_tcp_speed * (1 + 1e-6)
                assert np.linalg.norm(tw[3:]) <= LIMITS.max_tcp_angular_speed * (1 + 1e-6)
                assert _inside(inner.pose.translation + tw[:3] * 0.1)
            else:
                assert isinstance(what, Pose) and _inside(what.translation)
                assert 0.0 < lin <= LIMITS.max_tcp_speed
                assert 0.0 < angular <= LIMITS.max_tcp_angular_speed
        else:
            rejected += 1
            assert arm.fault() is not None and arm.motion_state() is MotionState.FAULT
            arm.clear_fault()
    assert 1000 < rejected < 9000  # both kinds were exercised


def test_fuzz_ur_arm_setpoints_stay_inside_the_envelope() -> None:
    """Commands through UrRtdeArm: every servoJ setpoint that reached the fake is inside."""
    rng = np.random.default_rng(7)
    control, receive = fake_pair()
    clock = ManualClock()
    config = arm_config()
    arm = UrRtdeArm(config, SafetyEnvelope(LIMITS), clock,
                    control_factory=lambda c: control, receive_factory=lambda c: receive,
                    autostart=False)
    env = arm.envelope
    dt = 1.0 / config.frequency_hz
    q_prev = np.array(Q_HOME)
    checked = rejected = total = 0
    for i in range(800):
        kind = rng.integers(4)
        before = len(arm.violations)
        speed = float(rng.choice([rng.uniform(0.01, 0.25), rng.uniform(0.25, 0.6)]))
        start = arm.tool_pose()
        if kind == 0:
            target = start.translated_local(rng.normal(scale=0.2, size=3))
            arm.move_tool(target, linear_speed=speed, angular_speed=0.8)
        elif kind == 1 and i % 5 == 0:
            target = start.translated_local(rng.normal(scale=0.1, size=3))
            arm.move_tool_joint_space(target, linear_speed=speed, angular_speed=0.8)
        elif kind == 2:
            arm.servo_twist(rng.normal(scale=0.12, size=6))
        else:
            arm.stop()
        for _ in range(int(rng.integers(1, 11))):
            clock.t += dt
            arm.servo_cycle()
        for q in control.servo_q[checked:]:
            qa = np.asarray(q)
            env.check_joint_step(q_prev, qa, dt)  # raises if anything sent was outside
            q_prev = qa
            total += 1
        checked = len(control.servo_q)
        fault = arm.fault()
        if fault is not None:
            assert len(arm.violations) > before or fault.reason.startswith("IK")
            rejected += 1
            arm.clear_fault()
            control.servo_q.clear()
            checked = 0
            q_prev = arm.joint_positions()
    assert rejected > 20 and total > 1000
