"""The UR5e MJCF fragments: names, pasting, sensors, servos, and tracking in MuJoCo."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from robot_fixtures import Q_HOME

from bt_cable.errors import ConfigurationError
from bt_cable.robots.ik import DiffIK
from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e import dh
from bt_cable.robots.ur5e.mjcf import KP, KV, arm_mjcf, servo_ctrl, standalone_mjcf
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model


def test_names_follow_the_prefix() -> None:
    arm = arm_mjcf("left_")
    assert arm.joint_names == tuple("left_" + j for j in dh.JOINT_NAMES)
    assert arm.joint_names[0] == "left_shoulder_pan_joint"
    model = mujoco.MjModel.from_xml_string(standalone_mjcf(arm))
    for name in (arm.base_body, arm.flange_body, "left_wrist_3_link"):
        model.body(name)
    model.site(arm.flange_site)
    for name in arm.actuator_names:
        model.actuator(name)
    assert model.sensor(arm.force_sensor).type == mujoco.mjtSensor.mjSENS_FORCE
    assert model.sensor(arm.torque_sensor).type == mujoco.mjtSensor.mjSENS_TORQUE
    assert arm.force_sensor == "left_ft_force" and arm.torque_sensor == "left_ft_torque"
    assert model.body(arm.base_body).parentid[0] == 0  # rooted in the worldbody


def test_two_arms_and_a_tool_compile_into_one_model() -> None:
    tool = '<body name="stick" pos="0 0 0.05"><geom type="box" size="0.01 0.01 0.05" ' \
           'mass="0.2"/></body>'
    left = arm_mjcf("l_", base_pos=(0.0, 0.4, 0.0), tool_xml=tool)
    right = arm_mjcf("r_", base_pos=(0.0, -0.4, 0.0), base_quat=(0.0, 0.0, 0.0, 1.0))
    model = mujoco.MjModel.from_xml_string(standalone_mjcf([left, right]))
    assert model.nu == 12 and model.nq == 12
    assert model.body("stick").parentid[0] == model.body("l_flange").id
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    np.testing.assert_allclose(data.xpos[model.body("r_base").id], [0.0, -0.4, 0.0])


def test_arm_bodies_are_gravity_compensated_through_the_actuators(
        mj_model: mujoco.MjModel) -> None:
    for link in dh.LINK_NAMES:
        assert mj_model.body_gravcomp[mj_model.body(link).id] == 1.0
    assert all(mj_model.jnt_actgravcomp[mj_model.joint(j).id] for j in dh.JOINT_NAMES)


def test_arm_holds_its_pose_under_gravity(mj_model: mujoco.MjModel) -> None:
    data = mujoco.MjData(mj_model)
    data.qpos[:] = Q_HOME
    for _ in range(500):  # 1 s
        data.ctrl[:] = servo_ctrl(Q_HOME)
        mujoco.mj_step(mj_model, data)
    assert np.abs(data.qpos - Q_HOME).max() < 1e-6
    assert data.ncon == 0  # no self-contact at home


def test_servo_force_law_matches_the_documentation(mj_model: mujoco.MjModel) -> None:
    data = mujoco.MjData(mj_model)
    data.qpos[:] = Q_HOME
    data.qvel[:] = [0.01, -0.02, 0.03, 0.0, 0.05, -0.01]
    q_ref = Q_HOME + 1e-3
    qd_ref = np.array([0.02, 0.0, -0.01, 0.03, 0.0, 0.01])
    data.ctrl[:] = servo_ctrl(q_ref, qd_ref)
    mujoco.mj_forward(mj_model, data)
    expect = KP * (q_ref - data.qpos) + KV * (qd_ref - data.qvel)
    np.testing.assert_allclose(data.actuator_force, expect, rtol=1e-12, atol=1e-9)


def test_bad_arguments_raise_configuration_errors() -> None:
    with pytest.raises(ConfigurationError, match="prefix"):
        arm_mjcf('a"b')
    with pytest.raises(ConfigurationError, match="base_pos must be 3"):
        arm_mjcf("a", base_pos=(0.0, 1.0))  # type: ignore[arg-type]
    with pytest.raises(ConfigurationError, match="base_quat must be non-zero"):
        arm_mjcf("a", base_quat=(0.0, 0.0, 0.0, 0.0))
    with pytest.raises(ConfigurationError, match=r"q_ref must have shape \(6,\)"):
        servo_ctrl(np.zeros(5))


@pytest.mark.sim
def test_servo_arm_tracks_a_cartesian_line(mj_model: mujoco.MjModel) -> None:
    """10 cm straight line at 5 cm/s, IK closed on the measured q each 2 ms step."""
    data = mujoco.MjData(mj_model)
    data.qpos[:] = Q_HOME
    mujoco.mj_forward(mj_model, data)
    dt = mj_model.opt.timestep
    ik = DiffIK(build_pinocchio_model(), frame="tool0", dt=dt)
    start = ik.fk(Q_HOME)
    direction = np.array([1.0, 1.0, -0.5]) / 1.5
    speed, length = 0.05, 0.10
    n = round(length / speed / dt)
    velocity_tool = start.rotation.T @ (direction * speed)
    site = mj_model.site("flange_site").id
    worst = 0.0
    for k in range(1, n + 1):
        target = Pose(start.rotation, start.translation + direction * speed * k * dt)
        q = data.qpos.copy()
        dq = ik.step(q, target, np.r_[velocity_tool, 0.0, 0.0, 0.0])
        data.ctrl[:] = servo_ctrl(q + dq, dq / dt)
        mujoco.mj_step(mj_model, data)
        mujoco.mj_kinematics(mj_model, data)
        worst = max(worst, float(np.linalg.norm(data.site_xpos[site] - target.translation)))
    end_error = float(np.linalg.norm(data.site_xpos[site] - (start.translation
                                                            + direction * length)))
    assert end_error < 2e-3
    assert worst < 2e-3


def test_wrist_force_sensor_sign_convention() -> None:
    """The documented convention: reading = -(tool weight + external force), site frame."""
    tool = ('<body name="probe" pos="0 0 0.05"><geom type="sphere" size="0.02" mass="1" '
            'contype="0" conaffinity="0"/></body>')
    model = mujoco.MjModel.from_xml_string(standalone_mjcf(arm_mjcf("", tool_xml=tool)))
    data = mujoco.MjData(model)
    site, probe = model.site("flange_site").id, model.body("probe").id
    readings = []
    for push in (0.0, 10.0):
        data.qpos[:] = Q_HOME
        data.qvel[:] = 0.0
        mujoco.mj_forward(model, data)
        axis_z = data.site_xmat[site].reshape(3, 3)[:, 2]
        data.xfrc_applied[probe, :3] = push * axis_z
        for _ in range(300):
            data.ctrl[:] = servo_ctrl(Q_HOME)
            mujoco.mj_step(model, data)
        rot = data.site_xmat[site].reshape(3, 3)
        weight_site = rot.T @ (model.opt.gravity * 1.0)
        readings.append(data.sensor("ft_force").data.copy())
        push_site = rot.T @ data.xfrc_applied[probe, :3]  # the arm yields a little
        np.testing.assert_allclose(readings[-1], -weight_site - push_site, atol=0.02)
    assert readings[1][2] - readings[0][2] == pytest.approx(-10.0, abs=0.05)
