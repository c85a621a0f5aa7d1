"""The Pinocchio and MuJoCo UR5e models against ur_analytic_ik and against each other."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
import ur_analytic_ik
from robot_fixtures import TCP_OFFSET, random_q

from bt_cable.errors import ConfigurationError
from bt_cable.robots.pose import Pose, rotation_about
from bt_cable.robots.ur5e import dh
from bt_cable.robots.ur5e.mjcf import arm_mjcf, standalone_mjcf
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model


def _rot_err(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.linalg.norm(pin.log3(a.T @ b)))


def test_dh_table_is_the_published_ur5e() -> None:
    assert dh.D.tolist() == [0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996]
    assert dh.A.tolist() == [0.0, -0.425, -0.3922, 0.0, 0.0, 0.0]
    np.testing.assert_array_equal(dh.ALPHA, [np.pi / 2, 0, 0, np.pi / 2, -np.pi / 2, 0])
    assert dh.MASS.tolist() == [3.761, 8.058, 2.846, 1.37, 1.3, 0.365]


def test_pinocchio_tool0_matches_ur_analytic_ik(pin_model: pin.Model) -> None:
    rng = np.random.default_rng(0)
    data = pin_model.createData()
    fid = pin_model.getFrameId("tool0")
    worst_p, worst_r = 0.0, 0.0
    for q in random_q(rng, 1000):
        pin.framesForwardKinematics(pin_model, data, q)
        ref = ur_analytic_ik.ur5e.forward_kinematics(*q)
        m = data.oMf[fid]
        worst_p = max(worst_p, float(np.linalg.norm(m.translation - ref[:3, 3])))
        worst_r = max(worst_r, _rot_err(m.rotation, ref[:3, :3]))
    assert worst_p < 1e-9
    assert worst_r < 1e-9


def test_pinocchio_tcp_matches_ur_analytic_ik_with_tcp(pin_model: pin.Model) -> None:
    rng = np.random.default_rng(1)
    data = pin_model.createData()
    fid = pin_model.getFrameId("tcp")
    for q in random_q(rng, 200):
        pin.framesForwardKinematics(pin_model, data, q)
        ref = ur_analytic_ik.ur5e.forward_kinematics(*q) @ TCP_OFFSET.matrix()
        assert np.linalg.norm(data.oMf[fid].translation - ref[:3, 3]) < 1e-9
        assert _rot_err(data.oMf[fid].rotation, ref[:3, :3]) < 1e-9


def test_pinocchio_base_pose_moves_every_frame() -> None:
    base = Pose(rotation_about([0.3, -0.2, 1.0], 0.7), np.array([0.4, -0.3, 0.8]))
    moved = build_pinocchio_model(pose_world_base=base)
    plain = build_pinocchio_model()
    dm, dp = moved.createData(), plain.createData()
    q = np.array([0.1, -1.0, 1.2, -0.4, 0.8, 2.0])
    pin.framesForwardKinematics(moved, dm, q)
    pin.framesForwardKinematics(plain, dp, q)
    for name in ("base", "wrist_2_link", "tool0"):
        expect = base.matrix() @ dp.oMf[plain.getFrameId(name)].homogeneous
        np.testing.assert_allclose(dm.oMf[moved.getFrameId(name)].homogeneous, expect,
                                   atol=1e-12)


def test_pinocchio_limits_come_from_the_table(pin_model: pin.Model) -> None:
    np.testing.assert_array_equal(pin_model.lowerPositionLimit, dh.Q_LOWER)
    np.testing.assert_array_equal(pin_model.upperPositionLimit, dh.Q_UPPER)
    np.testing.assert_array_equal(pin_model.velocityLimit, dh.V_MAX)
    np.testing.assert_array_equal(pin_model.effortLimit, dh.EFFORT_MAX)
    assert [pin_model.names[i] for i in range(1, 7)] == list(dh.JOINT_NAMES)


def test_pinocchio_prefix_and_bad_poses() -> None:
    model = build_pinocchio_model(prefix="left_", pose_tool0_tcp=Pose.identity())
    assert model.existFrame("left_tool0") and model.existFrame("left_tcp")
    assert model.names[1] == "left_shoulder_pan_joint"
    with pytest.raises(ConfigurationError, match="pose_world_base must be a"):
        build_pinocchio_model(pose_world_base=np.eye(4))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="not a rotation"):
        build_pinocchio_model(pose_tool0_tcp=Pose(np.diag([1.0, 1.0, -1.0]), np.zeros(3)))


def test_mujoco_flange_site_matches_pinocchio_tool0(pin_model: pin.Model,
                                                      mj_model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(2)
    data = mujoco.MjData(mj_model)
    pdata = pin_model.createData()
    sid = mj_model.site("flange_site").id
    bid = mj_model.body("flange").id
    fid = pin_model.getFrameId("tool0")
    for q in random_q(rng, 300):
        data.qpos[:] = q
        mujoco.mj_kinematics(mj_model, data)
        pin.framesForwardKinematics(pin_model, pdata, q)
        m = pdata.oMf[fid]
        assert np.linalg.norm(data.site_xpos[sid] - m.translation) < 1e-9
        assert _rot_err(data.site_xmat[sid].reshape(3, 3), m.rotation) < 1e-9
        assert np.linalg.norm(data.xpos[bid] - m.translation) < 1e-9


def test_mujoco_link_bodies_match_pinocchio_joint_frames(pin_model: pin.Model,
                                                           mj_model: mujoco.MjModel) -> None:
    rng = np.random.default_rng(3)
    data = mujoco.MjData(mj_model)
    pdata = pin_model.createData()
    for q in random_q(rng, 50):
        data.qpos[:] = q
        mujoco.mj_kinematics(mj_model, data)
        pin.forwardKinematics(pin_model, pdata, q)
        for i, link in enumerate(dh.LINK_NAMES):
            b = mj_model.body(link).id
            np.testing.assert_allclose(data.xpos[b], pdata.oMi[i + 1].translation, atol=1e-9)
            np.testing.assert_allclose(data.xmat[b].reshape(3, 3), pdata.oMi[i + 1].rotation,
                                       atol=1e-9)


def test_mujoco_base_pose_matches_pinocchio_base_pose() -> None:
    quat = np.array([0.9, 0.1, -0.3, 0.2])
    quat /= np.linalg.norm(quat)
    pos = (0.5, -0.2, 0.9)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, quat)
    mj = mujoco.MjModel.from_xml_string(standalone_mjcf(
        arm_mjcf("r_", base_pos=pos, base_quat=tuple(quat))))
    pm = build_pinocchio_model(pose_world_base=Pose(rot.reshape(3, 3), np.array(pos)),
                               prefix="r_")
    data, pdata = mujoco.MjData(mj), pm.createData()
    q = np.array([1.0, -0.7, 2.1, 0.3, -1.2, 0.5])
    data.qpos[:] = q
    mujoco.mj_kinematics(mj, data)
    pin.framesForwardKinematics(pm, pdata, q)
    m = pdata.oMf[pm.getFrameId("r_tool0")]
    sid = mj.site("r_flange_site").id
    assert np.linalg.norm(data.site_xpos[sid] - m.translation) < 1e-9
    assert _rot_err(data.site_xmat[sid].reshape(3, 3), m.rotation) < 1e-9


def test_mujoco_joint_limits_match_the_table(mj_model: mujoco.MjModel) -> None:
    for i, name in enumerate(dh.JOINT_NAMES):
        j = mj_model.joint(name)
        assert bool(mj_model.jnt_limited[j.id])
        np.testing.assert_array_equal(mj_model.jnt_range[j.id], [dh.Q_LOWER[i], dh.Q_UPPER[i]])
        np.testing.assert_array_equal(mj_model.jnt_actfrcrange[j.id],
                                      [-dh.EFFORT_MAX[i], dh.EFFORT_MAX[i]])
        assert mj_model.dof_armature[j.dofadr[0]] == dh.ARMATURE[i]
        assert mj_model.dof_damping[j.dofadr[0]] == dh.DAMPING[i]
        a = mj_model.actuator(name.removesuffix("_joint"))
        np.testing.assert_array_equal(mj_model.actuator_forcerange[a.id],
                                      [-dh.EFFORT_MAX[i], dh.EFFORT_MAX[i]])


def test_mujoco_and_pinocchio_dynamics_agree(pin_model: pin.Model,
                                            mj_model: mujoco.MjModel) -> None:
    """Same masses, centres of mass, inertias and armature: same M(q) and gravity torque."""
    rng = np.random.default_rng(4)
    data = mujoco.MjData(mj_model)
    pdata = pin_model.createData()
    mass_matrix = np.zeros((6, 6))
    for q in random_q(rng, 20):
        data.qpos[:] = q
        data.qvel[:] = 0.0
        mujoco.mj_forward(mj_model, data)
        mujoco.mj_fullM(mj_model, data, mass_matrix)
        mp = pin.crba(pin_model, pdata, q)
        mp = np.triu(mp) + np.triu(mp, 1).T
        np.testing.assert_allclose(mass_matrix, mp, atol=1e-10)
        np.testing.assert_allclose(data.qfrc_bias,
                                   pin.computeGeneralizedGravity(pin_model, pdata, q),
                                   atol=1e-10)
