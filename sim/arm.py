"""A simulated UR5e: Cartesian commands tracked by differential IK on MuJoCo position servos."""

from __future__ import annotations

import mujoco
import numpy as np
import numpy.typing as npt

from bt_cable.errors import BackendError
from bt_cable.robots.arm_motion import ArmMode, ArmMotion, joint_move_duration, within
from bt_cable.robots.ik.diff_ik import DiffIK, IKInfeasibleError
from bt_cable.robots.interface import Arm, Fault, FaultKind, MotionState
from bt_cable.robots.pose import Pose
from bt_cable.robots.trajectory import JointPath, ToolPath
from bt_cable.robots.ur5e.mjcf import servo_ctrl
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model
from bt_cable.sim.scene.cell import ArmNames

Array = npt.NDArray[np.float64]

#: A pose target counts as reached within this distance [m] and angle [rad].
REACH_TOLERANCE = (1.0e-3, np.deg2rad(0.5))

#: Fraction of the measured pose error the IK corrects per physics step.
IK_GAIN = 0.2

#: A wrist force above this [N] triggers a protective stop (the UR5e's default limit).
PROTECTIVE_STOP_FORCE = 150.0

#: Largest joint-space distance [rad] the servo reference may lead the measured joints
#: by (bounds the force an obstructed arm builds up; the whole lead vector is scaled).
MAX_SERVO_LEAD = 0.01


#: Joint speed used by joint-space moves [rad/s] (below the UR5e's limits).
JOINT_MOVE_SPEED = 1.0



class SimArm(Arm):
    """One UR5e of the MuJoCo cell.

    The TCP reference (a straight-line path, or an integrated twist) is turned into a
    joint step by `DiffIK` from the measured joint positions at every physics step, and
    sent to the joint servos with velocity feed-forward (`servo_ctrl`). Holding costs no
    IK: the servos keep the last reference.

    Args:
        model: The compiled scene.
        data: Its state.
        names: Element names of this arm (from the scene spec).
        solver: QP solver of the IK.
        cable_abort_force: Stop with a fault when the cables press on the tool with more
            than this [N] (the sum of the contact force magnitudes) for
            `cable_abort_time` [s]: cables caught on the tool, where the paper's operator
            aborted the insertion (VI-D). 0 disables the watch.
        cable_abort_time: See `cable_abort_force` [s].
    """

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, names: ArmNames,
                 solver: str = "daqp", cable_abort_force: float = 0.0,
                 cable_abort_time: float = 0.5) -> None:
        self.name = names.prefix.rstrip("_")
        self._model = model
        self._data = data
        self._names = names
        self._qadr = np.array([model.joint(j).qposadr[0] for j in names.joints])
        self._act = np.array([model.actuator(a).id for a in names.actuators])
        self._tcp_site = model.site(names.tcp_site).id
        flange_body = model.site(names.flange_site).bodyid[0]
        self._tool_bodies = self._subtree(model, int(flange_body))
        # Indexed by geom id + 1, so that "no geom" (-1, a flex side) reads False.
        self._is_tool_geom = np.zeros(model.ngeom + 1, dtype=bool)
        self._is_tool_geom[1:] = np.isin(model.geom_bodyid, self._tool_bodies)
        self._f6 = np.zeros(6)
        self._wrench_cache: tuple[float, Array] | None = None
        self._cable_load = 0.0
        self._cable_abort = (float(cable_abort_force), float(cable_abort_time))
        self._cable_since: float | None = None
        self._cable_peak = 0.0
        pose_world_flange = self._site_pose(model.site(names.flange_site).id)
        pose_flange_tcp = pose_world_flange.inverse() @ self._site_pose(self._tcp_site)
        pin_model = build_pinocchio_model(pose_world_base=names.base_pose_world,
                                          pose_tool0_tcp=pose_flange_tcp)
        self._ik = DiffIK(pin_model, frame="tcp", solver=solver, dt=model.opt.timestep,
                          gain=IK_GAIN)
        # Offline solver for joint-space goals: large steps, no servo in the loop.
        self._ik_offline = DiffIK(pin_model, frame="tcp", solver=solver, dt=0.01, gain=1.0)
        self._motion = ArmMotion()
        self._q_hold = data.qpos[self._qadr].copy()
        self._q_cmd = self._q_hold.copy()
        data.ctrl[self._act] = servo_ctrl(self._q_hold)

    @staticmethod
    def _subtree(model: mujoco.MjModel, root: int) -> Array:
        bodies = [b for b in range(model.nbody) if _is_descendant(model, b, root)]
        return np.array(bodies, dtype=np.int64)

    def _site_pose(self, site: int) -> Pose:
        return Pose(self._data.site_xmat[site].reshape(3, 3), self._data.site_xpos[site])

    # -- Arm interface --------------------------------------------------------------
    def tool_pose(self) -> Pose:
        return self._site_pose(self._tcp_site)

    def joint_positions(self) -> Array:
        """Measured joint positions [rad]."""
        return np.array(self._data.qpos[self._qadr])

    def move_tool(self, target_world: Pose, *, linear_speed: float,
                  angular_speed: float) -> None:
        if not (linear_speed > 0.0 and angular_speed > 0.0):
            raise BackendError(f"{self.name}: speeds must be > 0, got {linear_speed}, "
                             f"{angular_speed}")
        start = self._reference_now()
        self._motion.follow_path(ToolPath.plan(start, target_world, float(self._data.time),
                                               linear_speed, angular_speed))

    def move_tool_joint_space(self, target_world: Pose, *, linear_speed: float,
                              angular_speed: float) -> None:
        if not (linear_speed > 0.0 and angular_speed > 0.0):
            raise BackendError(f"{self.name}: speeds must be > 0, got {linear_speed}, "
                             f"{angular_speed}")
        q_start = self.joint_positions()
        q_goal = self._solve_ik(q_start, target_world)
        if q_goal is None:
            self._motion.latch(Fault(FaultKind.IK_INFEASIBLE, "IK: joint-space target unreachable",
                                     {"x": float(target_world.translation[0]),
                                      "y": float(target_world.translation[1]),
                                      "z": float(target_world.translation[2]),
                                      "time": float(self._data.time)}))
            self.stop()
            return
        distance, angle = self.tool_pose().error_to(target_world)
        # A cubic time law peaks at 1.5x the mean joint speed, within the UR5e's limits.
        duration = joint_move_duration(distance, angle, q_start, q_goal,
                                       linear_speed=linear_speed, angular_speed=angular_speed,
                                       joint_speed=JOINT_MOVE_SPEED)
        self._motion.follow_joint_path(JointPath(q_start, q_goal, target_world,
                                                 float(self._data.time), duration))

    def _solve_ik(self, q0: Array, target: Pose) -> Array | None:
        """An IK solution of `target` near `q0` (iterated differential IK), or None."""
        return self._ik_offline.solve(q0, target)

    def servo_twist(self, twist_tool: Array) -> None:
        tw = np.asarray(twist_tool, dtype=float)
        if tw.shape != (6,) or not np.all(np.isfinite(tw)):
            raise BackendError(f"{self.name}: twist must be 6 finite numbers, got {tw}")
        self._motion.follow_twist(tw, self._reference_now)

    def motion_state(self) -> MotionState:
        return self._motion.state()

    def wrench_tool(self) -> Array:
        """External wrench on the tool (everything below the flange), at the TCP, in tool axes.

        An ideal wrist F/T sensor with perfect payload compensation: the sum of the
        contact forces on the tool's geoms from anything outside the tool (scenery,
        cables, the other arm). Flex (cable) contacts are included.
        """
        m, d = self._model, self._data
        now = float(d.time)
        if self._wrench_cache is not None and self._wrench_cache[0] == now:
            return self._wrench_cache[1].copy()
        pose = self.tool_pose()
        force = np.zeros(3)
        torque = np.zeros(3)
        cable_load = 0.0
        ncon = d.ncon
        if ncon:
            geoms = d.contact.geom[:ncon]
            g1_tool = self._is_tool_geom[geoms[:, 0] + 1]
            g2_tool = self._is_tool_geom[geoms[:, 1] + 1]
            picked = np.nonzero((g1_tool != g2_tool) & (d.contact.efc_address[:ncon] >= 0))[0]
            f6 = self._f6
            for i in picked:
                mujoco.mj_contactForce(m, d, int(i), f6)
                frame = d.contact.frame[i].reshape(3, 3)  # rows: normal, tangent1, tangent2
                f_world = frame.T @ f6[:3]  # the force geom1 exerts on geom2
                if g1_tool[i]:
                    f_world = -f_world
                if geoms[i, 1 if g1_tool[i] else 0] < 0:  # the other side is a cable (flex)
                    cable_load += float(np.linalg.norm(f_world))
                force += f_world
                r = d.contact.pos[i] - pose.translation
                torque += (r[1] * f_world[2] - r[2] * f_world[1],
                           r[2] * f_world[0] - r[0] * f_world[2],
                           r[0] * f_world[1] - r[1] * f_world[0])
        rt = pose.rotation.T
        wrench = np.concatenate([rt @ force, rt @ torque])
        self._wrench_cache = (now, wrench)  # the state changes only when time advances
        self._cable_load = cable_load
        return wrench.copy()

    def cable_load(self) -> float:
        """Sum of the magnitudes of the cable contact forces on the tool now [N]."""
        self.wrench_tool()  # computes it with the wrench, once per time step
        return self._cable_load

    def stop(self) -> None:
        self._q_hold = self.joint_positions()
        self._q_cmd = self._q_hold.copy()
        self._motion.hold()
        self._data.ctrl[self._act] = servo_ctrl(self._q_hold)

    def fault(self) -> Fault | None:
        return self._motion.fault

    def recover(self) -> bool:
        """Clear the fault and hold the measured joints (every sim fault is recoverable:
        the physics goes on, and a load that persists stops the arm again)."""
        if self._motion.fault is not None:
            self._motion.clear_fault()
            self._cable_since = None
            self.stop()
        return True

    def check_protective_stop(self) -> None:
        """Stop with a fault when the wrist force exceeds the protective-stop limit."""
        if self._motion.fault is not None:
            return
        force = float(np.linalg.norm(self.wrench_tool()[:3]))
        if force > PROTECTIVE_STOP_FORCE:
            self._motion.latch(Fault(FaultKind.PROTECTIVE_STOP,
                                     "protective stop: wrist force limit exceeded",
                                     {"force": force, "limit": PROTECTIVE_STOP_FORCE,
                                      "time": float(self._data.time)}))
            self.stop()
            return
        limit, hold = self._cable_abort
        if limit <= 0.0:
            return
        now, load = float(self._data.time), self.cable_load()
        if load <= limit:
            self._cable_since = None
            return
        if self._cable_since is None:
            self._cable_since, self._cable_peak = now, load
        self._cable_peak = max(self._cable_peak, load)
        if now - self._cable_since >= hold:
            self._motion.latch(Fault(
                FaultKind.CABLE_SNAG, "cables caught on the tool: aborted",
                {"cable_force": load, "peak_cable_force": self._cable_peak, "limit": limit,
                 "held": now - self._cable_since, "time": now}))
            self.stop()

    # -- control ------------------------------------------------------------------------
    def _reference_now(self) -> Pose:
        """Where the current command wants the tool now (measured pose when holding)."""
        return self._motion.reference(float(self._data.time), self.tool_pose, self._ik.fk)

    def control(self, dt: float) -> None:
        """Compute the servo controls for the next physics step of `dt` [s]."""
        motion = self._motion
        if motion.mode is ArmMode.HOLD or motion.fault is not None:
            return
        t_next = float(self._data.time) + dt
        if motion.mode is ArmMode.JOINT:
            self._control_joint(t_next, dt)
            return
        if motion.mode is ArmMode.PATH:
            path = motion.path
            assert path is not None
            ref, twist = path.reference(t_next)
            if t_next >= path.t0 + path.duration:
                motion.reached = within(self.tool_pose(), path.target, REACH_TOLERANCE)
        else:
            ref = motion.advance_twist(dt)
            twist = motion.twist_tool
        q = self.joint_positions()
        try:
            dq = self._ik.step(q, target_pose_world=ref, twist_frame=twist)
        except IKInfeasibleError as exc:
            motion.latch(Fault(FaultKind.IK_INFEASIBLE, f"IK infeasible: {exc}",
                               {"time": float(self._data.time)}))
            self.stop()
            return
        # The servo reference integrates the IK steps (computed on the measured pose), so
        # a steady load (cables pushing back) leaves no steady tracking error.
        lead = self._q_cmd + dq - q
        norm = float(np.linalg.norm(lead))
        if norm > MAX_SERVO_LEAD:
            lead *= MAX_SERVO_LEAD / norm
        q_cmd = q + lead
        qd_ref = (q_cmd - self._q_cmd) / dt  # the reference's own speed: ~0 when blocked
        self._q_cmd = q_cmd
        self._data.ctrl[self._act] = servo_ctrl(q_cmd, qd_ref)


    def _control_joint(self, t_next: float, dt: float) -> None:
        path = self._motion.joint_path
        assert path is not None
        if t_next >= path.t0 + path.duration:
            # Arrived in joint space: close the loop on the measured tool pose from here
            # (a path of zero length), which removes the servo's residual error.
            self._motion.path = ToolPath.plan(path.target, path.target, t_next, 1.0, 1.0)
            self._motion.mode = ArmMode.PATH
            self.control(dt)
            return
        q_ref, qd_ref = path.reference(t_next)
        self._q_cmd = q_ref
        self._data.ctrl[self._act] = servo_ctrl(q_ref, qd_ref)

def _is_descendant(model: mujoco.MjModel, body: int, root: int) -> bool:
    while body > 0:
        if body == root:
            return True
        body = int(model.body_parentid[body])
    return root == 0
