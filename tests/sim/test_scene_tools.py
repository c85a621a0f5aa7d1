"""The chopstick opens with parallel prongs; the gripper holds a QSFP; the camera is D405-like."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bt_cable.sim.scene.switch import XCVR_HEIGHT, XCVR_LENGTH
from bt_cable.sim.scene.tools import (
    CAMERA_FOVY_DEG,
    CHOPSTICK_TCP_Z,
    FINGER_OPEN_WIDTH,
    PRONG_LENGTH,
    chopstick_mjcf,
    chopstick_separation,
    gripper_mjcf,
    tool_spec,
)

pytestmark = pytest.mark.sim


def _tool_model() -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Both tools on fixed mounts, the chopstick pointing down (gravity across nothing),
    each attached as the scene attaches it (its own model, a name prefix)."""
    spec = mujoco.MjSpec()
    spec.option.timestep = 0.002
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    spec.option.solver = mujoco.mjtSolver.mjSOL_NEWTON
    for prefix, tool, pos, quat in (("c_", chopstick_mjcf(""), [0, 0, 1], [0, 1, 0, 0]),
                                    ("g_", gripper_mjcf(""), [0.5, 0, 1], [1, 0, 0, 0])):
        mount = spec.worldbody.add_body(name=f"mount_{prefix[0]}", pos=pos, quat=quat)
        spec.attach(tool_spec(tool), prefix=prefix, frame=mount.add_frame())
    model = spec.compile()
    return model, mujoco.MjData(model)


def _run(model: mujoco.MjModel, data: mujoco.MjData, seconds: float) -> None:
    for _ in range(int(seconds / model.opt.timestep)):
        mujoco.mj_step(model, data)


def _prong_sites(data: mujoco.MjData) -> dict[str, np.ndarray]:
    return {k: data.site(f"c_chopstick_prong_{k}").xpos.copy()
            for k in ("a_root", "a_tip", "b_root", "b_tip")}


@pytest.mark.parametrize("angle", [0.3, 0.8, 1.4])
def test_chopstick_servo_opens_prongs_with_equal_separation_along_them(angle: float) -> None:
    model, data = _tool_model()
    data.ctrl[model.actuator("c_chopstick_servo").id] = angle
    _run(model, data, 1.0)
    hinge = float(data.joint("c_chopstick_hinge").qpos[0])
    assert hinge == pytest.approx(angle, abs=0.01)
    s = _prong_sites(data)
    root, tip = np.linalg.norm(s["a_root"] - s["b_root"]), np.linalg.norm(s["a_tip"] - s["b_tip"])
    assert root == pytest.approx(tip, abs=1e-4)
    assert root == pytest.approx(chopstick_separation(hinge), abs=2e-4)
    assert root > chopstick_separation(0.0) + 0.01
    # Each prong stays parallel to the tool axis (flange z is world -z here).
    for k in ("a", "b"):
        axis = (s[f"{k}_tip"] - s[f"{k}_root"]) / PRONG_LENGTH
        np.testing.assert_allclose(axis, [0.0, 0.0, -1.0], atol=2e-3)
    # Opening is symmetric about the tool axis, in the tool's x direction.
    mid = 0.5 * (s["a_tip"] + s["b_tip"])
    np.testing.assert_allclose(mid[:2], [0.0, 0.0], atol=2e-4)


def test_chopstick_tcp_is_at_the_closed_prong_tips() -> None:
    model, data = _tool_model()
    _run(model, data, 0.2)
    s = _prong_sites(data)
    tcp = data.site("c_chopstick_tcp").xpos
    np.testing.assert_allclose(tcp, 0.5 * (s["a_tip"] + s["b_tip"]), atol=5e-4)
    assert tcp[2] == pytest.approx(1.0 - CHOPSTICK_TCP_Z)


def test_gripper_closes_on_the_transceiver_and_opens_to_its_stroke() -> None:
    model, data = _tool_model()
    act = model.actuator("g_gripper").id
    width = model.tendon("g_gripper_width").id
    data.ctrl[act] = 0.0
    _run(model, data, 0.5)
    assert data.ten_length[width] == pytest.approx(XCVR_HEIGHT, abs=1.5e-3)  # stopped by it
    data.ctrl[act] = 0.085
    _run(model, data, 0.5)
    assert data.ten_length[width] == pytest.approx(FINGER_OPEN_WIDTH, abs=1e-3)
    # The TCP is the leading end of the module, on the tool axis.
    module = data.geom("g_xcvr_module")
    front = module.xpos + module.xmat.reshape(3, 3)[:, 2] * 0.5 * XCVR_LENGTH
    np.testing.assert_allclose(data.site("g_gripper_tcp").xpos, front, atol=1e-9)


def test_wrist_camera_looks_along_the_tool_axis_with_d405_fov() -> None:
    model, data = _tool_model()
    mujoco.mj_forward(model, data)
    cam = model.camera("g_wrist_camera").id
    assert model.cam_fovy[cam] == pytest.approx(CAMERA_FOVY_DEG)
    view_dir = -data.cam_xmat[cam].reshape(3, 3)[:, 2]
    tool_z = data.site("g_gripper_tcp").xmat.reshape(3, 3)[:, 2]
    np.testing.assert_allclose(view_dir, tool_z, atol=1e-9)
    # 424 x 240 (a D405 mode) gives about 87-89 deg horizontally.
    hfov = 2 * np.degrees(np.arctan(424 / 240 * np.tan(np.radians(CAMERA_FOVY_DEG / 2))))
    assert 85.0 < hfov < 90.0
