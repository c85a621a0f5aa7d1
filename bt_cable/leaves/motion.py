"""Base class of the leaves that move an arm's tool to a pose target."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from bt_cable.leaf import Leaf, Status
from bt_cable.leaves.common import (
    GOAL_ANGLE_TOLERANCE,
    GOAL_LENGTH_TOLERANCE,
    StallMonitor,
    cm,
    deg,
    duration,
    fault_evidence,
    seconds,
    time_limit,
    wrench_evidence,
)
from bt_cable.robots.interface import Arm, MotionState
from bt_cable.robots.pose import Pose


@dataclass(frozen=True)
class MotionPlan:
    """A pose target and how to report progress towards it.

    Attributes:
        target: Goal pose of the tool frame, T_world_tool.
        goal: The amount to cover, in the leaf's progress unit (m or rad).
        linear_speed: TCP speed [m/s].
        angular_speed: Tool rotation speed [rad/s].
        min_progress: Least progress per stall window (m or rad) before "stalled".
        joint_space: Move in joint space (free-space moves from far away) rather than
            along a straight line.
    """

    target: Pose
    goal: float
    linear_speed: float
    angular_speed: float
    min_progress: float
    joint_space: bool = False


class ToolMotionLeaf(Leaf):
    """Moves one arm's tool to a planned pose with `move_tool` and watches it get there.

    Subclasses implement `plan` (target from the start pose; may call `fail` and return
    None to refuse) and `progress`. The activation fails, with the progress reached and
    the measured wrench as evidence, when the arm faults, when progress stalls for
    `STALL_WINDOW`, or when the time limit derived from distance and speed runs out.
    `halt` stops the arm.
    """

    ARM: ClassVar[str] = "chopstick_arm"
    #: Progress is an angle [rad] (else a length [m]).
    ANGULAR: ClassVar[bool] = False
    #: A move through free space: checked against the cell before it starts (refused,
    #: nothing moving, when its path would come too close to anything).
    FREE_SPACE: ClassVar[bool] = False

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name, params)
        self._start_pose: Pose = Pose.identity()
        self._plan: MotionPlan | None = None
        self._deadline = 0.0
        self._time_limit = 0.0
        self._stall: StallMonitor | None = None

    def arm(self) -> Arm:
        """The arm this leaf commands."""
        arm: Arm = getattr(self.robot, self.ARM)
        return arm

    # -- for subclasses -----------------------------------------------------------------
    def plan(self, start: Pose) -> MotionPlan | None:
        """The motion for this activation, or None after calling `fail`."""
        raise NotImplementedError

    def progress(self, start: Pose, current: Pose) -> float:
        """Progress from `start` towards the goal, in the plan's unit."""
        raise NotImplementedError

    def stall_measure(self, start: Pose, current: Pose) -> float:
        """What must keep growing (by the plan's `min_progress`); defaults to `progress`."""
        return self.progress(start, current)

    def describe_reached(self, progress: float) -> str:
        return f"{self.NODE_TYPE} done: {self.fmt(progress)}"

    def fmt(self, value: float) -> str:
        return deg(value) if self.ANGULAR else cm(value)

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> Status:
        arm = self.arm()
        fault = arm.fault()
        if fault is not None:
            return self.fail(f"{self.NODE_TYPE} cannot start: {arm.name} fault: {fault.reason}",
                             **fault_evidence(fault))
        self._start_pose = arm.tool_pose()
        plan = self.plan(self._start_pose)
        if plan is None:
            return Status.FAILURE  # plan() failed, saying why
        if self.FREE_SPACE:
            plan = self._clear_plan(arm, plan)
            if plan is None:
                return Status.FAILURE  # _clear_plan() failed, saying why
        self._plan = plan
        distance, angle = self._start_pose.error_to(plan.target)
        self._time_limit = time_limit(max(duration(distance, plan.linear_speed),
                                          duration(angle, plan.angular_speed)))
        now = self.now()
        self._deadline = now + self._time_limit
        self._stall = StallMonitor(now, 0.0, plan.min_progress)
        move = arm.move_tool_joint_space if plan.joint_space else arm.move_tool
        move(plan.target, linear_speed=plan.linear_speed, angular_speed=plan.angular_speed)
        return Status.RUNNING

    def _clear_plan(self, arm: Arm, plan: MotionPlan) -> MotionPlan | None:
        """The plan if the cell finds its path clear; else a straight line instead of a
        refused joint-space path, if that is clear; else None after failing with where
        the path would collide."""
        collision = self.robot.check_free_move(arm, plan.target, joint_space=plan.joint_space)
        if collision is None:
            return plan
        reason = f"{self.NODE_TYPE}: {collision.reason}"
        if plan.joint_space:
            line = self.robot.check_free_move(arm, plan.target, joint_space=False)
            if line is None:
                self.measure(joint_space_refused=1.0)
                return dataclasses.replace(plan, joint_space=False)
            reason += f"; {line.reason.partition(': ')[2] or line.reason}"
        self.fail(reason, **collision.evidence())
        return None

    def step(self) -> Status:
        assert self._plan is not None and self._stall is not None  # set by start()
        arm = self.arm()
        now = self.now()
        pose = arm.tool_pose()
        progress = self.progress(self._start_pose, pose)
        evidence = {
            "progress": progress,
            "goal": self._plan.goal,
            "elapsed": self.elapsed(),
            "time_limit": self._time_limit,
            **self.extra_evidence(self._start_pose, pose),
            **wrench_evidence(arm.wrench_tool()),
        }
        of = f"{self.fmt(progress)} of {self.fmt(self._plan.goal)}"
        fault = arm.fault()
        if fault is not None or arm.motion_state() is MotionState.FAULT:
            reason = fault.reason if fault is not None else "unspecified fault"
            extra = fault_evidence(fault) if fault is not None else {}
            return self.fail(f"{self.NODE_TYPE} stopped by {arm.name} fault at {of}: {reason}",
                             **evidence, **extra)
        if arm.motion_state() is MotionState.REACHED:
            return self.succeed(self.describe_reached(progress), **evidence)
        # A joint-space path is not straight in Cartesian space: its distance to go need
        # not shrink steadily, so only the time limit (and the arm's faults) bound it.
        if not self._plan.joint_space and \
                self._stall.stalled(now, self.stall_measure(self._start_pose, pose)):
            arm.stop()
            if self._plan.goal - progress <= self.goal_tolerance():
                # Held back by contact within tolerance of the goal: the motion did its job.
                return self.succeed(f"{self.describe_reached(progress)} (held "
                                    f"{self.fmt(self._plan.goal - progress)} short by contact)",
                                    **evidence)
            return self.fail(f"{self.NODE_TYPE} stalled at {of}", **evidence)
        if now >= self._deadline:
            arm.stop()
            return self.fail(
                f"{self.NODE_TYPE} timed out at {of} after {seconds(self.elapsed())} "
                f"(limit {seconds(self._time_limit)})", **evidence)
        self.measure(progress=progress)
        return Status.RUNNING

    def extra_evidence(self, start: Pose, current: Pose) -> dict[str, float]:
        """Leaf-specific measurements added to every outcome."""
        return {}

    def goal_tolerance(self) -> float:
        """How far short of the goal a stalled motion still counts as done (m or rad)."""
        return GOAL_ANGLE_TOLERANCE if self.ANGULAR else GOAL_LENGTH_TOLERANCE

    def halt(self) -> None:
        # py_trees also sends INVALID to behaviours that already finished (a parent being
        # reset): only a motion still in progress is ours to stop.
        if self._plan is not None and self.outcome is None:
            self.arm().stop()
        self._plan = None


class PoseTargetLeaf(ToolMotionLeaf):
    """A move to a pose computed from the port; progress is the distance covered [m].

    Subclasses implement `target_pose` (may call `fail` and return None) and declare
    `speed` and `angular_speed` parameters. Set `JOINT_SPACE` for free-space moves from
    far away. The stall measure is the nominal time to go [s], which must shrink by
    0.1 s per stall window.
    """

    JOINT_SPACE: ClassVar[bool] = False
    FREE_SPACE = True

    def target_pose(self) -> Pose | None:
        raise NotImplementedError

    def plan(self, start: Pose) -> MotionPlan | None:
        target = self.target_pose()
        if target is None:
            return None
        self._target = target
        self._speeds = (float(self.params["speed"]), float(self.params["angular_speed"]))
        distance, _ = start.error_to(target)
        return MotionPlan(target, distance, *self._speeds, 0.1, joint_space=self.JOINT_SPACE)

    def progress(self, start: Pose, current: Pose) -> float:
        return start.error_to(self._target)[0] - current.error_to(self._target)[0]

    def stall_measure(self, start: Pose, current: Pose) -> float:
        def to_go(pose: Pose) -> float:
            distance, angle = pose.error_to(self._target)
            return distance / self._speeds[0] + angle / self._speeds[1]

        return to_go(start) - to_go(current)

    def extra_evidence(self, start: Pose, current: Pose) -> dict[str, float]:
        distance, angle = current.error_to(self._target)
        return {"distance_to_go": distance, "angle_to_go": angle}


def axial_travel(start: Pose, current: Pose) -> float:
    """Displacement [m] of the tool along the start pose's +z."""
    return float(np.dot(current.translation - start.translation, start.rotation[:, 2]))


def off_axis(start: Pose, current: Pose) -> float:
    """Distance [m] of the tool from the start pose's z axis line."""
    d = current.translation - start.translation
    z = start.rotation[:, 2]
    return float(np.linalg.norm(d - np.dot(d, z) * z))
