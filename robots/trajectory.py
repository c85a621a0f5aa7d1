"""Time laws of arm motions shared by every backend: straight tool paths and joint moves.

The sim and the hardware arm follow the same references, so a tree sees the same motion
timing in both.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bt_cable.robots.pose import Pose, rotation_about, rotation_log

Array = npt.NDArray[np.float64]


@dataclass
class JointPath:
    """A joint-space motion with a cubic time law."""

    start: Array
    goal: Array
    target: Pose
    t0: float
    duration: float

    def reference(self, t: float) -> tuple[Array, Array]:
        """Joint reference [rad] and its speed [rad/s] at time t."""
        if self.duration <= 0.0:
            return self.goal.copy(), np.zeros_like(self.goal)
        tau = min(1.0, max(0.0, (t - self.t0) / self.duration))
        s = 3.0 * tau * tau - 2.0 * tau**3
        ds = (6.0 * tau - 6.0 * tau * tau) / self.duration if tau < 1.0 else 0.0
        delta = self.goal - self.start
        return self.start + s * delta, ds * delta


#: Accelerations of straight-line tool motions [m/s^2, rad/s^2].
LINEAR_ACCELERATION = 0.5
ANGULAR_ACCELERATION = 2.0


@dataclass
class ToolPath:
    """A straight-line tool motion with a trapezoidal speed profile.

    The path parameter s goes from 0 to 1: it ramps up to its cruise rate `rate` [1/s]
    over `ramp` [s], cruises, and ramps down, so the tool moves at the commanded speed
    for most of the way (a leaf that budgets distance / speed is not surprised).
    """

    start: Pose
    target: Pose
    t0: float
    rate: float
    ramp: float
    axis_angle: Array  # rotation start -> target, in the start's tool axes [rad]

    @staticmethod
    def plan(start: Pose, target: Pose, t0: float, linear_speed: float,
             angular_speed: float) -> ToolPath:
        distance, angle = start.error_to(target)
        nominal = max(distance / linear_speed, angle / angular_speed)
        axis_angle = rotation_log(start.rotation.T @ target.rotation)
        if nominal <= 0.0:
            return ToolPath(start, target, t0, 0.0, 0.0, axis_angle)
        ramp = max(linear_speed / LINEAR_ACCELERATION, angular_speed / ANGULAR_ACCELERATION)
        ramp = min(ramp, nominal)  # short moves: a triangle reaching a lower peak rate
        rate = 1.0 / nominal if ramp < nominal else 1.0 / ramp
        return ToolPath(start, target, t0, rate, ramp, axis_angle)

    @property
    def duration(self) -> float:
        return 0.0 if self.rate == 0.0 else 1.0 / self.rate + self.ramp

    def _s(self, t: float) -> tuple[float, float]:
        """Path parameter and its rate at time t."""
        if self.rate == 0.0:
            return 1.0, 0.0
        tau = t - self.t0
        total, ramp, rate = self.duration, self.ramp, self.rate
        if tau <= 0.0:
            return 0.0, 0.0
        if tau >= total:
            return 1.0, 0.0
        if tau < ramp:
            return 0.5 * rate * tau * tau / ramp, rate * tau / ramp
        if tau > total - ramp:
            rest = total - tau
            return 1.0 - 0.5 * rate * rest * rest / ramp, rate * rest / ramp
        return rate * (tau - 0.5 * ramp), rate

    def reference(self, t: float) -> tuple[Pose, Array]:
        """Reference tool pose at time t and its twist in the reference tool axes."""
        s, ds = self._s(t)
        dp = self.target.translation - self.start.translation
        angle = float(np.linalg.norm(self.axis_angle))
        if angle > 1e-12:
            rot = self.start.rotation @ rotation_about(self.axis_angle, s * angle)
        else:
            rot = self.start.rotation
        pose = Pose(rot, self.start.translation + s * dp)
        twist = np.empty(6)
        twist[:3] = rot.T @ (ds * dp)
        twist[3:] = ds * self.axis_angle  # constant axis in tool axes
        return pose, twist
