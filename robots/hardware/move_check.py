"""The real cell's check of free-space moves, on the geometry of its configuration file.

The cell's shapes are those the sim draws for the same configuration (switch chassis
and cages at `task.switch_face_center`, rack posts, the shared base, the arm bases at
their configured positions, the UR5e link capsules and the tools); which ports hold a
transceiver is not in the configuration, so every port other than the target is
assumed populated (the worst case: each module, connector, boot and pull tab is an
obstacle). The arms' kinematics are the configuration's (T_world_base, T_flange_tcp),
as the arms' own IK uses them, and their joints the measured ones. Building it compiles
one small MuJoCo model (about a second), once per cell.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import numpy as np

from bt_cable.backends import collision_geometry
from bt_cable.robots.collision import (
    DEFAULT_MARGIN,
    ArmGeometry,
    CellGeometry,
    CollisionChecker,
    PredictedCollision,
)
from bt_cable.robots.hardware.config import CellConfig
from bt_cable.robots.interface import Arm
from bt_cable.robots.pose import Pose


def configured_cell_geometry(config: CellConfig) -> CellGeometry:
    """The collision geometry of the configured cell (see the module docstring)."""
    chop, grip = config.arms()
    task = config.task
    sim = collision_geometry("sim", target_port=task.target_port,
                             switch_face_center=_triple(task.switch_face_center),
                             chopstick_base=_xyz(chop.arm.base_pose_world),
                             gripper_base=_xyz(grip.arm.base_pose_world))
    names = {a.name: arm for a, arm in zip(sim.arms, (chop, grip), strict=True)}
    arms = tuple(ArmGeometry(names[a.name].arm.name, names[a.name].arm.base_pose_world,
                             names[a.name].arm.tcp_offset, a.parts) for a in sim.arms)
    obstacles = tuple(
        dataclasses.replace(o, owner=names[o.owner].arm.name) if o.owner in names else o
        for o in sim.obstacles)
    return CellGeometry(obstacles, arms)


def _triple(v: Sequence[float] | np.ndarray) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def _xyz(pose: Pose) -> tuple[float, float, float]:
    return _triple(pose.translation)


class HardwareMoveChecker:
    """`Cell.check_free_move` for the hardware cell.

    Args:
        config: The cell configuration.
        margin: Least distance at a joint-space move's fastest [m].
    """

    def __init__(self, config: CellConfig, margin: float = DEFAULT_MARGIN) -> None:
        solver = config.arms()[0].arm.ik_solver
        self.checker = CollisionChecker(configured_cell_geometry(config), margin=margin,
                                        solver=solver)

    def check(self, arms: tuple[Arm, ...], arm: Arm, target_world: Pose, *,
              joint_space: bool) -> PredictedCollision | None:
        """The first collision of a move of `arm` among `arms`, or None.

        Arms that do not report their joints (`joint_positions()`) cannot be checked:
        None.
        """
        q: dict[str, np.ndarray] = {}
        for a in arms:
            read = getattr(a, "joint_positions", None)
            if read is None or a.name not in self.checker.arm_names:
                return None
            q[a.name] = np.asarray(read(), dtype=float)
        if arm.name not in q:
            return None
        others = {name: qa for name, qa in q.items() if name != arm.name}
        if joint_space:
            return self.checker.check_joint_move(arm.name, q[arm.name], target_world, others)
        return self.checker.check_line_move(arm.name, q[arm.name], target_world, others)
