"""The force-guided transceiver insertion states (paper VI-D): Approach, Search, Align, Insert.

Each tick reads the TCP wrench (`Arm.wrench_tool`, tool frame, force of the
environment on the tool: pushing forward reads a negative Fz) and commands a tool
twist (`Arm.servo_twist`). The pressing force is therefore -Fz. The gripper arm's
tool +z is the insertion direction, its origin at the transceiver tip.
"""

from __future__ import annotations

import math
from typing import ClassVar

import numpy as np

from bt_cable.leaf import Leaf, Status
from bt_cable.leaves.common import (
    cm,
    duration,
    fault_evidence,
    mm,
    newton,
    seconds,
    time_limit,
    wrench_evidence,
)
from bt_cable.leaves.motion import axial_travel
from bt_cable.leaves.search_path import SweepPath, raster_path, spiral_path
from bt_cable.params import Dimension, Kind, Param
from bt_cable.registry import register_leaf
from bt_cable.robots.interface import Arm, Array
from bt_cable.robots.pose import Pose

#: Axial admittance used to hold a pressing force: speed per newton of error [(m/s)/N].
PRESS_ADMITTANCE = 1e-3
#: Largest axial speed of the pressing controller [m/s].
MAX_PRESS_SPEED = 5e-3
#: Gain pulling the tool back onto the sweep path [1/s].
PATH_GAIN = 5.0
#: Search gives up pressing after this much forward travel without reaching the force [m].
MAX_PRESS_TRAVEL = 5e-3
#: InsertTransceiver: a jam is the jam force held this long [s] ...
JAM_TIME = 0.5
#: ... with less progress than this [m].
JAM_PROGRESS = 5e-4

#: Push directions of Align in the port frame (+x right, +y down).
CORNER_DIRECTIONS: dict[str, tuple[float, float]] = {
    "down_left": (-1.0, 1.0),
    "down_right": (1.0, 1.0),
    "up_left": (-1.0, -1.0),
    "up_right": (1.0, -1.0),
    "left": (-1.0, 0.0),
    "right": (1.0, 0.0),
    "up": (0.0, -1.0),
    "down": (0.0, 1.0),
}


def _q(name: str, doc: str, dim: Dimension, default: float, lo: float, hi: float) -> Param:
    return Param(name, doc, Kind.QUANTITY, dim, default, lo, hi)


def press_speed(press_force: float, pressing: float) -> float:
    """Axial speed [m/s] that drives the pressing force towards `press_force` [N]."""
    return float(np.clip(PRESS_ADMITTANCE * (press_force - pressing),
                         -MAX_PRESS_SPEED, MAX_PRESS_SPEED))


class ForceLeaf(Leaf):
    """A state that streams tool twists from wrench feedback on the gripper arm.

    Subclasses implement `limit` (time allowed [s]), `control` (one tick: read, decide,
    command; return RUNNING or finish through `done` / `abort`) and `timeout_reason`.
    Every finish stops the arm; so does `halt`.
    """

    ARM: ClassVar[str] = "gripper_arm"

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name, params)
        self._start_pose = Pose.identity()
        self._deadline = 0.0
        self._time_limit = 0.0
        self._active = False

    def arm(self) -> Arm:
        arm: Arm = getattr(self.robot, self.ARM)
        return arm

    def limit(self) -> float:
        raise NotImplementedError

    def begin(self) -> None:
        """Per-activation setup after the start pose is known."""

    def control(self, pose: Pose, wrench: Array) -> Status:
        raise NotImplementedError

    def timeout_reason(self, pose: Pose, wrench: Array) -> str:
        raise NotImplementedError

    def start(self) -> None:
        arm = self.arm()
        fault = arm.fault()
        if fault is not None:
            self.fail(f"{self.NODE_TYPE} cannot start: {arm.name} fault: {fault.reason}",
                      **fault_evidence(fault))
            return
        self._start_pose = arm.tool_pose()
        self._time_limit = self.limit()
        self._deadline = self.now() + self._time_limit
        self._active = True
        self.begin()

    def step(self) -> Status:
        arm = self.arm()
        pose, wrench = arm.tool_pose(), np.asarray(arm.wrench_tool(), dtype=float)
        self.measure(**wrench_evidence(wrench), travel=axial_travel(self._start_pose, pose),
                     elapsed=self.elapsed())
        fault = arm.fault()
        if fault is not None:
            return self.abort(f"{self.NODE_TYPE} stopped by {arm.name} fault: {fault.reason}",
                              **fault_evidence(fault))
        if self.now() >= self._deadline:
            return self.abort(self.timeout_reason(pose, wrench), time_limit=self._time_limit)
        return self.control(pose, wrench)

    def command(self, pose: Pose, v_start: Array) -> None:
        """Send a linear velocity given in the start tool frame [m/s] (no rotation)."""
        v_tool = pose.rotation.T @ self._start_pose.rotation @ np.asarray(v_start, float)
        self.arm().servo_twist(np.concatenate([v_tool, np.zeros(3)]))

    def lateral_offset(self, pose: Pose) -> Array:
        """TCP displacement since the start in the start tool frame's x, y [m]."""
        d = self._start_pose.rotation.T @ (pose.translation - self._start_pose.translation)
        result: Array = d[:2]
        return result

    def stop_motion(self) -> None:
        arm = self.arm()
        arm.servo_twist(np.zeros(6))
        arm.stop()
        self._active = False

    def done(self, summary: str, **evidence: float) -> Status:
        self.stop_motion()
        return self.succeed(summary, **evidence)

    def abort(self, reason: str, **evidence: float) -> Status:
        self.stop_motion()
        return self.fail(reason, **evidence)

    def halt(self) -> None:
        if self._active and self.outcome is None:
            self.stop_motion()


@register_leaf("Approach")
class Approach(ForceLeaf):
    """Move along the insertion axis until the contact force is felt (|Fz| >= contact_force).

    Fails when `max_travel` is covered without contact.
    """

    PARAMS = (
        _q("speed", "approach speed [m/s]", Dimension.SPEED, 0.005, 1e-4, 0.05),
        _q("contact_force", "axial force that means contact [N]", Dimension.FORCE,
           5.0, 0.5, 50.0),
        _q("max_travel", "longest travel before giving up [m]", Dimension.LENGTH,
           0.06, 1e-3, 0.3),
    )

    def limit(self) -> float:
        return time_limit(duration(self.params["max_travel"], self.params["speed"]))

    def begin(self) -> None:
        self._peak = 0.0

    def control(self, pose: Pose, wrench: Array) -> Status:
        p = self.params
        travel = axial_travel(self._start_pose, pose)
        fz = abs(float(wrench[2]))
        self._peak = max(self._peak, fz)
        if fz >= p["contact_force"]:
            return self.done(f"contact after {cm(travel)}, |Fz| {newton(fz)}",
                             contact_travel=travel)
        if travel >= p["max_travel"]:
            return self.abort(f"Approach found no contact within {cm(p['max_travel'])} "
                              f"(peak |Fz| {newton(self._peak)} of {newton(p['contact_force'])})",
                              peak_force=self._peak)
        self.command(pose, np.array([0.0, 0.0, p["speed"]]))
        return Status.RUNNING

    def timeout_reason(self, pose: Pose, wrench: Array) -> str:
        travel = axial_travel(self._start_pose, pose)
        return (f"Approach timed out after {seconds(self.elapsed())} at {cm(travel)} of "
                f"{cm(self.params['max_travel'])} without contact (peak |Fz| "
                f"{newton(self._peak)})")


@register_leaf("Search")
class Search(ForceLeaf):
    """Sweep laterally while pressing until the axial force drops: the port opening.

    First presses to `press_force`, then follows an expanding `spiral` (or a `raster`
    over the square of half-width `radius`) at `speed` while holding the press force.
    Succeeds when the pressing force falls below `drop_ratio * press_force`; fails when
    the sweep is exhausted.
    """

    PARAMS = (
        Param("pattern", "sweep shape", Kind.CHOICE, default="spiral",
              choices=("spiral", "raster")),
        _q("step", "distance between spiral turns or raster rows [m]", Dimension.LENGTH,
           0.5e-3, 0.05e-3, 5e-3),
        _q("radius", "extent of the sweep [m]", Dimension.LENGTH, 3e-3, 0.5e-3, 0.02),
        _q("speed", "lateral sweep speed [m/s]", Dimension.SPEED, 2e-3, 1e-4, 0.02),
        _q("press_force", "axial force held against the face [N]", Dimension.FORCE,
           5.0, 0.5, 30.0),
        _q("drop_ratio", "opening found below this fraction of the press force",
           Dimension.FRACTION, 0.3, 0.05, 0.95),
    )

    def _path(self) -> SweepPath:
        p = self.params
        if p["pattern"] == "raster":
            return raster_path(p["step"], p["radius"])
        return spiral_path(p["step"], p["radius"])

    def limit(self) -> float:
        self._sweep = self._path()
        return time_limit(duration(MAX_PRESS_TRAVEL, MAX_PRESS_SPEED),
                          duration(self._sweep.length, self.params["speed"]))

    def begin(self) -> None:
        self._sweep_start: float | None = None
        self._peak = 0.0
        self._min_pressing = math.inf

    def _thresholds(self) -> tuple[float, float]:
        p = self.params
        drop = p["drop_ratio"] * p["press_force"]
        return drop, 0.5 * (drop + p["press_force"])

    def control(self, pose: Pose, wrench: Array) -> Status:
        p = self.params
        pressing = -float(wrench[2])
        drop, pressed = self._thresholds()
        self._peak = max(self._peak, pressing)
        offset = self.lateral_offset(pose)
        vz = press_speed(p["press_force"], pressing)
        if self._sweep_start is None:
            if pressing >= pressed:
                self._sweep_start = self.now()
            else:
                travel = axial_travel(self._start_pose, pose)
                if travel >= MAX_PRESS_TRAVEL:
                    return self.abort(
                        f"Search could not press: {mm(travel)} forward without reaching "
                        f"{newton(pressed)} (peak {newton(self._peak)})", peak_force=self._peak)
                self.command(pose, np.array([0.0, 0.0, vz]))
                return Status.RUNNING
        self._min_pressing = min(self._min_pressing, pressing)
        if pressing < drop:
            return self.done(
                f"opening found at ({mm(offset[0])}, {mm(offset[1])}), pressing force "
                f"{newton(pressing)} below {newton(drop)}",
                offset_x=float(offset[0]), offset_y=float(offset[1]), pressing=pressing)
        s = p["speed"] * (self.now() - self._sweep_start)
        if s >= self._sweep.length:
            return self.abort(
                f"Search covered the {p['pattern']} of radius {mm(p['radius'])} "
                f"({cm(self._sweep.length)} of path) without finding the opening: lowest "
                f"pressing force {newton(self._min_pressing)}, drop threshold {newton(drop)}",
                path_length=self._sweep.length, radius=p["radius"],
                min_pressing=self._min_pressing, drop_threshold=drop,
                offset_x=float(offset[0]), offset_y=float(offset[1]))
        v_xy = (p["speed"] * self._sweep.tangent_at(s)
                + PATH_GAIN * (self._sweep.point_at(s) - offset))
        norm = float(np.linalg.norm(v_xy))
        if norm > 2.0 * p["speed"]:
            v_xy *= 2.0 * p["speed"] / norm
        self.command(pose, np.array([v_xy[0], v_xy[1], vz]))
        self.measure(sweep_arc=s)
        return Status.RUNNING

    def timeout_reason(self, pose: Pose, wrench: Array) -> str:
        offset = self.lateral_offset(pose)
        return (f"Search timed out after {seconds(self.elapsed())} at "
                f"({mm(offset[0])}, {mm(offset[1])}) without finding the opening")


@register_leaf("Align")
class Align(ForceLeaf):
    """Seat the transceiver against a port corner: push laterally until the side force is felt.

    Pushes in `direction` (in the port plane) at `speed` while holding `press_force`
    axially; succeeds when the lateral force, opposing the push, reaches `lateral_force`;
    fails after `max_travel` without it.
    """

    PARAMS = (
        Param("direction", "corner or side to seat against, in the port frame", Kind.CHOICE,
              default="down_left", choices=tuple(CORNER_DIRECTIONS)),
        _q("speed", "lateral push speed [m/s]", Dimension.SPEED, 1e-3, 1e-4, 0.01),
        _q("lateral_force", "reaction force that means seated [N]", Dimension.FORCE,
           3.0, 0.2, 30.0),
        _q("press_force", "axial force held meanwhile [N]", Dimension.FORCE, 2.0, 0.0, 30.0),
        _q("max_travel", "longest lateral push [m]", Dimension.LENGTH, 3e-3, 2e-4, 0.02),
    )

    def limit(self) -> float:
        return time_limit(duration(self.params["max_travel"], self.params["speed"]))

    def begin(self) -> None:
        port = self.robot.target_port().pose_world
        dx, dy = CORNER_DIRECTIONS[self.params["direction"]]
        d_port = np.array([dx, dy, 0.0]) / math.hypot(dx, dy)
        # Push direction in the start tool frame, projected onto its lateral plane.
        d = self._start_pose.rotation.T @ port.rotation @ d_port
        d[2] = 0.0
        self._dir = d / np.linalg.norm(d)
        self._peak = 0.0

    def control(self, pose: Pose, wrench: Array) -> Status:
        p = self.params
        travel = float(np.dot(self.lateral_offset(pose), self._dir[:2]))
        f_start = self._start_pose.rotation.T @ pose.rotation @ np.asarray(wrench[:3], float)
        f_start[2] = 0.0
        # The lateral force counts once it opposes the push (a corner reacts on both sides).
        opposing = float(np.dot(f_start, self._dir)) < 0.0
        reaction = float(np.linalg.norm(f_start)) if opposing else 0.0
        self._peak = max(self._peak, reaction)
        if reaction >= p["lateral_force"]:
            return self.done(
                f"seated {p['direction'].replace('_', '-')} after {mm(travel)}, "
                f"reaction {newton(reaction)}", push=travel, reaction=reaction)
        if travel >= p["max_travel"]:
            return self.abort(
                f"Align pushed {mm(travel)} {p['direction'].replace('_', '-')} without seating "
                f"(reaction {newton(self._peak)} of {newton(p['lateral_force'])})",
                push=travel, peak_reaction=self._peak)
        vz = press_speed(p["press_force"], -float(wrench[2]))
        v = p["speed"] * self._dir
        self.command(pose, np.array([v[0], v[1], vz]))
        return Status.RUNNING

    def timeout_reason(self, pose: Pose, wrench: Array) -> str:
        travel = float(np.dot(self.lateral_offset(pose), self._dir[:2]))
        return (f"Align timed out after {seconds(self.elapsed())} at {mm(travel)} of "
                f"{mm(self.params['max_travel'])} (reaction {newton(self._peak)})")


@register_leaf("InsertTransceiver")
class InsertTransceiver(ForceLeaf):
    """Drive the transceiver in by `depth` with lateral wrench correction; fail on a jam.

    Moves along the tool +z at `speed` and laterally at `lateral_gain` times the
    lateral force (yielding to the port walls). While the pressing force exceeds
    `jam_force` it stops advancing; if that lasts JAM_TIME without progress, it is a
    jam. `depth` is measured along the tool axis from where the leaf starts.
    """

    PARAMS = (
        _q("depth", "insertion depth to reach [m]", Dimension.LENGTH, 0.04, 1e-3, 0.1),
        _q("speed", "insertion speed [m/s]", Dimension.SPEED, 5e-3, 1e-4, 0.05),
        _q("jam_force", "pressing force that stops the drive [N]", Dimension.FORCE,
           20.0, 1.0, 100.0),
        # No admittance dimension exists: written as a bare number in (m/s)/N.
        _q("lateral_gain", "lateral admittance, (m/s) per N of lateral force",
           Dimension.FRACTION, 5e-4, 0.0, 0.01),
    )

    def limit(self) -> float:
        return time_limit(duration(self.params["depth"], self.params["speed"]), JAM_TIME)

    def begin(self) -> None:
        self._jam_since: float | None = None
        self._jam_travel = 0.0
        self._peak = 0.0

    def control(self, pose: Pose, wrench: Array) -> Status:
        p = self.params
        travel = axial_travel(self._start_pose, pose)
        pressing = -float(wrench[2])
        self._peak = max(self._peak, pressing)
        if travel >= p["depth"]:
            return self.done(f"inserted {cm(travel)}, pressing {newton(pressing)}",
                             depth=travel, peak_pressing=self._peak)
        vz = p["speed"]
        if pressing >= p["jam_force"]:
            vz = 0.0
            now = self.now()
            if self._jam_since is None:
                self._jam_since, self._jam_travel = now, travel
            elif now - self._jam_since >= JAM_TIME and travel - self._jam_travel < JAM_PROGRESS:
                return self.abort(
                    f"InsertTransceiver jammed at {cm(travel)} of {cm(p['depth'])}: "
                    f"pressing {newton(pressing)} above the {newton(p['jam_force'])} jam force "
                    f"for {seconds(now - self._jam_since)}",
                    depth=travel, goal_depth=p["depth"], pressing=pressing,
                    jam_force=p["jam_force"])
        else:
            self._jam_since = None
        f_start = self._start_pose.rotation.T @ pose.rotation @ np.asarray(wrench[:3], float)
        v_xy = p["lateral_gain"] * f_start[:2]
        norm = float(np.linalg.norm(v_xy))
        if norm > p["speed"]:
            v_xy *= p["speed"] / norm
        self.command(pose, np.array([v_xy[0], v_xy[1], vz]))
        return Status.RUNNING

    def timeout_reason(self, pose: Pose, wrench: Array) -> str:
        travel = axial_travel(self._start_pose, pose)
        return (f"InsertTransceiver timed out after {seconds(self.elapsed())} at {cm(travel)} "
                f"of {cm(self.params['depth'])} (pressing {newton(-float(wrench[2]))})")
