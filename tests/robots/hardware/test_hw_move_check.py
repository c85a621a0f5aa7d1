"""The hardware cell's free-move check on the geometry of examples/cell.yaml."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from bt_cable.leaves.chopstick import pre_insert_pose
from bt_cable.robots.hardware.config import CellConfig, load_cell_config, port_pose_world
from bt_cable.robots.hardware.move_check import HardwareMoveChecker, configured_cell_geometry
from bt_cable.sim.scene.cell import GRIPPER_PARK_QPOS, PARK_QPOS

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "cell.yaml"


class StandingArm:
    """An arm that only reports where its joints are."""

    def __init__(self, name: str, q: tuple[float, ...]) -> None:
        self.name = name
        self._q = np.array(q)

    def joint_positions(self) -> np.ndarray:
        return self._q.copy()


@pytest.fixture(scope="module")
def config() -> CellConfig:
    return load_cell_config(EXAMPLE)


@pytest.fixture(scope="module")
def checker(config: CellConfig) -> HardwareMoveChecker:
    return HardwareMoveChecker(config)


def test_the_configured_geometry_has_every_port_but_the_target_populated(
        config: CellConfig) -> None:
    geometry = configured_cell_geometry(config)
    names = {o.name for o in geometry.obstacles}
    target = config.task.target_port
    assert {f"port{n:02d}_xcvr_module" for n in range(1, 33) if n != target} <= names
    assert f"port{target:02d}_xcvr_module" not in names
    assert {"rack_post_left", "rack_post_right", "switch_body", "shared_base"} <= names
    owners = {o.owner for o in geometry.obstacles if o.owner is not None}
    assert owners == {"chopstick", "gripper"}  # the arm bases, named as in the cell file
    gripper = geometry.arm("gripper")
    assert gripper.pose_flange_tcp.translation[2] == pytest.approx(0.2374)
    assert {"xcvr_module", "camera_housing", "wrist_3_link_c0"} <= {p.name for p in
                                                                  gripper.parts}


def test_a_move_into_the_switch_is_refused_and_one_in_front_of_it_is_not(
        config: CellConfig, checker: HardwareMoveChecker) -> None:
    arms = (StandingArm("chopstick", PARK_QPOS), StandingArm("gripper", GRIPPER_PARK_QPOS))
    port = port_pose_world(config.task)
    inside = pre_insert_pose(port, -0.05, 0.0, 0.03)  # 5 cm into the face, 3 cm below
    line = checker.check(arms, arms[1], inside, joint_space=False)  # type: ignore[arg-type]
    assert line is not None and line.arm == "gripper" and line.part == "xcvr_module"
    assert line.obstacle == "switch_face_bottom" and line.fraction > 0.9, line.reason
    # The joint-space swing there meets the rack post on its way (as in the sim).
    swing = checker.check(arms, arms[1], inside, joint_space=True)  # type: ignore[arg-type]
    assert swing is not None and swing.obstacle == "rack_post_right", swing.reason
    assert checker.check(arms, arms[1], pre_insert_pose(port, 0.3, 0.0, 0.0),  # type: ignore[arg-type]
                         joint_space=True) is None


def test_arms_that_do_not_report_their_joints_are_not_checked(
        config: CellConfig, checker: HardwareMoveChecker) -> None:
    class Blind:
        name = "gripper"

    arms = (StandingArm("chopstick", PARK_QPOS), Blind())
    inside = pre_insert_pose(port_pose_world(config.task), -0.05, 0.0, 0.0)
    assert checker.check(arms, arms[1], inside, joint_space=True) is None  # type: ignore[arg-type]
