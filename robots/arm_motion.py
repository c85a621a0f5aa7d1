"""The motion state both arms keep: mode, references, motion state and the latched fault.

The sim arm (`bt_cable.sim.arm`) and the UR arm (`bt_cable.robots.hardware.ur_arm`) take
the same commands (`Arm.move_tool`, `move_tool_joint_space`, `servo_twist`, `stop`) and
answer `motion_state()` and `fault()` the same way; this is that shared part. Each arm
only measures (its tool pose, its joints) and sends (MuJoCo servo controls, servoJ
setpoints). The time laws themselves are in `bt_cable.robots.trajectory`.

Not thread-safe: the UR arm calls it under its own lock; the sim arm has one thread.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from enum import Enum

import numpy as np
import numpy.typing as npt

from bt_cable.robots.interface import Fault, MotionState
from bt_cable.robots.pose import Pose
from bt_cable.robots.trajectory import JointPath, ToolPath

log = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]


class ArmMode(Enum):
    """What an arm is doing with its reference."""

    HOLD = "hold"  # keep the last setpoint
    PATH = "path"  # follow a straight tool path (`ToolPath`)
    JOINT = "joint"  # follow a joint-space move (`JointPath`)
    TWIST = "twist"  # integrate a tool-frame twist
    STOPPING = "stopping"  # ramp the setpoint speed down, then HOLD (the UR arm)


class ArmMotion:
    """An arm's current command, how far it got, and the fault that stopped it.

    Attributes:
        mode: What the reference does now.
        path: The tool path of PATH (kept while the arm holds after it).
        joint_path: The joint move of JOINT.
        twist_tool: The commanded twist of TWIST, in the tool frame [m/s, rad/s].
        twist_ref: The integrated tool reference of TWIST (T_world_tool).
        reached: The PATH or JOINT target was reached within tolerance.
        fault: The first fault since the last `clear_fault`, or None.
    """

    def __init__(self) -> None:
        self.mode = ArmMode.HOLD
        self.path: ToolPath | None = None
        self.joint_path: JointPath | None = None
        self.twist_tool: Array = np.zeros(6)
        self.twist_ref: Pose | None = None
        self.reached = False
        self.fault: Fault | None = None

    # -- commands ---------------------------------------------------------------------
    def follow_path(self, path: ToolPath) -> None:
        """Start following a straight tool path."""
        self.path = path
        self.mode = ArmMode.PATH
        self.reached = False

    def follow_joint_path(self, path: JointPath) -> None:
        """Start following a joint-space move."""
        self.joint_path = path
        self.mode = ArmMode.JOINT
        self.reached = False

    def follow_twist(self, twist_tool: Array, reference_now: Callable[[], Pose]) -> None:
        """Integrate `twist_tool` from now on, from where the reference is now (when the
        arm was not already following a twist)."""
        if self.mode is not ArmMode.TWIST:
            self.twist_ref = reference_now()
        self.twist_tool = np.asarray(twist_tool, dtype=float).reshape(6).copy()
        self.mode = ArmMode.TWIST
        self.reached = False

    def hold(self) -> None:
        """Keep the last setpoint: no path any more."""
        self.mode = ArmMode.HOLD
        self.path = None
        self.joint_path = None

    # -- references -------------------------------------------------------------------
    def reference(self, t: float, otherwise: Callable[[], Pose],
                  fk: Callable[[Array], Pose] | None = None) -> Pose:
        """Where the command wants the tool at time `t` [s] (T_world_tool).

        Args:
            t: Backend time [s].
            otherwise: The pose to give when the mode has no reference of its own (the
                measured pose in sim, the setpoint's on the UR).
            fk: Forward kinematics for a JOINT move's reference; None gives `otherwise`
                during joint moves too.
        """
        if self.mode is ArmMode.PATH and self.path is not None:
            return self.path.reference(t)[0]
        if self.mode is ArmMode.JOINT and self.joint_path is not None and fk is not None:
            q_ref, _ = self.joint_path.reference(t)
            return fk(q_ref)
        if self.mode is ArmMode.TWIST and self.twist_ref is not None:
            return self.twist_ref
        return otherwise()

    def advance_twist(self, dt: float) -> Pose:
        """Move the twist reference on by `dt` [s] of the commanded twist; the new one."""
        if self.twist_ref is None:
            raise ValueError("advance_twist needs a twist reference (follow_twist first)")
        tw = self.twist_tool
        ref = self.twist_ref.translated_local(tw[:3] * dt)
        if np.any(tw[3:]):
            ref = ref.rotated_local(tw[3:], float(np.linalg.norm(tw[3:])) * dt)
        self.twist_ref = ref
        return ref

    # -- state ------------------------------------------------------------------------
    def state(self) -> MotionState:
        """The `Arm.motion_state()` of this command."""
        if self.fault is not None:
            return MotionState.FAULT
        if self.mode in (ArmMode.PATH, ArmMode.JOINT):
            return MotionState.REACHED if self.reached else MotionState.MOVING
        if self.mode is ArmMode.TWIST:
            return MotionState.MOVING
        return MotionState.IDLE

    def latch(self, fault: Fault) -> bool:
        """Keep `fault` unless one is latched already (the first cause stays); whether it
        was kept."""
        if self.fault is not None:
            log.debug("fault not latched (%s stays): %s", self.fault.reason, fault.reason)
            return False
        self.fault = fault
        log.info("fault latched: %s (%s) %s", fault.reason, fault.kind.value, fault.evidence)
        return True

    def clear_fault(self) -> None:
        """Forget the latched fault."""
        self.fault = None


def within(pose: Pose, target: Pose, tolerance: tuple[float, float]) -> bool:
    """Whether `pose` is within (distance [m], angle [rad]) `tolerance` of `target`."""
    dp, dr = pose.error_to(target)
    return dp <= tolerance[0] and dr <= tolerance[1]


def joint_move_duration(distance: float, angle: float, q_start: Array, q_goal: Array, *,
                        linear_speed: float, angular_speed: float, joint_speed: float,
                        other: tuple[float, ...] = ()) -> float:
    """Duration of a joint-space move [s]: long enough that the tool's mean speeds stay
    below `linear_speed` [m/s] and `angular_speed` [rad/s] and the joints' below
    `joint_speed` [rad/s], and at least each of `other` (a backend's own limits) [s].

    Args:
        distance: Tool distance from start to target [m].
        angle: Tool rotation from start to target [rad].
        q_start: Joints at the start [rad].
        q_goal: Joints at the goal [rad].
        linear_speed: Largest mean tool speed [m/s].
        angular_speed: Largest mean tool rotation speed [rad/s].
        joint_speed: Largest mean joint speed [rad/s].
        other: Further lower bounds [s].
    """
    return max(distance / linear_speed, angle / angular_speed,
               float(np.max(np.abs(q_goal - q_start))) / joint_speed, *other)
