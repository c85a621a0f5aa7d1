"""The task vocabulary: one definition of port states, environment classes and the panel."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bt_cable.robots.hardware.config import TaskSetup, port_opening, port_pose_world
from bt_cable.sim.scene.switch import SwitchLayout, switch_spec
from bt_cable.task import (
    ENV_CLASSES,
    N_PORTS,
    PORT_HEIGHT,
    PORT_STATES,
    PORT_WIDTH,
    EnvClass,
    TaskError,
)
from bt_cable.task import port_pose_world as panel_port_pose_world


def test_environment_classes_have_one_name_and_one_flag_each() -> None:
    assert ENV_CLASSES == ("structured", "semi-chaotic", "chaotic")
    assert [EnvClass.parse(e.value).flag for e in EnvClass] == list(ENV_CLASSES)
    with pytest.raises(TaskError, match=r"env_class must be one of \['structured', "
                                        r"'semi_chaotic', 'chaotic'\], got 'messy'"):
        EnvClass.parse("messy")
    assert PORT_STATES == ("empty", "occupied")


def test_hardware_port_pose_is_the_sim_site_frame() -> None:
    """The hardware derives the target from the same panel the sim compiles."""
    center = (0.71, -0.02, 0.33)
    layout = SwitchLayout.at(center)
    model = switch_spec(layout, []).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    for number in (1, 16, N_PORTS):
        task = TaskSetup(switch_face_center=center, target_port=number, port_state="empty",
                         port_pose=None)
        hw = port_pose_world(task)
        site = model.site(f"port{number:02d}_site").id
        np.testing.assert_allclose(hw.translation, data.site_xpos[site], atol=1e-12)
        np.testing.assert_allclose(hw.rotation, data.site_xmat[site].reshape(3, 3), atol=1e-12)
        np.testing.assert_allclose(panel_port_pose_world(center, number).translation,
                                   hw.translation)
    assert port_opening() == (PORT_WIDTH, PORT_HEIGHT)
    with pytest.raises(TaskError, match=r"port number must be an integer in 1\.\.32"):
        panel_port_pose_world(center, 33)
