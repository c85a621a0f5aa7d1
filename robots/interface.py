"""The robot abstraction that leaves program against; sim and hardware implement it.

Every call here returns immediately. Motions are commands that the backend executes
while time passes (`Cell.advance`); leaves poll their progress on later ticks.

Frames: `world` is the cell base; each arm's `tool` frame has +z along the tool axis
(the chopstick prongs, or the transceiver's insertion direction); the target port's
frame has its origin at the centre of the port opening, +z pointing into the switch
(the insertion direction), +x horizontal to the right as seen from the robot and +y
down (right-handed, like the camera/image convention: "up" is port -y).
"""

from __future__ import annotations

import abc
from dataclasses import dataclass, field
from enum import Enum
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from bt_cable.errors import RecoveryError
from bt_cable.robots.pose import Pose

if TYPE_CHECKING:
    from bt_cable.robots.collision import PredictedCollision

Array = npt.NDArray[np.float64]


class Clock(abc.ABC):
    """The backend's clock: sim time in sim, a monotonic clock on hardware."""

    @abc.abstractmethod
    def now(self) -> float:
        """Current time [s]."""


class MotionState(Enum):
    """Progress of the last motion command given to an arm."""

    IDLE = "idle"  # no command yet, or stopped
    MOVING = "moving"  # tracking a pose target or a twist
    REACHED = "reached"  # pose target reached within tolerance
    FAULT = "fault"  # the arm cannot move: see Arm.fault()


class FaultKind(Enum):
    """What kind of fault stopped an arm, tool or sensor: what code decides on.

    The reason text beside it is for people; no code reads it.
    """

    PROTECTIVE_STOP = "protective stop"  # the controller's (UR) or the wrist force limit (sim)
    EMERGENCY_STOP = "emergency stop"  # a person must release it at the pendant
    IK_INFEASIBLE = "IK infeasible"  # the QP failed, or a joint-space target is unreachable
    SAFETY_ENVELOPE = "safety envelope"  # a command outside the configured limits, refused
    LOST_LINK = "lost link"  # a controller, gripper or servo stopped answering
    STALE_DATA = "stale data"  # the controller's timestamp stopped advancing
    COMMAND_TIMEOUT = "command timeout"  # a controller call blocked past its limit
    WATCHDOG = "watchdog"  # the control script stopped (its RTDE watchdog fired)
    COMMAND_REFUSED = "command refused"  # the controller refused a setpoint
    SERVO_THREAD = "servo thread error"  # an exception in the arm's own servo loop
    DEVICE_ERROR = "device error"  # a gripper fault code, a servo hardware error
    CABLE_SNAG = "cable snag"  # cables caught on the tool (sim)
    PHYSICS_DIVERGED = "physics diverged"  # the simulation blew up (sim)


@dataclass(frozen=True)
class Fault:
    """Why an arm, tool or sensor cannot continue.

    Attributes:
        kind: What kind of fault it is (decisions are made on this).
        reason: Short human-readable cause ("protective stop", "IK infeasible", ...).
        evidence: Measured values that support the reason.
    """

    kind: FaultKind
    reason: str
    evidence: dict[str, float] = field(default_factory=dict)


class Arm(abc.ABC):
    """A 6-DoF arm commanded by Cartesian motion of its tool frame."""

    name: str

    @abc.abstractmethod
    def tool_pose(self) -> Pose:
        """Measured pose of the tool frame in the world frame (T_world_tool)."""

    @abc.abstractmethod
    def move_tool(self, target_world: Pose, *, linear_speed: float,
                  angular_speed: float) -> None:
        """Start a straight-line Cartesian motion of the tool frame to `target_world`.

        Args:
            target_world: Goal pose of the tool frame in the world frame.
            linear_speed: Maximum TCP speed along the path [m/s].
            angular_speed: Maximum tool rotation speed [rad/s].

        Replaces any previous command. Progress is read from `motion_state()`.
        """

    @abc.abstractmethod
    def move_tool_joint_space(self, target_world: Pose, *, linear_speed: float,
                              angular_speed: float) -> None:
        """Start a joint-space motion (not a straight line) that ends with the tool at a pose.

        For free-space moves from far away (UR `moveJ` to an IK solution): the joints
        interpolate from where they are to an IK solution of `target_world` near the
        current configuration. It takes at least as long as a straight-line move at the
        given speeds [m/s, rad/s] would, and no joint exceeds its speed limit.

        Replaces any previous command. Progress is read from `motion_state()`; an
        unreachable target is a fault.
        """

    @abc.abstractmethod
    def servo_twist(self, twist_tool: Array) -> None:
        """Command a tool velocity [vx, vy, vz, wx, wy, wz] in the tool frame [m/s, rad/s].

        Held until the next command; a zero twist holds the current pose.
        """

    @abc.abstractmethod
    def motion_state(self) -> MotionState:
        """Progress of the current command."""

    @abc.abstractmethod
    def wrench_tool(self) -> Array:
        """Measured external wrench at the TCP, in the tool frame [N, N*m].

        Sign convention: the force the environment applies to the tool. Pushing the
        tool forward against an obstacle along +z reads a negative Fz.
        """

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop moving and hold position (decelerating within the arm's limits)."""

    @abc.abstractmethod
    def fault(self) -> Fault | None:
        """Why the arm cannot move (protective stop, lost link, IK infeasible), or None.

        A fault latches: the arm ignores motion commands until `recover()`.
        """

    def recover(self) -> bool:
        """Clear the latched fault so that the arm takes commands again, holding where it is.

        Not blocking for long: returns True once the arm is ready (at once without a
        fault), False while recovery must wait (a UR controller unlocks a protective
        stop only 5 s after it happened); call it again on a later tick. Whether to
        recover is the caller's decision (the `RecoverArm` leaf asks the operator).

        Raises:
            RecoveryError: The fault cannot be cleared from software (an emergency stop,
                a controller that cannot be reached again); the message says what a
                person has to do.
        """
        fault = self.fault()
        if fault is None:
            return True
        raise RecoveryError(f"{self.name}: this arm cannot clear its faults ({fault.reason})")


class ChopstickTool(abc.ABC):
    """The two-prong chopstick tool on a servo hinge (paper IV-A)."""

    prong_length: float  # [m]

    @abc.abstractmethod
    def set_opening(self, angle: float, *, speed: float) -> None:
        """Start opening or closing the prongs to `angle` [rad] at `speed` [rad/s]."""

    @abc.abstractmethod
    def opening(self) -> float:
        """Measured opening angle [rad]."""

    @abc.abstractmethod
    def target_opening(self) -> float:
        """Commanded opening angle [rad]."""

    @abc.abstractmethod
    def fault(self) -> Fault | None:
        """Servo fault (timeout, overload), or None."""


class Gripper(abc.ABC):
    """A parallel gripper (Robotiq 2F-85) holding the transceiver."""

    @abc.abstractmethod
    def grip(self, *, force: float) -> None:
        """Close with at most `force` [N]."""

    @abc.abstractmethod
    def release(self) -> None:
        """Open fully."""

    @abc.abstractmethod
    def width(self) -> float:
        """Measured finger separation [m]."""

    @abc.abstractmethod
    def is_holding(self) -> bool:
        """True when an object is detected between the fingers."""

    @abc.abstractmethod
    def fault(self) -> Fault | None:
        """Gripper fault, or None."""


@dataclass(frozen=True)
class CameraFrame:
    """One camera capture with a cable segmentation.

    Attributes:
        rgb: HxWx3 uint8 image.
        cable_mask: HxW bool, True where a cable is seen.
        ignore_mask: HxW bool, True on pixels that must not count as occlusion
            (the target port's own cable when the port is occupied), or None.
        intrinsics: 3x3 pinhole matrix K [px].
        camera_pose: T_world_camera; the camera looks along its +z, +x right, +y down.
        timestamp: Backend clock time of the capture [s].
        depth: HxW distance along the optical axis [m] (NaN or 0 where unknown), or None
            for a camera without depth.
    """

    rgb: npt.NDArray[np.uint8]
    cable_mask: npt.NDArray[np.bool_]
    ignore_mask: npt.NDArray[np.bool_] | None
    intrinsics: Array
    camera_pose: Pose
    timestamp: float
    depth: npt.NDArray[np.float32] | None = None


class Camera(abc.ABC):
    """A wrist camera with cable segmentation."""

    @abc.abstractmethod
    def capture(self) -> CameraFrame:
        """Render or grab one frame now (may take milliseconds, never blocks on motion)."""


@dataclass(frozen=True)
class PortInfo:
    """The target port as the robot believes it to be.

    Attributes:
        pose_world: T_world_port (nominal; on hardware and in noisy sim, off by the
            calibration error).
        width: Port opening width along port x [m].
        height: Port opening height along port y [m].
        occupied: True when a transceiver and its cable are plugged in.
    """

    pose_world: Pose
    width: float
    height: float
    occupied: bool


@dataclass(frozen=True)
class ClearanceMeasurement:
    """The clearance metric of the paper (V-B) measured once.

    Attributes:
        occlusion: Fraction of the clearance region's pixels that show a cable (other
            than the target's own cable) [0..1].
        frame: The capture it was measured on.
        region_mask: HxW bool, the clearance region projected into the frame.
    """

    occlusion: float
    frame: CameraFrame
    region_mask: npt.NDArray[np.bool_]


class ClearanceProbe(abc.ABC):
    """A cell that can measure clearance independently of the robots' own camera.

    The sim implements it with a fixed camera on the port axis, so that trials measure
    clearance before and after a policy the same way for every policy.
    """

    @abc.abstractmethod
    def measure_clearance(self, *, region_width: float,
                          region_height: float) -> ClearanceMeasurement:
        """Measure the occlusion of the `region_width` x `region_height` [m] region now."""


class Cell(abc.ABC):
    """A complete cell: two arms, their tools, the camera, the clock and the task."""

    clock: Clock
    chopstick_arm: Arm
    chopstick: ChopstickTool
    gripper_arm: Arm
    gripper: Gripper
    camera: Camera

    @abc.abstractmethod
    def target_port(self) -> PortInfo:
        """The port to clear and insert into."""

    @abc.abstractmethod
    def advance(self, dt: float) -> None:
        """Let `dt` [s] of backend time pass (sim: step physics; hardware: wait)."""

    @abc.abstractmethod
    def health(self) -> Fault | None:
        """A cell-level fault that ends the run (diverged physics, lost link), or None."""

    def check_free_move(self, arm: Arm, target_world: Pose, *,
                        joint_space: bool) -> PredictedCollision | None:
        """Check a free-space move of `arm` to `target_world` against the cell, moving nothing.

        Returns the first predicted collision of its path (which part, with what, where),
        or None when it is clear; a cell without collision geometry returns None.
        """
        return None

    @abc.abstractmethod
    def safe_stop(self) -> None:
        """Stop every actuator safely; must be callable at any time, more than once."""

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release resources (renderers, sockets)."""

    def describe(self) -> dict[str, Any]:
        """JSON-ready facts about this cell for run records (seed, scene parameters)."""
        return {}
