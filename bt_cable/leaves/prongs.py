"""The chopstick prong primitives: Open (paper IV-B) and Close."""

from __future__ import annotations

import math

from bt_cable.leaf import Leaf, Status
from bt_cable.leaves.common import (
    GOAL_ANGLE_TOLERANCE,
    StallMonitor,
    deg,
    duration,
    fault_evidence,
    seconds,
    time_limit,
)
from bt_cable.params import ANGLE, ANGULAR_SPEED, Param
from bt_cable.registry import register_node

#: The opening counts as reached within this tolerance [rad].
OPENING_TOLERANCE = math.radians(0.5)
#: Least change of opening per stall window [rad].
MIN_OPENING_PROGRESS = math.radians(1.0)
#: Largest opening the hinge allows [rad].
MAX_OPENING = math.radians(90.0)


class ProngLeaf(Leaf):
    """Drives the chopstick hinge to an opening and watches it get there.

    Fails when the servo faults, when the opening stops changing for a stall window
    (cables resisting), or when the time limit from angle and speed runs out; `halt`
    holds the prongs where they are.
    """

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name, params)
        self._target = 0.0
        self._start_opening = 0.0
        self._deadline = 0.0
        self._time_limit = 0.0
        self._stall: StallMonitor | None = None
        self._commanded = False

    def target_angle(self) -> float:
        raise NotImplementedError

    def start(self) -> Status:
        tool = self.robot.chopstick
        fault = tool.fault()
        if fault is not None:
            return self.fail(f"{self.NODE_TYPE} cannot start: chopstick fault: {fault.reason}",
                             **fault_evidence(fault))
        speed = self.params["speed"]
        self._target = self.target_angle()
        self._start_opening = tool.opening()
        self._time_limit = time_limit(duration(self._target - self._start_opening, speed))
        now = self.now()
        self._deadline = now + self._time_limit
        self._stall = StallMonitor(now, 0.0, min(MIN_OPENING_PROGRESS, 0.25 * speed))
        tool.set_opening(self._target, speed=speed)
        self._commanded = True
        return Status.RUNNING

    def step(self) -> Status:
        assert self._stall is not None  # set by start()
        tool = self.robot.chopstick
        now = self.now()
        opening = tool.opening()
        evidence = {"opening": opening, "target": self._target, "elapsed": self.elapsed(),
                    "time_limit": self._time_limit}
        of = f"{deg(opening)} of {deg(self._target)}"
        fault = tool.fault()
        if fault is not None:
            return self.fail(f"{self.NODE_TYPE} stopped by chopstick fault at {of}: "
                             f"{fault.reason}", **evidence, **fault_evidence(fault))
        if abs(opening - self._target) <= OPENING_TOLERANCE:
            return self.succeed(f"prongs at {deg(opening)}", **evidence)
        moved = (opening - self._start_opening) * (1.0 if self._target >= self._start_opening
                                                   else -1.0)
        if self._stall.stalled(now, moved):
            self.halt()
            if abs(opening - self._target) <= GOAL_ANGLE_TOLERANCE:
                # Held back by the cables within tolerance of the goal: done.
                return self.succeed(f"prongs at {deg(opening)} (held "
                                    f"{deg(abs(self._target - opening))} short by contact)",
                                    **evidence)
            return self.fail(f"{self.NODE_TYPE} stalled at {of}", **evidence)
        if now >= self._deadline:
            self.halt()
            return self.fail(f"{self.NODE_TYPE} timed out at {of} after "
                             f"{seconds(self.elapsed())} (limit {seconds(self._time_limit)})",
                             **evidence)
        self.measure(opening=opening)
        return Status.RUNNING

    def halt(self) -> None:
        # Only an activation still in progress is ours to stop (see ToolMotionLeaf.halt).
        if self._commanded and self.outcome is None:
            tool = self.robot.chopstick
            tool.set_opening(tool.opening(), speed=self.params["speed"])
        self._commanded = False



@register_node("Open")
class Open(ProngLeaf):
    """Open the prongs to `angle`, pushing cables apart on either side (tool x)."""

    PARAMS = (
        Param("angle", unit=ANGLE, default=math.radians(40.0), min=math.radians(2.0),
              max=MAX_OPENING,
              doc="prong opening [rad]"),
        Param("speed", unit=ANGULAR_SPEED, default=math.radians(60.0), min=math.radians(1.0),
              max=math.radians(360.0),
              doc="hinge speed [rad/s]"),
    )

    def target_angle(self) -> float:
        return float(self.params["angle"])


@register_node("Close")
class Close(ProngLeaf):
    """Close the prongs (opening 0)."""

    PARAMS = (Param("speed", unit=ANGULAR_SPEED, default=math.radians(60.0), min=math.radians(1.0),
                    max=math.radians(360.0),
                    doc="hinge speed [rad/s]"),)

    def target_angle(self) -> float:
        return 0.0
