"""One differential-IK step as a small QP over Pinocchio frame Jacobians."""

from __future__ import annotations

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from bt_cable.errors import BtCableError, ConfigurationError
from bt_cable.robots.ik.qp_backends import QpBackend, QpResult, make_backend
from bt_cable.robots.pose import Pose

Array = npt.NDArray[np.float64]


class IKInfeasibleError(BtCableError):
    """The IK QP has no solution (the joint bounds contradict each other, or the solver failed).

    Attributes:
        q: Measured joint positions the step started from [rad].
        H: QP Hessian (variables: joint velocities [rad/s]).
        c: QP linear term.
        lb: Lower bounds on the joint velocities [rad/s].
        ub: Upper bounds on the joint velocities [rad/s].
        solver: Solver name.
        result: What the solver returned.
    """

    def __init__(self, message: str, *, q: Array, H: Array, c: Array, lb: Array, ub: Array,
                 solver: str, result: QpResult | None) -> None:
        super().__init__(message)
        self.q = q
        self.H = H
        self.c = c
        self.lb = lb
        self.ub = ub
        self.solver = solver
        self.result = result



#: Iterations and tolerance [m, rad] of `DiffIK.solve` (goals of joint-space moves).
GOAL_IK_ITERATIONS = 500
GOAL_IK_TOLERANCE = (1e-5, 1e-4)


class DiffIK:
    """Differential IK for one frame of a Pinocchio model, one QP per control step.

    Each step solves, over joint velocities v [rad/s] (the step is dq = v * dt),

        min |J v - t|^2_W + damping * |v|^2
        s.t. q + v dt in [lower + margin, upper - margin],  |v| <= velocity_limit,

    where J is the frame Jacobian in the frame's own axes (LOCAL) at the measured q and
    t [m/s, rad/s] the desired frame twist in those axes: `gain / dt` times the pose
    error `log6(T_world_frame^-1 T_world_target)`, plus the feed-forward `twist_frame`.

    Near singularities the damped solution can ask for more than the velocity limits
    allow. When a speed limit binds in the QP's solution, the whole desired twist is
    scaled down (one factor for all joints) until the damped unconstrained solution fits
    the speed limits, and the QP is solved again: the step keeps its direction instead
    of being clipped joint by joint. Position limits stay hard constraints throughout.

    Args:
        model: The arm's Pinocchio model (e.g. `build_pinocchio_model`).
        frame: Name of the frame to drive.
        solver: QP solver: "daqp", "osqp" (persistent, warm-started), or
            "qpsolvers:<name>".
        dt: Control period [s].
        gain: Fraction of the pose error corrected per step, in (0, 1].
        position_weight: Weight of the translational task rows [1/(m/s)^2].
        orientation_weight: Weight of the rotational task rows [1/(rad/s)^2].
        damping: Tikhonov regularisation on v [relative to the task weights].
        position_margin: Joint position margin kept inside the limits [rad].
        velocity_limit: Joint speed limits [rad/s]; the model's `velocityLimit` if None.

    Raises:
        ConfigurationError: If an argument is out of range or the frame is unknown.
    """

    def __init__(self, model: pin.Model, frame: str = "tcp", solver: str = "daqp",
                 dt: float = 0.002, *, gain: float = 1.0, position_weight: float = 1.0,
                 orientation_weight: float = 1.0, damping: float = 1e-6,
                 position_margin: float = 0.01,
                 velocity_limit: Array | None = None) -> None:
        if not isinstance(model, pin.Model):
            raise ConfigurationError(
                f"DiffIK: model must be a pinocchio.Model, got {type(model).__name__}")
        if model.nq != model.nv:
            raise ConfigurationError(
                f"DiffIK: expected a model with nq == nv (revolute/prismatic joints), got "
                f"nq={model.nq}, nv={model.nv}")
        if not model.existFrame(frame):
            names = ", ".join(f.name for f in model.frames)
            raise ConfigurationError(f"DiffIK: unknown frame {frame!r}; the model has {names}")
        if not dt > 0.0:
            raise ConfigurationError(f"DiffIK: dt must be > 0 [s], got {dt}")
        if not 0.0 < gain <= 1.0:
            raise ConfigurationError(f"DiffIK: gain must be in (0, 1], got {gain}")
        if position_weight <= 0.0 or orientation_weight <= 0.0:
            raise ConfigurationError(
                f"DiffIK: task weights must be > 0, got position_weight={position_weight}, "
                f"orientation_weight={orientation_weight}")
        if not damping > 0.0:
            raise ConfigurationError(f"DiffIK: damping must be > 0, got {damping}")
        if position_margin < 0.0:
            raise ConfigurationError(
                f"DiffIK: position_margin must be >= 0 [rad], got {position_margin}")
        n = model.nv
        vmax = np.array(model.velocityLimit if velocity_limit is None else velocity_limit,
                        dtype=float).reshape(-1)
        if vmax.shape != (n,) or not np.all(vmax > 0.0):
            raise ConfigurationError(
                f"DiffIK: velocity_limit must be {n} positive speeds [rad/s], got {vmax}")
        lower = np.array(model.lowerPositionLimit, dtype=float) + position_margin
        upper = np.array(model.upperPositionLimit, dtype=float) - position_margin
        if np.any(lower > upper):
            raise ConfigurationError(
                f"DiffIK: position_margin {position_margin} [rad] leaves no room inside the "
                f"joint limits")

        self._model = model
        self._data = model.createData()
        self._frame = frame
        self._frame_id = model.getFrameId(frame)
        self._dt = float(dt)
        self._gain = float(gain)
        self._w = np.array([position_weight] * 3 + [orientation_weight] * 3)
        self._damping_eye = damping * np.eye(n)
        self._vmax = vmax
        self._lower = lower
        self._upper = upper
        self._n = n
        self._backend: QpBackend = make_backend(solver, n)
        self._solver = solver
        self._last_scale = 1.0
        self._shape = (n,)
        self._gain_dt = self._gain / self._dt
        self._inv_dt = 1.0 / self._dt
        self._lower_dt = lower / self._dt
        self._upper_dt = upper / self._dt
        self._neg_vmax = -vmax
        # A solution component this close to its speed limit counts as "limit active".
        self._vmax_active = vmax * (1.0 - 1e-7)
        self._target_pose: Pose | None = None
        self._target_se3 = pin.SE3.Identity()

    @property
    def solver(self) -> str:
        """Name of the QP solver in use."""
        return self._solver

    @property
    def dt(self) -> float:
        """Control period [s]."""
        return self._dt

    @property
    def frame(self) -> str:
        """Name of the driven frame."""
        return self._frame

    @property
    def last_scale(self) -> float:
        """Factor (<= 1) the desired twist was scaled by in the last step."""
        return self._last_scale

    def _check_q(self, q: Array) -> Array:
        qa = np.asarray(q, dtype=float)
        if qa.shape != (self._n,):
            raise ConfigurationError(
                f"DiffIK: q must have shape ({self._n},), got {qa.shape}")
        return qa

    def fk(self, q: Array) -> Pose:
        """Pose of the driven frame in the world frame (T_world_frame) at `q` [rad]."""
        qa = self._check_q(q)
        pin.forwardKinematics(self._model, self._data, qa)
        m = pin.updateFramePlacement(self._model, self._data, self._frame_id)
        return Pose(m.rotation, m.translation)

    def jacobian(self, q: Array) -> Array:
        """Frame Jacobian (6 x nv) at `q`, rows [v; w] in the frame's own axes (LOCAL)."""
        qa = self._check_q(q)
        pin.computeJointJacobians(self._model, self._data, qa)
        pin.updateFramePlacement(self._model, self._data, self._frame_id)
        return np.array(pin.getFrameJacobian(self._model, self._data, self._frame_id,
                                             pin.ReferenceFrame.LOCAL))

    def solve(self, q0: Array, target_pose_world: Pose, *,
              iterations: int = GOAL_IK_ITERATIONS,
              tolerance: tuple[float, float] = GOAL_IK_TOLERANCE) -> Array | None:
        """Joint positions reaching `target_pose_world`, iterated from `q0` [rad], or None.

        Repeats `step` (so the joint limits hold) until a step is negligible or
        `iterations` are spent; None when the result misses the target by more than
        `tolerance` (position [m], rotation [rad]) or a step is infeasible. For the goal
        of a joint-space move, where the path in between is not Cartesian.
        """
        q = np.array(q0, dtype=float)
        for _ in range(iterations):
            try:
                dq = self.step(q, target_pose_world=target_pose_world)
            except IKInfeasibleError:
                return None
            q += dq
            if float(np.max(np.abs(dq))) < 1e-9:
                break
        dp, dr = self.fk(q).error_to(target_pose_world)
        return q if dp < tolerance[0] and dr < tolerance[1] else None

    def step(self, q: Array, target_pose_world: Pose | None = None,
             twist_frame: Array | None = None) -> Array:
        """One IK step from the measured joint positions.

        Args:
            q: Measured joint positions [rad].
            target_pose_world: Desired pose of the frame in the world frame (T_world_frame).
            twist_frame: Desired frame twist [vx, vy, vz, wx, wy, wz] in the frame's own
                axes [m/s, rad/s]; a feed-forward when a target is also given.

        Returns:
            The joint step dq [rad] for this period (q_next = q + dq).

        Raises:
            ConfigurationError: If neither a target nor a twist is given, or shapes are wrong.
            IKInfeasibleError: If the joint bounds admit no step or the solver fails.
        """
        qa = np.asarray(q, dtype=float)
        if qa.shape != self._shape:
            raise ConfigurationError(f"DiffIK.step: q must have shape ({self._n},), got {qa.shape}")
        model, data, fid = self._model, self._data, self._frame_id
        pin.computeJointJacobians(model, data, qa)
        oMf = pin.updateFramePlacement(model, data, fid)
        J = pin.getFrameJacobian(model, data, fid, pin.ReferenceFrame.LOCAL)

        if target_pose_world is not None:
            if target_pose_world is not self._target_pose:
                self._target_pose = target_pose_world
                self._target_se3 = pin.SE3(target_pose_world.rotation,
                                           target_pose_world.translation)
            twist = pin.log6(oMf.actInv(self._target_se3)).vector * self._gain_dt
            if twist_frame is not None:
                twist += self._check_twist(twist_frame)
        elif twist_frame is not None:
            twist = self._check_twist(twist_frame)
        else:
            raise ConfigurationError("DiffIK.step: give target_pose_world, twist_frame or both")

        JW = J.T * self._w
        H = JW @ J
        H += self._damping_eye
        g = JW @ twist
        lb = np.maximum(self._lower_dt - qa * self._inv_dt, self._neg_vmax)
        ub = np.minimum(self._upper_dt - qa * self._inv_dt, self._vmax)
        self._last_scale = 1.0
        v = self._solve(qa, H, -g, lb, ub)
        if (np.abs(v) - self._vmax_active).max() >= 0.0:
            # A speed limit binds: scale the whole desired twist so that the damped
            # solution fits the speed limits (the step keeps its direction), then solve
            # again. Joints are never clipped one by one.
            v0 = np.linalg.solve(H, g)
            ratio = float(np.max(np.abs(v0) / self._vmax))
            if ratio > 1.0:
                self._last_scale = 1.0 / ratio
                v = self._solve(qa, H, -g / ratio, lb, ub)
        return v * self._dt

    def _check_twist(self, twist_frame: Array) -> Array:
        tw = np.asarray(twist_frame, dtype=float)
        if tw.shape != (6,):
            raise ConfigurationError(
                f"DiffIK.step: twist_frame must have shape (6,), got {tw.shape}")
        return tw

    def _solve(self, q: Array, H: Array, c: Array, lb: Array, ub: Array) -> Array:
        result = self._backend.solve(H, c, lb, ub)
        if result.ok and result.x is not None:
            return result.x
        bad = [int(i) for i in np.nonzero(lb > ub)[0]]
        if bad:
            message = (
                f"IK infeasible: joint(s) {bad} at q={q[bad]} [rad] are farther outside "
                f"their limits [{self._lower[bad]}, {self._upper[bad]}] (margin included) "
                f"than one step at the speed limit recovers ({self._solver}: {result.status})")
        else:
            message = f"IK QP failed ({self._solver}: {result.status})"
        raise IKInfeasibleError(message, q=q.copy(), H=H, c=c, lb=lb, ub=ub,
                                solver=self._solver, result=result)
