"""A kinematic test double of the cell (every ABC in robots/interface.py), with a port wall.

Arms move toward pose targets at the commanded speed, or integrate a commanded twist,
each time `FakeCell.advance(dt)` is called; nothing moves otherwise. The gripper arm
feels a wall: the switch face is the port plane, with the port opening (offset from
the nominal port pose by `port_offset`, the calibration error) as a pocket that may be
blocked part way in (a jam). The camera returns scripted cable masks. Faults and
stalls can be injected on every device.

Typical use::

    cell = FakeCell(port_offset=(1e-3, -0.5e-3))
    status = run_leaf(leaf, cell)        # ticks, advancing the fake 10 ms per tick
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import numpy.typing as npt
import py_trees

from bt_cable.errors import BackendError
from bt_cable.robots.interface import (
    Arm,
    Array,
    Camera,
    CameraFrame,
    Cell,
    ChopstickTool,
    Clock,
    Fault,
    Gripper,
    MotionState,
    PortInfo,
)
from bt_cable.robots.pose import Pose, rotation_about, rotation_log

#: Nominal target port: 0.7 m in front of the robot base, 0.5 m up; port +z along world
#: +x (into the switch), port +x along world -y (right as seen from the robot), port +y
#: completing a right-handed frame (world -z).
DEFAULT_PORT_POSE = Pose(np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]]),
                         np.array([0.7, 0.0, 0.5]))
QSFP_WIDTH = 0.0185  # [m]
QSFP_HEIGHT = 0.0086  # [m]


class FakeClock(Clock):
    """Backend time, advanced only by FakeCell.advance."""

    def __init__(self) -> None:
        self.time = 0.0

    def now(self) -> float:
        return self.time


class PortWall:
    """Contact model of the switch face around the port, felt at the gripper TCP.

    In port coordinates (origin at the nominal port centre), the face is the plane
    z = 0; the tool may pass it only inside the capture zone (|dx|, |dy| <= capture,
    measured from the true opening centre `offset`). Inside the pocket, the side walls
    push back laterally once the tip is off centre by more than `clearance`, and the
    pocket ends at `depth` (or at `blocked_at`, an obstruction). Forces are springs.

    Attributes:
        pose_world_port: Nominal T_world_port.
        offset: True opening centre in port x, y [m].
        capture: Half-size of the zone that lets the tip enter [m].
        clearance: Lateral play inside the pocket [m].
        depth: Pocket depth [m].
        blocked_at: Depth of an obstruction, or None [m].
        stiffness: Axial contact stiffness [N/m].
        lateral_stiffness: Side-wall stiffness [N/m].
    """

    def __init__(self, pose_world_port: Pose = DEFAULT_PORT_POSE, *,
                 offset: tuple[float, float] = (0.0, 0.0), capture: float = 1.0e-3,
                 clearance: float = 0.3e-3, depth: float = 0.05,
                 blocked_at: float | None = None, stiffness: float = 5000.0,
                 lateral_stiffness: float = 20000.0) -> None:
        self.pose_world_port = pose_world_port
        self.offset = offset
        self.capture = capture
        self.clearance = clearance
        self.depth = depth
        self.blocked_at = blocked_at
        self.stiffness = stiffness
        self.lateral_stiffness = lateral_stiffness

    def force_port(self, point_world: Array) -> Array:
        """Force [N] of the wall on a point, in port coordinates."""
        q = self.pose_world_port.inverse().apply(point_world)
        dx, dy, z = q[0] - self.offset[0], q[1] - self.offset[1], q[2]
        force = np.zeros(3)
        if z <= 0.0:
            return force
        if abs(dx) <= self.capture and abs(dy) <= self.capture:
            for axis, d in ((0, dx), (1, dy)):
                excess = abs(d) - self.clearance
                if excess > 0.0:
                    force[axis] = -math.copysign(self.lateral_stiffness * excess, d)
            stop = self.depth if self.blocked_at is None else min(self.depth, self.blocked_at)
            force[2] = -self.stiffness * max(z - stop, 0.0)
        else:
            force[2] = -self.stiffness * z
        return force

    def __call__(self, pose_world_tool: Pose) -> Array:
        """Wrench [N, N*m] on the tool at its origin, in the tool frame."""
        f_world = self.pose_world_port.rotation @ self.force_port(pose_world_tool.translation)
        return np.concatenate([pose_world_tool.rotation.T @ f_world, np.zeros(3)])


class FakeArm(Arm):
    """A kinematic arm: straight-line pose moves at the commanded speeds, or twist integration.

    Attributes:
        commands: Names of every command received ("move_tool", "servo_twist", "stop").
        extra_wrench: Added to the modelled wrench (tool frame) [N, N*m].
        speed_scale: Multiplies every commanded speed (a sluggish arm below 1).
    """

    def __init__(self, name: str, pose: Pose,
                 wrench_model: Callable[[Pose], Array] | None = None,
                 tolerance: tuple[float, float] = (1e-5, 1e-4)) -> None:
        self.name = name
        self._pose = pose
        self.wrench_model = wrench_model
        self.tolerance = tolerance
        self.commands: list[str] = []
        self.extra_wrench = np.zeros(6)
        self.speed_scale = 1.0
        self.last_twist = np.zeros(6)
        self.target: Pose | None = None
        self._speeds = (0.0, 0.0)
        self._mode = "idle"
        self._state = MotionState.IDLE
        self._fault: Fault | None = None
        self._stall_after: float | None = None
        self._travelled = 0.0
        # What recover() answers while faulted, in turn: False (not yet), True (cleared),
        # or an exception to raise; empty: the interface's default (cannot recover).
        self.recover_steps: list[bool | BaseException] = []

    # -- Arm --------------------------------------------------------------------------
    def tool_pose(self) -> Pose:
        return self._pose

    def move_tool(self, target_world: Pose, *, linear_speed: float,
                  angular_speed: float) -> None:
        if not (linear_speed > 0.0 and angular_speed > 0.0):
            raise BackendError(f"{self.name}: move_tool speeds must be > 0, got "
                               f"{linear_speed} m/s, {angular_speed} rad/s")
        self.commands.append("move_tool")
        if self._fault is not None:
            return
        self.target = target_world
        self._speeds = (linear_speed, angular_speed)
        self._mode = "pose"
        self._state = MotionState.MOVING
        self._travelled = 0.0

    def move_tool_joint_space(self, target_world: Pose, *, linear_speed: float,
                              angular_speed: float) -> None:
        # Kinematic double: the tool path is the same as move_tool's.
        self.move_tool(target_world, linear_speed=linear_speed, angular_speed=angular_speed)
        self.commands[-1] = "move_tool_joint_space"

    def servo_twist(self, twist_tool: Array) -> None:
        twist = np.asarray(twist_tool, dtype=float)
        if twist.shape != (6,) or not np.all(np.isfinite(twist)):
            raise BackendError(f"{self.name}: servo_twist needs 6 finite values, got {twist}")
        self.commands.append("servo_twist")
        if self._fault is not None:
            return
        self.last_twist = twist
        self.target = None
        self._mode = "twist"
        self._state = MotionState.MOVING if np.any(twist != 0.0) else MotionState.IDLE

    def motion_state(self) -> MotionState:
        return MotionState.FAULT if self._fault is not None else self._state

    def wrench_tool(self) -> Array:
        model = self.wrench_model(self._pose) if self.wrench_model is not None else np.zeros(6)
        return np.asarray(model, dtype=float) + self.extra_wrench

    def stop(self) -> None:
        self.commands.append("stop")
        self._mode = "idle"
        self.last_twist = np.zeros(6)
        if self._fault is None:
            self._state = MotionState.IDLE

    def fault(self) -> Fault | None:
        return self._fault

    def recover(self) -> bool:
        self.commands.append("recover")
        if self._fault is None or not self.recover_steps:
            return super().recover()
        step = self.recover_steps.pop(0)
        if isinstance(step, BaseException):
            raise step
        if step:
            self.clear_fault()
        return step

    # -- scripting ----------------------------------------------------------------------
    def set_pose(self, pose: Pose) -> None:
        """Teleport the tool (test setup)."""
        self._pose = pose

    def inject_fault(self, fault: Fault) -> None:
        """The arm stops and reports `fault` until `clear_fault`."""
        self._fault = fault
        self._mode = "idle"

    def clear_fault(self) -> None:
        self._fault = None
        self._state = MotionState.IDLE

    def inject_stall(self, after: float) -> None:
        """The current or next pose move stops after `after` [m] of travel, still MOVING."""
        self._stall_after = after

    # -- simulation ---------------------------------------------------------------------
    def advance(self, dt: float) -> None:
        if self._fault is not None or self._mode == "idle":
            return
        if self._mode == "twist":
            lin = self.last_twist[:3] * self.speed_scale
            ang = self.last_twist[3:] * self.speed_scale
            rotation = self._pose.rotation
            turn = float(np.linalg.norm(ang)) * dt
            if turn > 0.0:
                rotation = rotation @ rotation_about(ang, turn)
            self._pose = Pose(rotation, self._pose.translation + self._pose.rotation @ lin * dt)
            return
        assert self.target is not None
        distance, angle = self._pose.error_to(self.target)
        v, w = self._speeds[0] * self.speed_scale, self._speeds[1] * self.speed_scale
        to_go = max(distance / v if v > 0 else math.inf, angle / w if w > 0 else math.inf)
        fraction = 1.0 if to_go <= dt else dt / to_go
        if self._stall_after is not None:
            room = self._stall_after - self._travelled
            if room <= 0.0:
                return
            if distance > 0.0:
                fraction = min(fraction, float(room / distance))
        p = self._pose.translation + fraction * (self.target.translation - self._pose.translation)
        r = self._pose.rotation @ rotation_about_vector(
            fraction * rotation_log(self._pose.rotation.T @ self.target.rotation))
        self._travelled += float(fraction * distance)
        self._pose = Pose(r, p)
        distance, angle = self._pose.error_to(self.target)
        if distance <= self.tolerance[0] and angle <= self.tolerance[1]:
            self._pose = self.target
            self._state = MotionState.REACHED
            self._mode = "idle"


def rotation_about_vector(axis_angle: Array) -> Array:
    """Rotation matrix of an axis-angle vector [rad]."""
    angle = float(np.linalg.norm(axis_angle))
    return np.eye(3) if angle < 1e-15 else rotation_about(axis_angle, angle)


class FakeChopstick(ChopstickTool):
    """The prong hinge: moves toward the commanded opening at the commanded speed.

    Attributes:
        resist_at: Opening [rad] beyond which cables stop the prongs, or None.
        pinch_at: Opening [rad] below which a cable pinched between the prongs stops
            them closing, or None; opening them again lets the cable go.
    """

    def __init__(self, prong_length: float = 0.15) -> None:
        self.prong_length = prong_length
        self._opening = 0.0
        self._target = 0.0
        self._speed = 0.0
        self._fault: Fault | None = None
        self.resist_at: float | None = None
        self.pinch_at: float | None = None
        self.commands: list[tuple[float, float]] = []

    def set_opening(self, angle: float, *, speed: float) -> None:
        if not speed > 0.0:
            raise BackendError(f"chopstick speed must be > 0 rad/s, got {speed}")
        if self.pinch_at is not None and angle > self._opening:
            self.pinch_at = None
        self.commands.append((angle, speed))
        self._target, self._speed = angle, speed

    def opening(self) -> float:
        return self._opening

    def target_opening(self) -> float:
        return self._target

    def fault(self) -> Fault | None:
        return self._fault

    def inject_fault(self, fault: Fault | None) -> None:
        self._fault = fault

    def advance(self, dt: float) -> None:
        if self._fault is not None:
            return
        delta = self._target - self._opening
        step = math.copysign(min(abs(delta), self._speed * dt), delta)
        new = self._opening + step
        if self.resist_at is not None and step > 0.0:
            new = min(new, max(self.resist_at, self._opening))
        if self.pinch_at is not None and step < 0.0:
            new = max(new, min(self.pinch_at, self._opening))
        self._opening = new


class FakeGripper(Gripper):
    """A parallel gripper that starts holding a transceiver (width `object_width`)."""

    OPEN_WIDTH = 0.085

    def __init__(self, object_width: float = QSFP_WIDTH, holding: bool = True,
                 speed: float = 0.1) -> None:
        self.object_width = object_width
        self._width = object_width if holding else self.OPEN_WIDTH
        self._target = self._width
        self._holding = holding
        self.speed = speed
        self._fault: Fault | None = None
        self.stuck = False  # fingers do not move (e.g. cable caught)

    def grip(self, *, force: float) -> None:
        self._target = self.object_width

    def release(self) -> None:
        self._target = self.OPEN_WIDTH

    def width(self) -> float:
        return self._width

    def is_holding(self) -> bool:
        return self._holding

    def fault(self) -> Fault | None:
        return self._fault

    def inject_fault(self, fault: Fault | None) -> None:
        self._fault = fault

    def advance(self, dt: float) -> None:
        if self._fault is not None or self.stuck:
            return
        delta = self._target - self._width
        self._width += math.copysign(min(abs(delta), self.speed * dt), delta)
        self._holding = abs(self._width - self.object_width) < 1e-3


class FakeCamera(Camera):
    """A camera fixed to an arm's tool, returning scripted cable masks.

    Attributes:
        cable_mask: Returned by every capture unless `queue` has masks.
        ignore_mask: Returned with every frame (None by default).
        queue: Masks returned (and consumed) by the next captures, first in first out.
        fail_with: When set, the next capture raises BackendError with this text.
        captures: Number of captures so far.
    """

    def __init__(self, arm: Arm, clock: Clock, pose_tool_camera: Pose | None = None,
                 size: tuple[int, int] = (240, 320), focal: float = 300.0) -> None:
        self.arm = arm
        self.clock = clock
        self.pose_tool_camera = (pose_tool_camera if pose_tool_camera is not None
                                 else Pose.from_translation([0.0, -0.04, -0.06]))
        rows, cols = size
        self.intrinsics = np.array([[focal, 0.0, (cols - 1) / 2.0],
                                    [0.0, focal, (rows - 1) / 2.0], [0.0, 0.0, 1.0]])
        self.cable_mask = np.zeros(size, dtype=bool)
        self.ignore_mask: npt.NDArray[np.bool_] | None = None
        self.queue: list[npt.NDArray[np.bool_]] = []
        self.fail_with: str | None = None
        self.captures = 0

    def pose_world_camera(self) -> Pose:
        return self.arm.tool_pose() @ self.pose_tool_camera

    def capture(self) -> CameraFrame:
        if self.fail_with is not None:
            message, self.fail_with = self.fail_with, None
            raise BackendError(message)
        self.captures += 1
        mask = self.queue.pop(0) if self.queue else self.cable_mask
        return CameraFrame(rgb=np.zeros((*mask.shape, 3), dtype=np.uint8),
                           cable_mask=mask.copy(), ignore_mask=self.ignore_mask,
                           intrinsics=self.intrinsics.copy(),
                           camera_pose=self.pose_world_camera(), timestamp=self.clock.now())


class FakeCell(Cell):
    """Two kinematic arms, chopstick, gripper, camera on the gripper arm, a clock and a port.

    Args:
        port_offset: True port opening centre relative to the nominal port, in port
            x, y [m] (the calibration error the Search must absorb).
        port_blocked_at: Depth [m] at which the port is obstructed (a jam), or None.
        port_occupied: Reported by `target_port()`.
        port_pose: Nominal T_world_port.

    Attributes:
        wall: The PortWall felt by the gripper arm.
        advance_calls: Number of `advance` calls.
        safe_stops: Number of `safe_stop` calls.
        cell_fault: Returned by `health()`; set it to inject a cell-level fault.
    """

    clock: FakeClock
    chopstick_arm: FakeArm
    chopstick: FakeChopstick
    gripper_arm: FakeArm
    gripper: FakeGripper
    camera: FakeCamera

    def __init__(self, *, port_offset: tuple[float, float] = (0.0, 0.0),
                 port_blocked_at: float | None = None, port_occupied: bool = False,
                 port_pose: Pose = DEFAULT_PORT_POSE) -> None:
        self.clock = FakeClock()
        self.port_pose = port_pose
        self.port_occupied = port_occupied
        self.wall = PortWall(port_pose, offset=port_offset, blocked_at=port_blocked_at)
        self.chopstick_arm = FakeArm("chopstick_arm",
                                     port_pose.translated_local([0.08, 0.0, -0.3]))
        self.gripper_arm = FakeArm("gripper_arm", port_pose.translated_local([-0.08, 0.0, -0.3]),
                                   wrench_model=self.wall)
        self.chopstick = FakeChopstick()
        self.gripper = FakeGripper()
        self.camera = FakeCamera(self.gripper_arm, self.clock)
        self.advance_calls = 0
        self.safe_stops = 0
        self.cell_fault: Fault | None = None

    def target_port(self) -> PortInfo:
        return PortInfo(self.port_pose, QSFP_WIDTH, QSFP_HEIGHT, self.port_occupied)

    def advance(self, dt: float) -> None:
        if not dt > 0.0:
            raise BackendError(f"advance needs dt > 0 s, got {dt}")
        self.advance_calls += 1
        self.clock.time += dt
        for device in (self.chopstick_arm, self.gripper_arm, self.chopstick, self.gripper):
            device.advance(dt)

    def health(self) -> Fault | None:
        return self.cell_fault

    def safe_stop(self) -> None:
        self.safe_stops += 1
        self.chopstick_arm.stop()
        self.gripper_arm.stop()
        self.chopstick.set_opening(self.chopstick.opening(), speed=1.0)

    # -- test setup helpers -------------------------------------------------------------
    def place_gripper_tip(self, x: float, y: float, z: float) -> None:
        """Put the gripper TCP at port coordinates (x, y, z) [m], tool axes = port axes."""
        self.gripper_arm.set_pose(self.port_pose.translated_local([x, y, z]))

    def place_chopstick_tip(self, x: float, y: float, z: float) -> None:
        """Put the chopstick tip at port coordinates (x, y, z) [m], tool axes = port axes."""
        self.chopstick_arm.set_pose(self.port_pose.translated_local([x, y, z]))


def run_leaf(behaviour: Any, cell: FakeCell, *, dt: float = 0.01,
             max_time: float = 120.0) -> py_trees.common.Status:
    """Tick `behaviour` until it leaves RUNNING, advancing `cell` by `dt` [s] between ticks.

    Raises:
        RuntimeError: still RUNNING after `max_time` [s] of fake time.
    """
    behaviour.tick_once()
    while behaviour.status == py_trees.common.Status.RUNNING:
        if cell.clock.now() > max_time:
            raise RuntimeError(f"{behaviour.name} still RUNNING after {max_time} s")
        cell.advance(dt)
        behaviour.tick_once()
    status: py_trees.common.Status = behaviour.status
    return status


def mask_with_pixels(shape: tuple[int, int], pixels: Sequence[tuple[int, int]]) -> npt.NDArray[
        np.bool_]:
    """A bool mask of `shape` with the given (row, column) pixels set."""
    mask = np.zeros(shape, dtype=bool)
    for r, c in pixels:
        mask[r, c] = True
    return mask
