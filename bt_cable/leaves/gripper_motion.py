"""Position moves of the gripper arm: pre-insert pose, camera view of the port, retreat, release."""

from __future__ import annotations

import math

from bt_cable.errors import BtCableError
from bt_cable.leaf import Leaf, Status
from bt_cable.leaves.chopstick import HOLD_ANGULAR_SPEED, pre_insert_pose
from bt_cable.leaves.common import cm, fault_evidence, mm, seconds
from bt_cable.leaves.motion import MotionPlan, PoseTargetLeaf, ToolMotionLeaf, axial_travel
from bt_cable.params import ANGULAR_SPEED, LENGTH, SPEED, TIME, Param
from bt_cable.registry import register_node
from bt_cable.robots.pose import Pose

_ANGULAR_SPEED = Param("angular_speed", unit=ANGULAR_SPEED, default=math.radians(30.0),
                       min=math.radians(1.0), max=math.radians(90.0),
                       doc="tool rotation speed [rad/s]")


@register_node("MoveToPreInsert")
class MoveToPreInsert(PoseTargetLeaf):
    """Move the gripper arm's TCP (the transceiver tip) in front of the target port.

    The tool +z is aligned with the port +z and the TCP sits `standoff` before the
    port plane, offset by `lateral` (port x) and `vertical` (port y).
    """

    ARM = "gripper_arm"
    PARAMS = (
        Param("standoff", unit=LENGTH, default=0.03, min=0.005, max=0.5,
              doc="TCP distance before the port plane [m]"),
        Param("lateral", unit=LENGTH, default=0.0, min=-0.1, max=0.1,
              doc="offset along port x [m]"),
        Param("vertical", unit=LENGTH, default=0.0, min=-0.1, max=0.1,
              doc="offset along port y (down) [m]"),
        Param("speed", unit=SPEED, default=0.05, min=1e-3, max=0.25, doc="TCP speed [m/s]"),
        _ANGULAR_SPEED,
    )

    def target_pose(self) -> Pose:
        p = self.params
        return pre_insert_pose(self.robot.target_port().pose_world, p["standoff"],
                               p["lateral"], p["vertical"])

    def describe_reached(self, progress: float) -> str:
        return f"transceiver {cm(self.params['standoff'])} before the port"


@register_node("ViewPort")
class ViewPort(PoseTargetLeaf):
    """Move the gripper arm so its camera looks into the port from `distance`.

    The camera's optical axis (+z) is aligned with the port +z and its image axes with
    port x and y, `distance` before the port plane. The camera's mounting on the arm is
    measured from one capture when the leaf starts. Moves in joint space.
    """

    ARM = "gripper_arm"
    JOINT_SPACE = True

    PARAMS = (
        Param("distance", unit=LENGTH, default=0.15, min=0.03, max=0.6,
              doc="camera distance before the port plane [m]"),
        Param("lateral", unit=LENGTH, default=0.0, min=-0.1, max=0.1,
              doc="camera offset along port x [m]"),
        Param("vertical", unit=LENGTH, default=0.0, min=-0.1, max=0.1,
              doc="camera offset along port y (down) [m]"),
        Param("speed", unit=SPEED, default=0.15, min=1e-3, max=0.25, doc="TCP speed [m/s]"),
        _ANGULAR_SPEED,
    )

    def target_pose(self) -> Pose | None:
        p = self.params
        arm = self.arm()
        try:
            frame = self.robot.camera.capture()
        except BtCableError as error:
            self.fail(f"ViewPort cannot locate the camera: capture failed: {error}")
            return None
        pose_tool_camera = arm.tool_pose().inverse() @ frame.camera_pose
        pose_world_camera = pre_insert_pose(self.robot.target_port().pose_world,
                                            p["distance"], p["lateral"], p["vertical"])
        return pose_world_camera @ pose_tool_camera.inverse()

    def describe_reached(self, progress: float) -> str:
        return f"camera {cm(self.params['distance'])} before the port"


@register_node("RetractGripper")
class RetractGripper(ToolMotionLeaf):
    """Pull the gripper arm back along its tool axis (-z) by `distance`."""

    ARM = "gripper_arm"
    FREE_SPACE = True  # a retreat: checked against the cell, as every free move
    PARAMS = (
        Param("distance", unit=LENGTH, default=0.08, min=0.005, max=0.4,
              doc="retreat along the tool -z [m]"),
        Param("speed", unit=SPEED, default=0.03, min=1e-3, max=0.1, doc="TCP speed [m/s]"),
    )

    def plan(self, start: Pose) -> MotionPlan:
        p = self.params
        return MotionPlan(start.translated_local([0.0, 0.0, -p["distance"]]), p["distance"],
                          p["speed"], HOLD_ANGULAR_SPEED, min(1e-3, 0.25 * p["speed"]))

    def progress(self, start: Pose, current: Pose) -> float:
        return -axial_travel(start, current)

    def describe_reached(self, progress: float) -> str:
        return f"retracted {cm(progress)}"


@register_node("ReleaseTransceiver")
class ReleaseTransceiver(Leaf):
    """Open the gripper and wait until it no longer holds the transceiver."""

    PARAMS = (
        Param("timeout", unit=TIME, default=2.0, min=0.1, max=30.0,
              doc="longest wait for the fingers to open [s]"),
    )

    def start(self) -> Status:
        gripper = self.robot.gripper
        fault = gripper.fault()
        if fault is not None:
            return self.fail(f"ReleaseTransceiver cannot start: gripper fault: {fault.reason}",
                             **fault_evidence(fault))
        self._start_width = gripper.width()
        self._deadline = self.now() + self.params["timeout"]
        gripper.release()
        return Status.RUNNING

    def step(self) -> Status:
        gripper = self.robot.gripper
        width = gripper.width()
        evidence = {"width": width, "start_width": self._start_width, "elapsed": self.elapsed()}
        fault = gripper.fault()
        if fault is not None:
            return self.fail(f"ReleaseTransceiver stopped by gripper fault: {fault.reason}",
                             **evidence, **fault_evidence(fault))
        if not gripper.is_holding() and width > self._start_width:
            return self.succeed(f"released, fingers at {mm(width)}", **evidence)
        if self.now() >= self._deadline:
            return self.fail(
                f"ReleaseTransceiver: gripper still holding after {seconds(self.elapsed())} "
                f"(fingers at {mm(width)})", **evidence)
        return Status.RUNNING
