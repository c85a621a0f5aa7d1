"""The sim cell's collision geometry as data, read from its compiled MuJoCo model.

Obstacles are every geom outside the arms that collides with an arm's geoms (switch,
cages, transceivers, rack posts, the shared base, the floor as a thick box), plus each
arm's base, owned by that arm. Each arm's parts are the geoms of its link bodies (in the
link frame, which is Pinocchio's body frame) and of its tool (everything under the
flange, placed in the flange frame as the tool's joints stand now). Cables (flexes) are
left out. `SimMoveChecker` is the sim cell's free-move check on that geometry.
"""

from __future__ import annotations

from typing import Any, Protocol

import mujoco
import numpy as np

from bt_cable.robots.collision import (
    DEFAULT_MARGIN,
    ArmGeometry,
    ArmPart,
    CellGeometry,
    CollisionChecker,
    Obstacle,
    PredictedCollision,
    Shape,
)
from bt_cable.robots.interface import Arm
from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e import dh
from bt_cable.sim.scene.cell import ArmNames, SceneConfig, compile_scene, generate_scene
from bt_cable.sim.scene.switch import N_PORTS


class _SimCell(Protocol):
    """What the checker reads of `bt_cable.sim.backend.SimCell` (typed here without
    importing the backend, which imports this module)."""

    @property
    def spec(self) -> Any: ...
    @property
    def model(self) -> mujoco.MjModel: ...
    @property
    def data(self) -> mujoco.MjData: ...
    @property
    def settings(self) -> Any: ...
    @property
    def chopstick_arm(self) -> Any: ...
    @property
    def gripper_arm(self) -> Any: ...

#: Thickness of the box that stands in for a plane (the floor) [m].
PLANE_THICKNESS = 0.1

_G = mujoco.mjtGeom


def _geom_shape(model: mujoco.MjModel, g: int) -> tuple[Shape, Pose] | None:
    """The shape of geom `g` and its pose offset in the geom frame, or None (mesh...)."""
    t, size = int(model.geom_type[g]), model.geom_size[g]
    if t == _G.mjGEOM_BOX:
        return Shape("box", (float(size[0]), float(size[1]), float(size[2]))), Pose.identity()
    if t == _G.mjGEOM_SPHERE:
        return Shape("sphere", (float(size[0]),)), Pose.identity()
    if t == _G.mjGEOM_CAPSULE:
        return Shape("capsule", (float(size[0]), float(size[1]))), Pose.identity()
    if t == _G.mjGEOM_CYLINDER:
        return Shape("cylinder", (float(size[0]), float(size[1]))), Pose.identity()
    if t == _G.mjGEOM_PLANE:
        half = PLANE_THICKNESS / 2
        big = 10.0 if size[0] == 0 else float(size[0])
        big_y = 10.0 if size[1] == 0 else float(size[1])
        return Shape("box", (big, big_y, half)), Pose.from_translation([0.0, 0.0, -half])
    return None


def _geom_pose_world(data: mujoco.MjData, g: int) -> Pose:
    return Pose(data.geom_xmat[g].reshape(3, 3), data.geom_xpos[g])


def _body_pose_world(data: mujoco.MjData, b: int) -> Pose:
    return Pose(data.xmat[b].reshape(3, 3), data.xpos[b])


def _collides_with_arms(model: mujoco.MjModel, g: int) -> bool:
    # Arm and tool geoms have contype 1, conaffinity 1 (or 4/5 with cables cleared).
    return bool((int(model.geom_contype[g]) | int(model.geom_conaffinity[g])) & 1)


def _subtree(model: mujoco.MjModel, root: int) -> set[int]:
    out = set()
    for b in range(model.nbody):
        a = b
        while a > 0 and a != root:
            a = int(model.body_parentid[a])
        if a == root:
            out.add(b)
    return out


def arm_parts(model: mujoco.MjModel, data: mujoco.MjData, names: ArmNames
              ) -> tuple[ArmPart, ...]:
    """The collision shapes of one arm's links and tool, as its tool joints stand now."""
    links = {model.body(names.prefix + link).id: link for link in dh.LINK_NAMES}
    flange = int(model.site(names.flange_site).bodyid[0])
    tool_bodies = _subtree(model, flange)
    pose_world_flange = _body_pose_world(data, flange)
    parts = []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if not _collides_with_arms(model, g) or (b not in links and b not in tool_bodies):
            continue
        shaped = _geom_shape(model, g)
        if shaped is None:
            continue
        shape, offset = shaped
        name = model.geom(g).name.removeprefix(names.prefix) or f"geom{g}"
        if b in links:
            pose = Pose(_quat_matrix(model.geom_quat[g]), model.geom_pos[g]) @ offset
            parts.append(ArmPart(name, links[b], shape, pose))
        else:
            pose = pose_world_flange.inverse() @ _geom_pose_world(data, g) @ offset
            parts.append(ArmPart(name, "tool0", shape, pose))
    return tuple(parts)


def _quat_matrix(quat: np.ndarray) -> np.ndarray:
    mat = np.zeros(9)
    mujoco.mju_quat2Mat(mat, np.asarray(quat, dtype=float))
    return mat.reshape(3, 3)


def cell_geometry(model: mujoco.MjModel, data: mujoco.MjData,
                  arms: tuple[ArmNames, ...]) -> CellGeometry:
    """The collision geometry of a compiled sim cell with the given arms."""
    arm_bodies: dict[int, str] = {}
    for names in arms:
        root = model.body(names.base_body).id
        for b in _subtree(model, root):
            arm_bodies[b] = names.prefix.rstrip("_")
    base_bodies = {model.body(n.base_body).id: n.prefix.rstrip("_") for n in arms}
    obstacles = []
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        if not _collides_with_arms(model, g):
            continue
        if b in arm_bodies and b not in base_bodies:
            continue
        shaped = _geom_shape(model, g)
        if shaped is None:
            continue
        shape, offset = shaped
        name = model.geom(g).name or f"geom{g}"
        obstacles.append(Obstacle(name, shape, _geom_pose_world(data, g) @ offset,
                                  owner=base_bodies.get(b)))
    geometries = []
    for names in arms:
        flange = model.site(names.flange_site).id
        tcp = model.site(names.tcp_site).id
        pose_world_flange = Pose(data.site_xmat[flange].reshape(3, 3), data.site_xpos[flange])
        pose_world_tcp = Pose(data.site_xmat[tcp].reshape(3, 3), data.site_xpos[tcp])
        geometries.append(ArmGeometry(names.prefix.rstrip("_"), names.base_pose_world,
                                      pose_world_flange.inverse() @ pose_world_tcp,
                                      arm_parts(model, data, names)))
    return CellGeometry(tuple(obstacles), tuple(geometries))


class SimMoveChecker:
    """The sim cell's check of free-space moves (`Cell.check_free_move`).

    The obstacles are read once; the tools' shapes again at every check (the prongs and
    fingers move). The joints are the measured ones.
    """

    def __init__(self, cell: _SimCell, margin: float = DEFAULT_MARGIN) -> None:
        self._cell = cell
        spec = cell.spec
        assert spec.chopstick is not None and spec.gripper is not None  # SimCell checks
        self._names = {spec.chopstick.prefix.rstrip("_"): spec.chopstick,
                       spec.gripper.prefix.rstrip("_"): spec.gripper}
        mujoco.mj_kinematics(cell.model, cell.data)
        self.checker = CollisionChecker(
            cell_geometry(cell.model, cell.data, tuple(self._names.values())), margin=margin,
            solver=cell.settings.ik_solver)

    def check(self, arm: Arm, target_world: Pose, *, joint_space: bool
              ) -> PredictedCollision | None:
        """The first collision of a move of `arm` to `target_world`, or None."""
        cell = self._cell
        arms = {a.name: a for a in (cell.chopstick_arm, cell.gripper_arm)}
        if arm.name not in arms:
            return None
        m, d = cell.model, cell.data
        for name, names in self._names.items():
            self.checker.set_parts(name, arm_parts(m, d, names))
        q = {name: a.joint_positions() for name, a in arms.items()}
        others = {name: qa for name, qa in q.items() if name != arm.name}
        if joint_space:
            return self.checker.check_joint_move(arm.name, q[arm.name], target_world, others)
        return self.checker.check_line_move(arm.name, q[arm.name], target_world, others)


def configured_cell_geometry(*, target_port: int,
                             switch_face_center: tuple[float, float, float],
                             chopstick_base: tuple[float, float, float],
                             gripper_base: tuple[float, float, float]) -> CellGeometry:
    """The shapes the sim draws for a cell laid out as given, every port but the target
    holding a module (the worst case), the target empty; the arms under the sim's names
    (their `ArmNames.prefix` without the underscore).

    Shapes only: the scene is compiled as generated (no settling) with the tools' joints
    at zero (prongs closed). The hardware backend reaches this through
    `bt_cable.backends.collision_geometry`.
    """
    scene = SceneConfig(preset="small", n_cables=N_PORTS - 1, edge_length=0.1,
                        port_edge_length=0.1, port_state="empty", target_port=target_port,
                        switch_face_center=switch_face_center,
                        chopstick_base=chopstick_base, gripper_base=gripper_base)
    spec = generate_scene(scene, np.random.default_rng(0))
    model = compile_scene(spec)
    data = mujoco.MjData(model)
    mujoco.mj_kinematics(model, data)
    assert spec.chopstick is not None and spec.gripper is not None  # with_arms
    geometry = cell_geometry(model, data, (spec.chopstick, spec.gripper))
    target = spec.layout.port(target_port)
    return CellGeometry(tuple(o for o in geometry.obstacles
                              if not o.name.startswith(f"{target.name}_xcvr")), geometry.arms)
