"""Shared fixtures for the UR5e kinematics and IK tests."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest

from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e import dh
from bt_cable.robots.ur5e.mjcf import arm_mjcf, standalone_mjcf
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

TCP_OFFSET = Pose.from_translation([0.0, 0.0, 0.15]).rotated_local([1.0, 0.0, 0.0], 0.2)
Q_HOME = np.array([0.3, -1.9, 1.9, -1.6, -1.57, 0.2])


@pytest.fixture(scope="session")
def pin_model() -> pin.Model:
    return build_pinocchio_model(pose_tool0_tcp=TCP_OFFSET)


@pytest.fixture(scope="session")
def mj_model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(standalone_mjcf(arm_mjcf("")))


def random_q(rng: np.random.Generator, n: int, scale: float = 1.0) -> np.ndarray:
    """n configurations uniformly inside the joint limits (times `scale`)."""
    return rng.uniform(dh.Q_LOWER * scale, dh.Q_UPPER * scale, size=(n, dh.NJ))
