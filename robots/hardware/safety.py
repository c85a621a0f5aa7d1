"""The safety envelope: limits every arm command is checked against before it leaves the process.

`SafetyEnvelope` holds pure checks (no I/O): a workspace box for the tool centre point in
the world frame, joint position limits, TCP and joint speed limits, and wrench limits.
`UrRtdeArm` calls them on every setpoint it streams; `EnvelopeGuardedArm` wraps any
`Arm` (the sim's too) and checks every command before forwarding it, so that a tree can
be dry-run in sim under the hardware cell's envelope.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import numpy.typing as npt

from bt_cable.errors import BtCableError, ConfigurationError
from bt_cable.robots.interface import Arm, Fault, FaultKind, MotionState
from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e import dh

Array = npt.NDArray[np.float64]

#: Relative slack on speed checks, so that a setpoint computed exactly at a limit passes
#: despite rounding (1e-6 of the limit).
SPEED_RTOL = 1e-6

#: Absolute slack on position checks [m] / [rad] (rounding only).
POSITION_ATOL = 1e-9


def _tuple(values: Sequence[float] | Array, n: int, what: str) -> tuple[float, ...]:
    try:
        out = tuple(float(v) for v in values)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"SafetyLimits: {what} must be {n} numbers, got "
                                 f"{values!r}") from exc
    if len(out) != n or not all(math.isfinite(v) for v in out):
        raise ConfigurationError(f"SafetyLimits: {what} must be {n} finite numbers, got "
                                 f"{values!r}")
    return out


@dataclass(frozen=True)
class SafetyLimits:
    """The limits of one arm.

    Attributes:
        workspace_min: Lower corner of the box the TCP must stay in, world frame [m].
        workspace_max: Upper corner of that box, world frame [m].
        joint_min: Lower joint position limits [rad] (default: the UR5e's).
        joint_max: Upper joint position limits [rad] (default: the UR5e's).
        max_tcp_speed: Largest TCP linear speed [m/s].
        max_tcp_angular_speed: Largest tool rotation speed [rad/s].
        max_joint_speed: Largest speed of any joint [rad/s].
        max_force: Largest external force at the TCP [N] (norm of Fx, Fy, Fz).
        max_torque: Largest external torque at the TCP [N m] (norm of Tx, Ty, Tz).

    Raises:
        ConfigurationError: If a value is not finite, a limit is not positive, or a
            lower bound is not below its upper bound.
    """

    workspace_min: tuple[float, float, float]
    workspace_max: tuple[float, float, float]
    joint_min: tuple[float, ...] = tuple(float(v) for v in dh.Q_LOWER)
    joint_max: tuple[float, ...] = tuple(float(v) for v in dh.Q_UPPER)
    max_tcp_speed: float = 0.25
    max_tcp_angular_speed: float = 1.0
    max_joint_speed: float = 1.0
    max_force: float = 60.0
    max_torque: float = 6.0

    def __post_init__(self) -> None:
        wmin = _tuple(self.workspace_min, 3, "workspace_min [m]")
        wmax = _tuple(self.workspace_max, 3, "workspace_max [m]")
        jmin = _tuple(self.joint_min, dh.NJ, "joint_min [rad]")
        jmax = _tuple(self.joint_max, dh.NJ, "joint_max [rad]")
        for axis, lo, hi in zip("xyz", wmin, wmax, strict=True):
            if not lo < hi:
                raise ConfigurationError(
                    f"SafetyLimits: workspace_min.{axis} = {lo} must be below "
                    f"workspace_max.{axis} = {hi} [m]")
        for i, (lo, hi) in enumerate(zip(jmin, jmax, strict=True)):
            if not lo < hi:
                raise ConfigurationError(
                    f"SafetyLimits: joint_min[{i}] = {lo} must be below joint_max[{i}] = "
                    f"{hi} [rad]")
            if lo < dh.Q_LOWER[i] - POSITION_ATOL or hi > dh.Q_UPPER[i] + POSITION_ATOL:
                raise ConfigurationError(
                    f"SafetyLimits: joint {i} limits [{lo}, {hi}] [rad] exceed the UR5e's "
                    f"[{dh.Q_LOWER[i]}, {dh.Q_UPPER[i]}]")
        for name in ("max_tcp_speed", "max_tcp_angular_speed", "max_joint_speed",
                     "max_force", "max_torque"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"SafetyLimits: {name} must be a finite number > 0, "
                                         f"got {value!r}")
            object.__setattr__(self, name, float(value))
        if self.max_joint_speed > float(np.min(dh.V_MAX)):
            raise ConfigurationError(
                f"SafetyLimits: max_joint_speed {self.max_joint_speed} [rad/s] exceeds the "
                f"UR5e's joint speed limit {float(np.min(dh.V_MAX))}")
        object.__setattr__(self, "workspace_min", wmin)
        object.__setattr__(self, "workspace_max", wmax)
        object.__setattr__(self, "joint_min", jmin)
        object.__setattr__(self, "joint_max", jmax)


class SafetyViolation(BtCableError):  # noqa: N818 - the name the contract uses
    """A command or a measurement is outside the safety envelope.

    Attributes:
        check: Which check failed: "workspace", "joint_limit", "tcp_speed",
            "tcp_angular_speed", "joint_speed", "force", "torque" or "finite".
        value: The offending value (a number, or the offending vector as a tuple).
        limit: The limit it broke (a number, or the bound as a tuple).
        arm: Name of the arm ("" when unknown).
        detail: Further numbers for the record (e.g. the TCP position [m]).
    """

    def __init__(self, check: str, value: float | tuple[float, ...],
                 limit: float | tuple[float, ...], *, arm: str = "", message: str = "",
                 detail: dict[str, float] | None = None) -> None:
        self.check = check
        self.value = value
        self.limit = limit
        self.arm = arm
        self.detail: dict[str, float] = dict(detail or {})
        who = f"{arm}: " if arm else ""
        text = message or f"{check} {_fmt(value)} outside limit {_fmt(limit)}"
        self.message = f"{who}safety: {text}"
        super().__init__(self.message)

    def to_fault(self) -> Fault:
        """This violation as an arm fault (reason and numeric evidence)."""
        evidence: dict[str, float] = {}
        for key, number in (("value", self.value), ("limit", self.limit)):
            if isinstance(number, tuple):
                for i, v in enumerate(number):
                    evidence[f"{key}_{i}"] = float(v)
            else:
                evidence[key] = float(number)
        evidence.update(self.detail)
        return Fault(FaultKind.SAFETY_ENVELOPE, self.message, evidence)


def _fmt(value: float | tuple[float, ...]) -> str:
    if isinstance(value, tuple):
        return "(" + ", ".join(f"{v:.6g}" for v in value) + ")"
    return f"{value:.6g}"


class ForwardKinematics(Protocol):
    """What the envelope needs from a kinematic model (`DiffIK` has it)."""

    def fk(self, q: Array) -> Pose:
        """TCP pose in the world frame (T_world_tcp) at joint positions `q` [rad]."""
        ...


class SafetyEnvelope:
    """Pure checks of commands and measurements against `SafetyLimits`.

    Every check returns None when the value is inside the envelope and raises
    `SafetyViolation` (with the data) otherwise.

    Args:
        limits: The limits.
        kinematics: FK of the arm's TCP in the world frame (e.g. the arm's `DiffIK`),
            used by the joint-space checks; None allows only Cartesian checks.
        arm: Name of the arm, for messages.
    """

    def __init__(self, limits: SafetyLimits, kinematics: ForwardKinematics | None = None,
                 *, arm: str = "") -> None:
        if not isinstance(limits, SafetyLimits):
            raise ConfigurationError(
                f"SafetyEnvelope: limits must be SafetyLimits, got {type(limits).__name__}")
        self.limits = limits
        self.kinematics = kinematics
        self.arm = arm
        self._wmin = np.array(limits.workspace_min)
        self._wmax = np.array(limits.workspace_max)
        self._jmin = np.array(limits.joint_min)
        self._jmax = np.array(limits.joint_max)

    def with_kinematics(self, kinematics: ForwardKinematics, arm: str | None = None
                        ) -> SafetyEnvelope:
        """The same limits over another kinematic model (and arm name)."""
        return SafetyEnvelope(self.limits, kinematics, arm=self.arm if arm is None else arm)

    # -- helpers ------------------------------------------------------------------------
    def _violation(self, check: str, value: float | tuple[float, ...],
                   limit: float | tuple[float, ...], message: str = "",
                   detail: dict[str, float] | None = None) -> SafetyViolation:
        return SafetyViolation(check, value, limit, arm=self.arm, message=message,
                               detail=detail)

    def _vector(self, value: Array | Sequence[float], n: int, what: str) -> Array:
        v = np.asarray(value, dtype=float).reshape(-1)
        if v.shape != (n,) or not np.all(np.isfinite(v)):
            raise self._violation("finite", tuple(float(x) for x in v), float(n),
                                  f"{what} must be {n} finite numbers, got {v.tolist()}")
        return v

    def _fk(self, q: Array) -> Pose:
        if self.kinematics is None:
            raise ConfigurationError(
                f"SafetyEnvelope{' of ' + self.arm if self.arm else ''}: a joint-space check "
                f"needs kinematics")
        return self.kinematics.fk(q)

    # -- checks -------------------------------------------------------------------------
    def check_point(self, p_world: Array | Sequence[float], what: str = "TCP") -> None:
        """A point [m] (world frame) must lie inside the workspace box."""
        p = self._vector(p_world, 3, f"{what} position [m]")
        below = p < self._wmin - POSITION_ATOL
        above = p > self._wmax + POSITION_ATOL
        if np.any(below) or np.any(above):
            axes = ", ".join(f"{'xyz'[i]}={p[i]:.4f}" for i in np.nonzero(below | above)[0])
            raise self._violation(
                "workspace", tuple(float(x) for x in p),
                (*self.limits.workspace_min, *self.limits.workspace_max),
                f"workspace: {what} at ({p[0]:.4f}, {p[1]:.4f}, {p[2]:.4f}) m is outside the "
                f"box {_fmt(self.limits.workspace_min)}..{_fmt(self.limits.workspace_max)} m "
                f"({axes})",
                {"x": float(p[0]), "y": float(p[1]), "z": float(p[2])})

    def check_tool_target(self, T_world_tool: Pose) -> None:
        """A tool pose target: finite, with the TCP inside the workspace box."""
        rot = np.asarray(T_world_tool.rotation, dtype=float)
        if not np.all(np.isfinite(rot)):
            raise self._violation("finite", tuple(float(x) for x in rot.reshape(-1)), 9.0,
                                  "tool target rotation is not finite")
        self.check_point(T_world_tool.translation, "tool target")

    def check_joint_position(self, q: Array | Sequence[float]) -> Array:
        """Joint positions [rad] must be finite and inside the joint limits; returns them."""
        qa = self._vector(q, dh.NJ, "joint positions [rad]")
        bad = np.nonzero((qa < self._jmin - POSITION_ATOL) | (qa > self._jmax + POSITION_ATOL))[0]
        if bad.size:
            i = int(bad[0])
            raise self._violation(
                "joint_limit", tuple(float(x) for x in qa),
                (*self.limits.joint_min, *self.limits.joint_max),
                f"joint_limit: joint {i} at {qa[i]:.4f} rad is outside "
                f"[{self._jmin[i]:.4f}, {self._jmax[i]:.4f}] rad",
                {"joint": float(i), "q": float(qa[i])})
        return qa

    def check_joint_target(self, q: Array | Sequence[float]) -> None:
        """A joint target [rad]: inside the joint limits, with its TCP inside the box."""
        qa = self.check_joint_position(q)
        self.check_point(self._fk(qa).translation, "TCP of joint target")

    def check_speeds(self, linear_speed: float, angular_speed: float) -> None:
        """Commanded path speeds [m/s, rad/s] must be positive and within the limits."""
        lim = self.limits
        for name, value, limit in (("tcp_speed", linear_speed, lim.max_tcp_speed),
                                   ("tcp_angular_speed", angular_speed,
                                    lim.max_tcp_angular_speed)):
            v = float(value)
            if not math.isfinite(v) or v <= 0.0:
                raise self._violation("finite", v, limit, f"{name} must be finite and > 0, "
                                      f"got {v}")
            if v > limit * (1.0 + SPEED_RTOL):
                raise self._violation(name, v, limit)

    def check_twist(self, twist_tool: Array | Sequence[float], T_world_tool: Pose,
                    horizon: float = 0.0) -> None:
        """A tool twist [vx, vy, vz, wx, wy, wz] (tool frame) [m/s, rad/s] held at a pose.

        The linear and angular speeds must be within the limits and the TCP inside the
        box; with `horizon` [s] > 0, also where the twist takes the TCP within that time.
        """
        tw = self._vector(twist_tool, 6, "twist [m/s, rad/s]")
        lim = self.limits
        v = float(np.linalg.norm(tw[:3]))
        w = float(np.linalg.norm(tw[3:]))
        if v > lim.max_tcp_speed * (1.0 + SPEED_RTOL):
            raise self._violation("tcp_speed", v, lim.max_tcp_speed)
        if w > lim.max_tcp_angular_speed * (1.0 + SPEED_RTOL):
            raise self._violation("tcp_angular_speed", w, lim.max_tcp_angular_speed)
        self.check_point(T_world_tool.translation, "TCP")
        if horizon > 0.0:
            ahead = T_world_tool.translation + np.asarray(T_world_tool.rotation) @ tw[:3] * horizon
            self.check_point(ahead, f"TCP {horizon:.3g} s ahead")

    def check_tool_step(self, T_prev: Pose, T_next: Pose, dt: float) -> None:
        """Two consecutive TCP setpoints `dt` [s] apart: both in the box, speeds in limits."""
        if not dt > 0.0:
            raise ConfigurationError(f"SafetyEnvelope.check_tool_step: dt must be > 0, got {dt}")
        self.check_point(T_next.translation, "TCP setpoint")
        dp, dr = T_prev.error_to(T_next)
        lim = self.limits
        if dp / dt > lim.max_tcp_speed * (1.0 + SPEED_RTOL):
            raise self._violation("tcp_speed", dp / dt, lim.max_tcp_speed,
                                  detail={"dt": dt, "distance": dp})
        if dr / dt > lim.max_tcp_angular_speed * (1.0 + SPEED_RTOL):
            raise self._violation("tcp_angular_speed", dr / dt, lim.max_tcp_angular_speed,
                                  detail={"dt": dt, "angle": dr})

    def check_joint_step(self, q_prev: Array | Sequence[float], q_next: Array | Sequence[float],
                         dt: float) -> Pose:
        """Two consecutive streamed joint setpoints `dt` [s] apart (the servo stream).

        `q_next` must be inside the joint limits with its TCP inside the box; the joint
        speeds and the TCP speeds between the two setpoints within the limits.

        Returns:
            T_world_tcp at `q_next` (so that callers need not compute FK twice).
        """
        if not dt > 0.0:
            raise ConfigurationError(f"SafetyEnvelope.check_joint_step: dt must be > 0, got {dt}")
        qp = self._vector(q_prev, dh.NJ, "previous joint setpoint [rad]")
        qn = self.check_joint_position(q_next)
        speed = np.abs(qn - qp) / dt
        j = int(np.argmax(speed))
        if speed[j] > self.limits.max_joint_speed * (1.0 + SPEED_RTOL):
            raise self._violation("joint_speed", float(speed[j]), self.limits.max_joint_speed,
                                  f"joint_speed: joint {j} at {speed[j]:.4g} rad/s exceeds "
                                  f"{self.limits.max_joint_speed:.4g} rad/s",
                                  {"joint": float(j), "dt": dt})
        T_next = self._fk(qn)
        self.check_tool_step(self._fk(qp), T_next, dt)
        return T_next

    def check_joint_path(self, q_start: Array | Sequence[float], q_goal: Array | Sequence[float],
                         samples: int = 50) -> None:
        """A joint-space interpolation: every sampled configuration in limits and box."""
        qs = self._vector(q_start, dh.NJ, "joint path start [rad]")
        qg = self.check_joint_position(q_goal)
        for s in np.linspace(0.0, 1.0, max(2, samples)):
            self.check_joint_target(qs + s * (qg - qs))

    def check_wrench(self, wrench: Array | Sequence[float]) -> None:
        """A measured or expected TCP wrench [N, N m] within the force and torque limits."""
        wr = self._vector(wrench, 6, "wrench [N, N m]")
        f = float(np.linalg.norm(wr[:3]))
        t = float(np.linalg.norm(wr[3:]))
        if f > self.limits.max_force:
            raise self._violation("force", f, self.limits.max_force,
                                  detail={"fx": float(wr[0]), "fy": float(wr[1]),
                                          "fz": float(wr[2])})
        if t > self.limits.max_torque:
            raise self._violation("torque", t, self.limits.max_torque,
                                  detail={"tx": float(wr[3]), "ty": float(wr[4]),
                                          "tz": float(wr[5])})


@dataclass
class _GuardState:
    fault: Fault | None = None
    violations: list[SafetyViolation] = field(default_factory=list)


class EnvelopeGuardedArm(Arm):
    """Any `Arm` behind the safety envelope.

    Every command is checked before it is forwarded: pose targets (TCP inside the box),
    path speeds, twists (speeds, and the TCP `twist_horizon` ahead inside the box).
    Each poll of `motion_state()` also checks the measured TCP position, and each
    `wrench_tool()` the measured wrench. A violation is not raised: the wrapped arm is
    stopped, the violation is recorded, and `fault()` / `motion_state()` report it, so
    the running leaf fails with the reason. The fault latches: later motion commands are
    refused (the arm stays stopped) until `clear_fault()`.

    Args:
        arm: The arm to guard (SimArm, UrRtdeArm, a fake).
        envelope: The envelope (its kinematics are not needed here).
        twist_horizon: Look-ahead of twist checks [s].
    """

    def __init__(self, arm: Arm, envelope: SafetyEnvelope, *, twist_horizon: float = 0.1
                 ) -> None:
        self.arm = arm
        self.name = arm.name
        self.envelope = envelope if envelope.arm else SafetyEnvelope(
            envelope.limits, envelope.kinematics, arm=arm.name)
        self.twist_horizon = float(twist_horizon)
        self._state = _GuardState()

    @property
    def violations(self) -> tuple[SafetyViolation, ...]:
        """Every violation seen, oldest first."""
        return tuple(self._state.violations)

    def clear_fault(self) -> None:
        """Forget the latched safety fault (an operator decision)."""
        self._state.fault = None

    def recover(self) -> bool:
        """Recover the wrapped arm first, then forget the envelope's own fault."""
        if not self.arm.recover():
            return False
        self._state.fault = None
        return True

    def _reject(self, violation: SafetyViolation) -> None:
        self._state.violations.append(violation)
        if self._state.fault is None:
            self._state.fault = violation.to_fault()
        self.arm.stop()

    def _latched(self) -> bool:
        if self._state.fault is not None:
            self.arm.stop()
            return True
        return False

    # -- Arm interface ------------------------------------------------------------------
    def tool_pose(self) -> Pose:
        return self.arm.tool_pose()

    def move_tool(self, target_world: Pose, *, linear_speed: float,
                  angular_speed: float) -> None:
        if self._latched():
            return
        try:
            self.envelope.check_speeds(linear_speed, angular_speed)
            self.envelope.check_tool_target(target_world)
            # The box is convex: a straight line between two inside points stays inside.
            self.envelope.check_point(self.arm.tool_pose().translation, "TCP")
        except SafetyViolation as v:
            self._reject(v)
            return
        self.arm.move_tool(target_world, linear_speed=linear_speed, angular_speed=angular_speed)

    def move_tool_joint_space(self, target_world: Pose, *, linear_speed: float,
                              angular_speed: float) -> None:
        if self._latched():
            return
        try:
            self.envelope.check_speeds(linear_speed, angular_speed)
            self.envelope.check_tool_target(target_world)
        except SafetyViolation as v:
            self._reject(v)
            return
        self.arm.move_tool_joint_space(target_world, linear_speed=linear_speed,
                                       angular_speed=angular_speed)

    def servo_twist(self, twist_tool: Array) -> None:
        if self._latched():
            return
        try:
            self.envelope.check_twist(twist_tool, self.arm.tool_pose(),
                                      horizon=self.twist_horizon)
        except SafetyViolation as v:
            self._reject(v)
            return
        self.arm.servo_twist(np.asarray(twist_tool, dtype=float))

    def motion_state(self) -> MotionState:
        if self._state.fault is not None:
            return MotionState.FAULT
        state = self.arm.motion_state()
        if state is MotionState.MOVING:
            try:
                self.envelope.check_point(self.arm.tool_pose().translation, "measured TCP")
            except SafetyViolation as v:
                self._reject(v)
                return MotionState.FAULT
        return state

    def wrench_tool(self) -> Array:
        wrench = self.arm.wrench_tool()
        try:
            self.envelope.check_wrench(wrench)
        except SafetyViolation as v:
            self._reject(v)
        return wrench

    def stop(self) -> None:
        self.arm.stop()

    def fault(self) -> Fault | None:
        return self._state.fault or self.arm.fault()

    def __getattr__(self, name: str) -> object:
        # Backend-specific extras of the wrapped arm (e.g. SimArm.joint_positions).
        if name.startswith("_") or name in ("arm", "envelope"):
            raise AttributeError(name)
        return getattr(self.arm, name)
