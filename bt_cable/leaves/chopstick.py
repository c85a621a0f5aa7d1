"""The chopstick arm's motion primitives (paper IV-B): MoveToPort, Insert, Rotate, Comb, Withdraw.

Frames: the chopstick tool frame has +z along the prongs (origin at the prong tips)
and the prongs open along tool x. Directions in the port plane follow the port frame of
`bt_cable.robots.interface` (+x right, +y down as seen from the robot; up is -y).
"""

from __future__ import annotations

import math

import numpy as np

from bt_cable.leaves.common import cm, deg
from bt_cable.leaves.motion import (
    MotionPlan,
    PoseTargetLeaf,
    ToolMotionLeaf,
    axial_travel,
    off_axis,
)
from bt_cable.params import ANGLE, ANGULAR_SPEED, LENGTH, SPEED, Param
from bt_cable.registry import register_node
from bt_cable.robots.pose import Pose, rotation_log

#: The prongs count as closed below this opening [rad].
CLOSED_TOLERANCE = math.radians(2.0)
#: Least progress per stall window for linear motions [m] and rotations [rad].
MIN_LINEAR_PROGRESS = 1e-3
MIN_ANGULAR_PROGRESS = math.radians(1.0)
#: Rotation speed used while translating, and translation speed while rotating.
HOLD_ANGULAR_SPEED = math.radians(30.0)
HOLD_LINEAR_SPEED = 0.02

#: Lateral directions in the port frame.
PORT_DIRECTIONS: dict[str, tuple[float, float]] = {
    "left": (-1.0, 0.0),
    "right": (1.0, 0.0),
    "up": (0.0, -1.0),
    "down": (0.0, 1.0),
}


def _min_linear_progress(speed: float) -> float:
    return min(MIN_LINEAR_PROGRESS, 0.25 * speed)


def _min_angular_progress(speed: float) -> float:
    return min(MIN_ANGULAR_PROGRESS, 0.25 * speed)


def pre_insert_pose(pose_world_port: Pose, standoff: float, lateral: float, vertical: float,
                    roll: float = 0.0, tilt: float = 0.0, aim_distance: float = 0.0) -> Pose:
    """Tool pose aimed at a point on the port axis: tool +z through it, `standoff` before it.

    The aim point lies `aim_distance` before the port plane on the port axis, offset by
    `lateral` (port x) and `vertical` (port y). With `tilt` = 0 the tool +z is the port
    +z; a positive tilt turns the tool axis about the port y axis so that the tool comes
    in from the port -x side (the tool body leaves the port axis free for the camera and
    the gripper).

    Args:
        pose_world_port: T_world_port.
        standoff: Distance of the tool origin from the aim point along the tool axis [m].
        lateral: Offset along port x [m].
        vertical: Offset along port y [m].
        roll: Tool rotation about its own +z [rad].
        tilt: Tool axis rotation about the port y axis [rad].
        aim_distance: Distance of the aim point before the port plane [m].
    """
    aim = pose_world_port.translated_local([lateral, vertical, -aim_distance])
    return (aim.rotated_local([0.0, 1.0, 0.0], tilt)
            .translated_local([0.0, 0.0, -standoff])
            .rotated_local([0.0, 0.0, 1.0], roll))


def _signed_roll(start: Pose, current: Pose) -> float:
    """Rotation [rad] of `current` relative to `start` about the start tool +z."""
    return float(rotation_log(start.rotation.T @ current.rotation)[2])


@register_node("MoveToPort")
class MoveToPort(PoseTargetLeaf):
    """Move the chopstick to the pre-insert pose in front of the target port.

    The tool axis points at an aim point on the port axis `aim_distance` before the
    port plane (offset by `lateral` along port x and `vertical` along port y), tilted by
    `tilt` about port y so that the tool comes in from the side and leaves the port axis
    to the camera and the gripper; the tool origin (the prong tips) is `standoff` from
    the aim point along the axis, so an Insert of `standoff` brings the tips to it.
    `roll` turns the prongs' opening direction about the tool axis. Moves in joint
    space.
    """

    ARM = "chopstick_arm"
    PARAMS = (
        Param("standoff", unit=LENGTH, default=0.06, min=0.0, max=0.5,
              doc="tool tip distance from the aim point along the tool axis [m]"),
        # The cables cross in front of the port beyond the neighbours' connectors, which
        # stand about 6 cm out of the face: aim there.
        Param("aim_distance", unit=LENGTH, default=0.075, min=0.0, max=0.3,
              doc="aim point on the port axis, before the port plane [m]"),
        Param("lateral", unit=LENGTH, default=0.0, min=-0.1, max=0.1,
              doc="offset along port x (right) [m]"),
        Param("vertical", unit=LENGTH, default=0.0, min=-0.1, max=0.1,
              doc="offset along port y (down) [m]"),
        Param("roll", unit=ANGLE, default=0.0, min=-math.pi, max=math.pi,
              doc="tool rotation about its axis from the port frame [rad]"),
        Param("tilt", unit=ANGLE, default=math.radians(25.0), min=math.radians(-60.0),
              max=math.radians(60.0),
              doc="tool axis turned about port y, coming in from the port -x side (keeps the "
                  "port axis free for the camera) [rad]"),
        Param("speed", unit=SPEED, default=0.20, min=1e-3, max=0.5, doc="TCP speed [m/s]"),
        Param("angular_speed", unit=ANGULAR_SPEED, default=math.radians(30.0),
              min=math.radians(1.0), max=math.radians(90.0),
              doc="tool rotation speed [rad/s]"),
    )

    JOINT_SPACE = True

    def target_pose(self) -> Pose:
        p = self.params
        return pre_insert_pose(self.robot.target_port().pose_world, p["standoff"],
                               p["lateral"], p["vertical"], p["roll"], p["tilt"],
                               p["aim_distance"])

    def describe_reached(self, progress: float) -> str:
        return f"at the pre-insert pose {cm(self.params['standoff'])} before the aim point"


@register_node("Insert")
class Insert(ToolMotionLeaf):
    """Insert the closed chopsticks along the tool axis by `depth`, sliding between cables.

    Refuses to start with open prongs, or when the tip would come closer than
    `face_clearance` to the switch face (the nominal port plane).
    """

    ARM = "chopstick_arm"
    PARAMS = (
        Param("depth", unit=LENGTH, default=0.06, min=0.005, max=0.25,
              doc="insertion distance along the tool axis [m]"),
        Param("speed", unit=SPEED, default=0.02, min=1e-3, max=0.1, doc="TCP speed [m/s]"),
        # Neighbouring modules, connectors and boots stand about 6 cm out of the face.
        Param("face_clearance", unit=LENGTH, default=0.065, min=0.0, max=0.15,
              doc="least distance kept from the port plane [m]"),
    )

    def plan(self, start: Pose) -> MotionPlan | None:
        p = self.params
        opening = self.robot.chopstick.opening()
        if opening > CLOSED_TOLERANCE:
            self.fail(f"Insert needs closed prongs; opening is {deg(opening)} "
                      f"(closed below {deg(CLOSED_TOLERANCE)})", opening=opening)
            return None
        target = start.translated_local([0.0, 0.0, p["depth"]])
        port = self.robot.target_port().pose_world
        tip_port_z = float(port.inverse().apply(target.translation)[2])
        if tip_port_z > -p["face_clearance"]:
            self.fail(
                f"Insert of {cm(p['depth'])} would bring the tip to {cm(-tip_port_z)} before "
                f"the port plane (keep at least {cm(p['face_clearance'])})",
                depth=p["depth"], tip_port_z=tip_port_z, face_clearance=p["face_clearance"])
            return None
        return MotionPlan(target, p["depth"], p["speed"], HOLD_ANGULAR_SPEED,
                          _min_linear_progress(p["speed"]))

    def progress(self, start: Pose, current: Pose) -> float:
        return axial_travel(start, current)

    def extra_evidence(self, start: Pose, current: Pose) -> dict[str, float]:
        return {"depth": axial_travel(start, current), "off_axis": off_axis(start, current)}

    def describe_reached(self, progress: float) -> str:
        return f"inserted {cm(progress)}"


@register_node("Rotate")
class Rotate(ToolMotionLeaf):
    """Rotate the inserted tool by `angle` about its axis, orienting the next Open."""

    ARM = "chopstick_arm"
    ANGULAR = True
    PARAMS = (
        Param("angle", unit=ANGLE, default=math.radians(90.0), min=-math.pi, max=math.pi,
              doc="rotation about the tool +z, counter-clockwise positive [rad]"),
        Param("speed", unit=ANGULAR_SPEED, default=math.radians(30.0), min=math.radians(1.0),
              max=math.radians(180.0),
              doc="rotation speed [rad/s]"),
    )

    def plan(self, start: Pose) -> MotionPlan:
        p = self.params
        self._sign = 1.0 if p["angle"] >= 0.0 else -1.0
        target = start.rotated_local([0.0, 0.0, 1.0], p["angle"])
        return MotionPlan(target, abs(p["angle"]), HOLD_LINEAR_SPEED, p["speed"],
                          _min_angular_progress(p["speed"]))

    def progress(self, start: Pose, current: Pose) -> float:
        return self._sign * _signed_roll(start, current)

    def extra_evidence(self, start: Pose, current: Pose) -> dict[str, float]:
        return {"angle": _signed_roll(start, current),
                "drift": float(np.linalg.norm(current.translation - start.translation))}

    def describe_reached(self, progress: float) -> str:
        return f"rotated {deg(self._sign * progress)}"


@register_node("Comb")
class Comb(ToolMotionLeaf):
    """Translate the inserted tool laterally by `length` in the port plane, separating cables.

    `direction` is left/right (port -x/+x) or up/down (port -y/+y); the tool keeps
    its orientation and depth. Where the Comb starts is the policy's choice (the
    MoveToPort offsets before the Insert): to sweep the clearance region it starts on one
    side of the region and travels across the cables through it.

    Cables can hold the tool back before it has travelled `length`. When it stalls after
    at least `min_travel`, the Comb succeeds and says how far it got (the region was
    swept as far as the policy asked for); short of that it fails. The default
    `min_travel` equals the largest `length`, so by default a held-back Comb fails.
    """

    ARM = "chopstick_arm"
    PARAMS = (
        Param("length", unit=LENGTH, default=0.04, min=0.002, max=0.2, doc="lateral travel [m]"),
        Param("direction", choices=tuple(PORT_DIRECTIONS), default="left",
              doc="travel direction in the port plane"),
        Param("speed", unit=SPEED, default=0.02, min=1e-3, max=0.1, doc="TCP speed [m/s]"),
        Param("min_travel", unit=LENGTH, default=0.2, min=0.0, max=0.2,
              doc="travel after which a Comb held back by cables still succeeds [m] (at or above "
                  "`length`: the whole length)"),
    )

    def goal_tolerance(self) -> float:
        p = self.params
        return max(super().goal_tolerance(), p["length"] - p["min_travel"])

    def plan(self, start: Pose) -> MotionPlan:
        p = self.params
        port = self.robot.target_port().pose_world
        dx, dy = PORT_DIRECTIONS[p["direction"]]
        self._direction_world = port.rotation @ np.array([dx, dy, 0.0])
        target = Pose(start.rotation, start.translation + p["length"] * self._direction_world)
        return MotionPlan(target, p["length"], p["speed"], HOLD_ANGULAR_SPEED,
                          _min_linear_progress(p["speed"]))

    def progress(self, start: Pose, current: Pose) -> float:
        return float(np.dot(current.translation - start.translation, self._direction_world))

    def extra_evidence(self, start: Pose, current: Pose) -> dict[str, float]:
        d = current.translation - start.translation
        along = float(np.dot(d, self._direction_world))
        return {"travel": along,
                "off_path": float(np.linalg.norm(d - along * self._direction_world))}

    def describe_reached(self, progress: float) -> str:
        return f"combed {cm(progress)} {self.params['direction']}"


@register_node("Withdraw")
class Withdraw(ToolMotionLeaf):
    """Pull the chopstick back along the tool axis (-z) by `distance`."""

    ARM = "chopstick_arm"
    FREE_SPACE = True  # a retreat: checked against the cell, as every free move
    PARAMS = (
        Param("distance", unit=LENGTH, default=0.12, min=0.005, max=0.4,
              doc="retreat along the tool -z [m]"),
        Param("speed", unit=SPEED, default=0.03, min=1e-3, max=0.1, doc="TCP speed [m/s]"),
    )

    def plan(self, start: Pose) -> MotionPlan:
        p = self.params
        target = start.translated_local([0.0, 0.0, -p["distance"]])
        return MotionPlan(target, p["distance"], p["speed"], HOLD_ANGULAR_SPEED,
                          _min_linear_progress(p["speed"]))

    def progress(self, start: Pose, current: Pose) -> float:
        return -axial_travel(start, current)

    def describe_reached(self, progress: float) -> str:
        return f"withdrew {cm(progress)}"
