"""The force-guided transceiver insertion states (paper VI-D): Approach, Search, Align, Insert.

Each tick reads the TCP wrench (`Arm.wrench_tool`, tool frame, force of the
environment on the tool: pushing forward reads a negative Fz) and commands a tool
twist (`Arm.servo_twist`). The pressing force is therefore -Fz. The gripper arm's
tool +z is the insertion direction, its origin at the transceiver tip.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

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
from bt_cable.leaves.search_path import SweepPath, check_sweep, raster_path, spiral_path
from bt_cable.params import ADMITTANCE, FORCE, FRACTION, LENGTH, SPEED, Param
from bt_cable.registry import register_node
from bt_cable.robots.interface import Arm, Array
from bt_cable.robots.pose import Pose, rotation_log

#: Axial admittance used to hold a pressing force: speed per newton of error [(m/s)/N].
PRESS_ADMITTANCE = 1e-3
#: Largest axial speed of the pressing controller [m/s].
MAX_PRESS_SPEED = 5e-3
#: Gain pulling the tool back onto the sweep path [1/s].
PATH_GAIN = 5.0
#: Search gives up pressing after this much forward travel without reaching the force [m].
MAX_PRESS_TRAVEL = 5e-3
#: Time constant of the low-pass filter on the wrench the states decide on [s]: contact
#: with a stiff, position-controlled arm chatters from tick to tick.
WRENCH_FILTER_TIME = 0.04
#: Search: lateral admittance while pressing, (m/s) per N of lateral force, so that a
#: lead-in chamfer under the module's edge pushes it towards the opening.
SEARCH_LATERAL_ADMITTANCE = 1e-3
#: Search: the compliance may take the tool at most this far off the sweep path [m] (a
#: chamfer needs less; a cable pushing on the gripper must not drag the search away).
SEARCH_MAX_YIELD = 1.5e-3
#: Search: a lateral force above this [N] means the module is against something (a
#: neighbour's module, a wall); the sweep does not drive into it (no wind-up of the
#: arm's reference while blocked).
SEARCH_BLOCK_FORCE = 3.0
#: Search: a tool this far past the face plane [m] is on the lead-in chamfer ...
SEARCH_LEAD_IN_DEPTH = 2e-4
#: ... where it stops sweeping and yields until it has not gone deeper by
#: SEARCH_LEAD_IN_PROGRESS [m] for SEARCH_LEAD_IN_TIME [s].
SEARCH_LEAD_IN_PROGRESS = 5e-5
SEARCH_LEAD_IN_TIME = 0.6
#: Search: while the tool lags more than this behind the sweep path [m] the path
#: advances at `SEARCH_LAG_RATE` of its speed, so that friction or a block does not
#: make the tool cut across the spiral and leave parts of it unswept.
SEARCH_MAX_LAG = 1e-3
SEARCH_LAG_RATE = 0.25
#: Search fails when the tool is this much farther from its start than the sweep's
#: radius [m]: dragged away by contact (a blocked sweep only falls behind its path).
SEARCH_MAX_DEVIATION = 3e-3
#: Gain turning the tool back to the port's orientation [1/s], and the largest rotation
#: speed it commands [rad/s]: the module stays coaxial with the port even when the
#: reference adopted from a loaded stop was tilted.
ORIENTATION_GAIN = 2.0
MAX_ORIENTATION_SPEED = 0.2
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


def _depth_past_face(leaf: Leaf, pose: Pose) -> float:
    """How far the tool origin is past the believed port's face plane [m] (port +z).

    The calibration error lies in the port plane: the plane itself is known.
    """
    port: Pose = leaf.robot.target_port().pose_world
    return float(port.inverse().apply(pose.translation)[2])


def press_speed(press_force: float, pressing: float) -> float:
    """Axial speed [m/s] that drives the pressing force towards `press_force` [N]."""
    return float(np.clip(PRESS_ADMITTANCE * (press_force - pressing),
                         -MAX_PRESS_SPEED, MAX_PRESS_SPEED))


class ForceLeaf(Leaf):
    """A state that streams tool twists from wrench feedback on the gripper arm.

    Subclasses implement `limit` (time allowed [s]), `control` (one tick: read, decide,
    command; return RUNNING or finish through `done` / `abort`) and `timeout_reason`.
    `control` gets the wrench low-pass filtered (`WRENCH_FILTER_TIME`). Every finish
    stops the arm; so does `halt`.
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

    def start(self) -> Status:
        arm = self.arm()
        fault = arm.fault()
        if fault is not None:
            return self.fail(f"{self.NODE_TYPE} cannot start: {arm.name} fault: {fault.reason}",
                             **fault_evidence(fault))
        self._start_pose = arm.tool_pose()
        self._time_limit = self.limit()
        self._deadline = self.now() + self._time_limit
        self._active = True
        self._wrench: Array | None = None
        self._wrench_time = self.now()
        self.begin()
        return Status.RUNNING

    def step(self) -> Status:
        arm = self.arm()
        pose, raw = arm.tool_pose(), np.asarray(arm.wrench_tool(), dtype=float)
        wrench = self._filtered(raw)
        self.measure(**wrench_evidence(wrench), travel=axial_travel(self._start_pose, pose),
                     elapsed=self.elapsed())
        fault = arm.fault()
        if fault is not None:
            return self.abort(f"{self.NODE_TYPE} stopped by {arm.name} fault: {fault.reason}",
                              **fault_evidence(fault))
        if self.now() >= self._deadline:
            return self.abort(self.timeout_reason(pose, wrench), time_limit=self._time_limit)
        return self.control(pose, wrench)

    def _filtered(self, raw: Array) -> Array:
        """First-order low-pass of the wrench over the ticks of this activation."""
        now = self.now()
        if self._wrench is None:
            self._wrench = raw.copy()
        else:
            alpha = 1.0 - math.exp(-max(now - self._wrench_time, 0.0) / WRENCH_FILTER_TIME)
            self._wrench = self._wrench + alpha * (raw - self._wrench)
        self._wrench_time = now
        return self._wrench.copy()

    def command(self, pose: Pose, v_start: Array) -> None:
        """Send a linear velocity given in the start tool frame [m/s].

        The rotation part turns the tool towards the believed port orientation (the
        port's position is uncertain, its orientation is not).
        """
        v_tool = pose.rotation.T @ self._start_pose.rotation @ np.asarray(v_start, float)
        port = self.robot.target_port().pose_world
        w_tool = ORIENTATION_GAIN * rotation_log(pose.rotation.T @ port.rotation)
        speed = float(np.linalg.norm(w_tool))
        if speed > MAX_ORIENTATION_SPEED:
            w_tool *= MAX_ORIENTATION_SPEED / speed
        self.arm().servo_twist(np.concatenate([v_tool, w_tool]))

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


@register_node("Approach")
class Approach(ForceLeaf):
    """Move along the insertion axis until the contact force is felt (|Fz| >= contact_force).

    Also succeeds, without contact, once the tool is `entry_depth` past the port's face
    plane: the believed port was close enough for the tip to go straight in (Search
    then has nothing to do). Fails when `max_travel` is covered without either.
    """

    PARAMS = (
        Param("speed", unit=SPEED, default=0.005, min=1e-4, max=0.05, doc="approach speed [m/s]"),
        Param("contact_force", unit=FORCE, default=5.0, min=0.5, max=50.0,
              doc="axial force that means contact [N]"),
        Param("max_travel", unit=LENGTH, default=0.06, min=1e-3, max=0.3,
              doc="longest travel before giving up [m]"),
        Param("entry_depth", unit=LENGTH, default=2e-3, min=0.0, max=0.02,
              doc="depth past the face plane that means the tip went straight in (0: off) [m]"),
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
        entered = _depth_past_face(self, pose)
        if p["entry_depth"] > 0.0 and entered >= p["entry_depth"]:
            return self.done(f"went straight into the opening: {mm(entered)} past the face "
                             f"plane after {cm(travel)}, no contact", contact_travel=travel,
                             entered=entered)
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


@dataclass
class _LeadIn:
    """Search's attempt to lead in at one spot: when it began, the deepest point so far."""

    start_time: float
    best: float
    start_offset: Array
    best_time: float = -math.inf

    def __post_init__(self) -> None:
        self.best_time = self.start_time


@register_node("Search")
class Search(ForceLeaf):
    """Sweep laterally while pressing until the axial force drops: the port opening.

    First presses to `press_force`; the tool's axial position then is the face plane.
    It follows an expanding `spiral` (or a `raster` over the square of half-width
    `radius`) at `speed` while holding the press force. When the pressing force falls
    below `drop_ratio * press_force`, or the tool gets past the face plane onto the
    lead-in chamfer, the sweep pauses: the tool yields laterally to the walls while the
    press controller drives it in. The opening is found once the tool is `entry_depth`
    beyond the port's face plane (past the lead-in; the plane is known, only the port's
    position in it is not). A lead-in that stops going deeper (a bounce, an edge, a
    ledge) is given up and the sweep goes on. Fails when the sweep is exhausted.
    """

    PARAMS = (
        Param("pattern", choices=("spiral", "raster"), default="spiral", doc="sweep shape"),
        Param("step", unit=LENGTH, default=0.5e-3, min=0.05e-3, max=5e-3,
              doc="distance between spiral turns or raster rows [m]"),
        Param("radius", unit=LENGTH, default=3e-3, min=0.5e-3, max=0.02,
              doc="extent of the sweep [m]"),
        Param("speed", unit=SPEED, default=2e-3, min=1e-4, max=0.02,
              doc="lateral sweep speed [m/s]"),
        Param("press_force", unit=FORCE, default=5.0, min=0.5, max=30.0,
              doc="axial force held against the face [N]"),
        Param("drop_ratio", unit=FRACTION, default=0.3, min=0.05, max=0.95,
              doc="opening found below this fraction of the press force"),
        Param("entry_depth", unit=LENGTH, default=1.5e-3, min=1e-4, max=0.01,
              doc="forward travel past the face plane that confirms the opening [m]"),
    )

    @classmethod
    def check_params(cls, params: Mapping[str, Any]) -> None:
        check_sweep(params["step"], params["radius"])

    def _path(self) -> SweepPath:
        p = self.params
        if p["pattern"] == "raster":
            return raster_path(p["step"], p["radius"])
        return spiral_path(p["step"], p["radius"])

    def limit(self) -> float:
        self._sweep = self._path()
        return time_limit(duration(MAX_PRESS_TRAVEL, MAX_PRESS_SPEED),
                          duration(self._sweep.length, SEARCH_LAG_RATE * self.params["speed"]),
                          duration(self.params["entry_depth"], MAX_PRESS_SPEED))

    def begin(self) -> None:
        self._face: float | None = None  # depth past the face plane when pressed on it [m]
        self._arc = 0.0  # sweep arc length covered [m]
        self._last = self.now()
        self._lead: _LeadIn | None = None
        self._resume_arc = 0.0  # no lead-in by depth alone before this arc length [m]
        self._drops = 0
        self._peak = 0.0
        self._min_pressing = math.inf

    def _thresholds(self) -> tuple[float, float]:
        p = self.params
        drop = p["drop_ratio"] * p["press_force"]
        return drop, 0.5 * (drop + p["press_force"])

    def control(self, pose: Pose, wrench: Array) -> Status:
        p = self.params
        now = self.now()
        dt, self._last = now - self._last, now
        pressing = -float(wrench[2])
        drop, pressed = self._thresholds()
        self._peak = max(self._peak, pressing)
        offset = self.lateral_offset(pose)
        travel = axial_travel(self._start_pose, pose)
        vz = press_speed(p["press_force"], pressing)
        f_lat = (self._start_pose.rotation.T @ pose.rotation @ wrench[:3])[:2]
        # Depth past the port's face plane: the port's position in the plane is
        # uncertain, its plane is not. Sliding off a ledge in front of the face (a
        # neighbour's module end) is not an entry.
        entered = _depth_past_face(self, pose)
        if self._face is None:
            if entered >= p["entry_depth"]:
                return self.done(f"already in the opening: {mm(entered)} past the face plane",
                                 offset_x=float(offset[0]), offset_y=float(offset[1]),
                                 pressing=pressing, entered=entered, false_drops=0.0)
            if pressing >= pressed:
                self._face = entered  # where pressing on the face puts the tip [m]
            else:
                if travel >= MAX_PRESS_TRAVEL:
                    return self.abort(
                        f"Search could not press: {mm(travel)} forward without reaching "
                        f"{newton(pressed)} (peak {newton(self._peak)})", peak_force=self._peak)
                self.command(pose, np.array([0.0, 0.0, vz]))
                return Status.RUNNING
        self._min_pressing = min(self._min_pressing, pressing)
        # Confirmed past the face plane, and past where pressing on the face put the tip.
        goal = max(p["entry_depth"], self._face + p["entry_depth"])
        dropped = pressing < drop
        in_lead_in = entered > self._face + SEARCH_LEAD_IN_DEPTH and \
            self._arc >= self._resume_arc
        if self._lead is not None or dropped or in_lead_in:
            if self._lead is None:
                self._lead = _LeadIn(now, entered, offset.copy())
                self._drops += 1
            if entered >= goal:
                return self.done(
                    f"opening found at ({mm(offset[0])}, {mm(offset[1])}): pressing force "
                    f"{newton(pressing)}, {mm(entered)} past the face plane",
                    offset_x=float(offset[0]), offset_y=float(offset[1]), pressing=pressing,
                    entered=entered, false_drops=float(self._drops - 1))
            lead = self._lead
            if entered > lead.best + SEARCH_LEAD_IN_PROGRESS:
                lead.best, lead.best_time = entered, now
            stuck = now - lead.best_time > SEARCH_LEAD_IN_TIME
            drifted = float(np.linalg.norm(offset - lead.start_offset)) > SEARCH_MAX_YIELD
            if not (stuck or drifted):
                # Stop sweeping; yield to the lead-in and let the press controller drive in.
                self.command(pose, np.array([*(SEARCH_LATERAL_ADMITTANCE * f_lat), vz]))
                return Status.RUNNING
            # Not the opening (a bounce, an edge, a ledge): sweep on past this spot.
            self._lead = None
            self._resume_arc = self._arc + 2.0 * SEARCH_MAX_YIELD
        lag = float(np.linalg.norm(self._sweep.point_at(self._arc) - offset))
        self._arc += p["speed"] * dt * (1.0 if lag <= SEARCH_MAX_LAG else SEARCH_LAG_RATE)
        if self._arc >= self._sweep.length:
            return self.abort(
                f"Search covered the {p['pattern']} of radius {mm(p['radius'])} "
                f"({cm(self._sweep.length)} of path) without finding the opening: lowest "
                f"pressing force {newton(self._min_pressing)}, drop threshold {newton(drop)}, "
                f"{self._drops} false drop(s)",
                path_length=self._sweep.length, radius=p["radius"],
                min_pressing=self._min_pressing, drop_threshold=drop,
                offset_x=float(offset[0]), offset_y=float(offset[1]),
                false_drops=float(self._drops))
        s = self._arc
        deviation = float(np.linalg.norm(offset))
        if deviation > p["radius"] + SEARCH_MAX_DEVIATION:
            return self.abort(
                f"Search pushed off its sweep: {mm(deviation)} from its start (radius "
                f"{mm(p['radius'])}) at ({mm(offset[0])}, {mm(offset[1])}), lateral force "
                f"{newton(float(np.linalg.norm(f_lat)))}",
                deviation=deviation, offset_x=float(offset[0]), offset_y=float(offset[1]),
                force_lateral=float(np.linalg.norm(f_lat)))
        v_xy = (p["speed"] * self._sweep.tangent_at(s)
                + PATH_GAIN * (self._sweep.point_at(s) - offset))
        norm = float(np.linalg.norm(v_xy))
        if norm > 2.0 * p["speed"]:
            v_xy *= 2.0 * p["speed"] / norm
        f_norm = float(np.linalg.norm(f_lat))
        if f_norm > SEARCH_BLOCK_FORCE:
            into = float(np.dot(v_xy, f_lat)) / f_norm
            if into < 0.0:  # moving against the reaction: blocked that way
                v_xy = v_xy - into * f_lat / f_norm
        # A chamfer under the module's edge pushes it towards the opening.
        v_xy = v_xy + self._yield(SEARCH_LATERAL_ADMITTANCE * f_lat, offset)
        self.command(pose, np.array([v_xy[0], v_xy[1], vz]))
        self.measure(sweep_arc=s, entered=entered)
        return Status.RUNNING

    def _yield(self, v_comply: Array, offset: Array) -> Array:
        """The compliance velocity, cut where it would leave `SEARCH_MAX_YIELD` of the path."""
        off_path = offset - self._sweep.point_at(self._arc)
        dist = float(np.linalg.norm(off_path))
        if dist >= SEARCH_MAX_YIELD and float(np.dot(v_comply, off_path)) > 0.0:
            return np.zeros(2)
        return v_comply

    def timeout_reason(self, pose: Pose, wrench: Array) -> str:
        offset = self.lateral_offset(pose)
        return (f"Search timed out after {seconds(self.elapsed())} at "
                f"({mm(offset[0])}, {mm(offset[1])}) without finding the opening")


@register_node("Align")
class Align(ForceLeaf):
    """Seat the transceiver against a port corner: push laterally until the side force is felt.

    Pushes in `direction` (in the port plane) at `speed` while holding `press_force`
    axially; succeeds when the lateral force opposing the push reaches `lateral_force`,
    shared by both axes of a corner (each must push back with `lateral_force / sqrt(2)`:
    a module sliding on one surface outside the cage is not seated); fails after
    `max_travel` without it.
    """

    PARAMS = (
        Param("direction", choices=tuple(CORNER_DIRECTIONS), default="down_left",
              doc="corner or side to seat against, in the port frame"),
        Param("speed", unit=SPEED, default=1e-3, min=1e-4, max=0.01,
              doc="lateral push speed [m/s]"),
        Param("lateral_force", unit=FORCE, default=3.0, min=0.2, max=30.0,
              doc="reaction force that means seated [N]"),
        Param("press_force", unit=FORCE, default=2.0, min=0.0, max=30.0,
              doc="axial force held meanwhile [N]"),
        Param("max_travel", unit=LENGTH, default=3e-3, min=2e-4, max=0.02,
              doc="longest lateral push [m]"),
    )

    def limit(self) -> float:
        return time_limit(duration(self.params["max_travel"], self.params["speed"]))

    def begin(self) -> None:
        port = self.robot.target_port().pose_world
        dx, dy = CORNER_DIRECTIONS[self.params["direction"]]
        d_port = np.array([dx, dy, 0.0]) / math.hypot(dx, dy)
        self._push_port = d_port
        # Push direction in the start tool frame, projected onto its lateral plane.
        d = self._start_pose.rotation.T @ port.rotation @ d_port
        d[2] = 0.0
        self._dir = d / np.linalg.norm(d)
        self._peak = 0.0

    def control(self, pose: Pose, wrench: Array) -> Status:
        p = self.params
        travel = float(np.dot(self.lateral_offset(pose), self._dir[:2]))
        port = self.robot.target_port().pose_world
        f_port = port.rotation.T @ pose.rotation @ np.asarray(wrench[:3], float)
        # A corner reacts on both of its sides: every pushed axis must push back, so that
        # a single surface (the chassis top beside a port) does not count as seated.
        active = [i for i in (0, 1) if self._push_port[i] != 0.0]
        pushback = [-float(f_port[i]) * math.copysign(1.0, self._push_port[i]) for i in active]
        per_axis = p["lateral_force"] / math.sqrt(len(active))
        reaction = float(np.linalg.norm(np.maximum(pushback, 0.0)))
        self._peak = max(self._peak, reaction)
        if min(pushback) >= per_axis:
            return self.done(
                f"seated {p['direction'].replace('_', '-')} after {mm(travel)}, "
                f"reaction {newton(reaction)}", push=travel, reaction=reaction)
        if travel >= p["max_travel"]:
            return self.abort(
                f"Align pushed {mm(travel)} {p['direction'].replace('_', '-')} without seating "
                f"(reaction {newton(self._peak)} of {newton(p['lateral_force'])})",
                push=travel, peak_reaction=self._peak)
        vz = press_speed(p["press_force"], -float(wrench[2]))
        # An axis that already pushes back is held, not pushed harder: friction on one
        # surface must not build up the other axis' reaction.
        v_port = p["speed"] * self._push_port.copy()
        for i, back in zip(active, pushback, strict=True):
            if back >= per_axis:
                v_port[i] = 0.0
        v = self._start_pose.rotation.T @ port.rotation @ v_port
        self.command(pose, np.array([v[0], v[1], vz]))
        return Status.RUNNING

    def timeout_reason(self, pose: Pose, wrench: Array) -> str:
        travel = float(np.dot(self.lateral_offset(pose), self._dir[:2]))
        return (f"Align timed out after {seconds(self.elapsed())} at {mm(travel)} of "
                f"{mm(self.params['max_travel'])} (reaction {newton(self._peak)})")


@register_node("InsertTransceiver")
class InsertTransceiver(ForceLeaf):
    """Drive the transceiver in by `depth` with lateral wrench correction; fail on a jam.

    Moves along the tool +z at `speed` and laterally at `lateral_gain` times the
    lateral force (yielding to the port walls). While the pressing force exceeds
    `jam_force` it stops advancing; if that lasts JAM_TIME without progress it is a
    jam, unless it happens within `seat_window` of `depth`: that is the module seated
    against the cage's end stop (success). `depth` is measured along the tool axis from
    where the leaf starts.
    """

    PARAMS = (
        Param("depth", unit=LENGTH, default=0.04, min=1e-3, max=0.1,
              doc="insertion depth to reach [m]"),
        Param("speed", unit=SPEED, default=5e-3, min=1e-4, max=0.05, doc="insertion speed [m/s]"),
        Param("jam_force", unit=FORCE, default=20.0, min=1.0, max=100.0,
              doc="pressing force that stops the drive [N]"),
        Param("lateral_gain", unit=ADMITTANCE, default=5e-4, min=0.0, max=0.01,
              doc="lateral admittance: speed per N of lateral force [m/s/N]"),
        Param("seat_window", unit=LENGTH, default=0.0, min=0.0, max=0.02,
              doc="a stop this close to the depth is the end stop: seated [m]"),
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
                if travel >= p["depth"] - p["seat_window"]:
                    return self.done(
                        f"seated at {cm(travel)} (end stop within {mm(p['seat_window'])} of "
                        f"{cm(p['depth'])}), pressing {newton(pressing)}",
                        depth=travel, peak_pressing=self._peak, seated=1.0)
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
