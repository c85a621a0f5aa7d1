"""The UR5e as a Pinocchio model, built joint by joint from the DH table in `dh.py`.

Not built through `pinocchio.buildModelFromMJCF`, which drops the root body's pose and
ignores actuator limits. Joint i's frame is DH frame i-1 turned by joint i (the same
frames as the MuJoCo bodies of `mjcf.py`); frame `tool0` is DH frame 6 (the flange,
z out of it), and an optional fixed frame `tcp` sits at a given offset from `tool0`.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from bt_cable.errors import ConfigurationError
from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e import dh


def _se3(pose: Pose) -> pin.SE3:
    return pin.SE3(np.array(pose.rotation), np.array(pose.translation))


def _check_pose(value: object, what: str) -> Pose:
    if not isinstance(value, Pose):
        raise ConfigurationError(
            f"build_pinocchio_model: {what} must be a bt_cable.robots.pose.Pose, "
            f"got {type(value).__name__}")
    rot = value.rotation
    if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
        raise ConfigurationError(f"build_pinocchio_model: {what}.rotation is not a rotation")
    return value


def build_pinocchio_model(*, pose_world_base: Pose | None = None,
                          pose_tool0_tcp: Pose | None = None,
                          prefix: str = "") -> pin.Model:
    """Build the UR5e kinematic and dynamic model.

    Args:
        pose_world_base: Pose of the arm base (DH frame 0, the UR controller's base
            frame) in the model's world (`universe`) frame; identity if None.
        pose_tool0_tcp: Fixed pose of the tool centre point in the flange frame; adds a
            frame `<prefix>tcp` when given.
        prefix: Prefix of every joint and frame name (e.g. "left_").

    Returns:
        A model with six revolute joints named as in `dh.JOINT_NAMES`, position, velocity
        and effort limits from the table, link inertias, rotor armature and joint damping
        (as in the MuJoCo model), and the frames `<prefix>base`,
        one body frame per link, `<prefix>tool0` and optionally `<prefix>tcp`.

    Raises:
        ConfigurationError: If a pose is not a `Pose` with a proper rotation.
    """
    base = _check_pose(pose_world_base, "pose_world_base") if pose_world_base is not None \
        else Pose.identity()
    model = pin.Model()
    model.name = f"{prefix}ur5e"
    model.addFrame(pin.Frame(f"{prefix}base", 0, 0, _se3(base), pin.FrameType.FIXED_JOINT),
                   False)
    parent = 0
    previous_frame = 0
    for i in range(dh.NJ):
        if i == 0:
            placement = _se3(base)
        else:
            lt = dh.link_transform(i - 1)
            placement = pin.SE3(lt.rotation, lt.translation)
        joint_id = model.addJoint(
            parent, pin.JointModelRZ(), placement, prefix + dh.JOINT_NAMES[i],
            np.array([dh.EFFORT_MAX[i]]), np.array([dh.V_MAX[i]]),
            np.array([dh.Q_LOWER[i]]), np.array([dh.Q_UPPER[i]]))
        lt_i = dh.link_transform(i)
        com = lt_i.rotation @ dh.COM[i] + lt_i.translation
        inertia = lt_i.rotation @ dh.INERTIA[i] @ lt_i.rotation.T
        model.appendBodyToJoint(joint_id, pin.Inertia(float(dh.MASS[i]), com, inertia),
                                pin.SE3.Identity())
        previous_frame = model.addBodyFrame(prefix + dh.LINK_NAMES[i], joint_id,
                                            pin.SE3.Identity(), previous_frame)
        parent = joint_id
    model.armature = np.array(dh.ARMATURE)
    model.damping = np.array(dh.DAMPING)
    lt6 = dh.link_transform(dh.NJ - 1)
    tool0 = model.addFrame(
        pin.Frame(f"{prefix}tool0", parent, previous_frame, pin.SE3(lt6.rotation, lt6.translation),
                  pin.FrameType.OP_FRAME), False)
    if pose_tool0_tcp is not None:
        tcp = _check_pose(pose_tool0_tcp, "pose_tool0_tcp")
        placement_tcp = model.frames[tool0].placement * _se3(tcp)
        model.addFrame(pin.Frame(f"{prefix}tcp", parent, tool0, placement_tcp,
                                 pin.FrameType.OP_FRAME), False)
    return model
