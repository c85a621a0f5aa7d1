"""Swept-path collision checks of free-space arm moves against the cell's static geometry.

The cell is data (`CellGeometry`): fixed obstacles in the world frame (switch, rack posts,
table, the arm bases) and, per arm, the collision shapes riding on its links and tool,
each in the frame of the Pinocchio body it moves with. `CollisionChecker` samples a
move's path with the arm's Pinocchio model (the joint-space goal from the same
differential-IK solve the arms use, a straight line tracked by it), places every shape
with forward kinematics and measures signed distances with coal (Pinocchio's collision
library): against the obstacles and against the other arm held at its current
configuration. Cables are not obstacles (they are meant to be touched), and an arm is
not checked against itself.

A move is refused when a shape of the moving arm comes closer than the margin to
anything after its start. The margin covers the arm's tracking lag, which grows with
its speed: a joint-space move (a cubic time law) must keep `margin` [m] at its fastest,
midway, and `settled_margin` at its ends, in between in proportion to its speed (in the
sim the servos lag up to 0.004 rad, about 4 mm at the tool, midway through a 5 s swing,
and nothing once arrived). A straight-line move is slow and tracked in closed loop at
every physics step (lag about speed x timestep / IK gain, 0.6 mm at 3 cm/s): it keeps
`settled_margin`, small enough for a module staged 2.5 mm off a bottom-row port's axis
(2 mm from the row above's modules). A pair already closer than that at the start (a
tool leaving the cables, a gripper near the port) may not come closer than it started;
one already touching may not go deeper than `CONTACT_TOLERANCE`. The path is sampled so that no
point of the arm moves more than `step` [m] between samples (measured on a coarse
sampling, then refined).
"""

from __future__ import annotations

import itertools
import logging
import math
from dataclasses import dataclass, field

import coal
import numpy as np
import numpy.typing as npt
import pinocchio as pin

from bt_cable.errors import ConfigurationError
from bt_cable.robots.ik.diff_ik import DiffIK
from bt_cable.robots.pose import Pose, rotation_about, rotation_log
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

log = logging.getLogger(__name__)

Array = npt.NDArray[np.float64]

#: Least distance [m] a joint-space move keeps from the cell at its fastest.
DEFAULT_MARGIN = 0.01
#: Least distance [m] a move keeps at rest (its ends; all of a straight-line move).
DEFAULT_SETTLED_MARGIN = 0.001
#: Largest displacement [m] of any point of the arm between two path samples.
DEFAULT_STEP = 0.02
#: Coarse samples of a joint path are `COARSE_FACTOR * step` of the travel bound apart.
COARSE_FACTOR = 8.0
#: A pair touching at the start may go this much deeper [m] (tracking noise).
CONTACT_TOLERANCE = 0.001

SHAPE_KINDS = ("box", "sphere", "capsule", "cylinder")
"""Shape kinds; sizes: box (half x, half y, half z), sphere (radius,), capsule and
cylinder (radius, half length along the shape's z) [m]."""

_SIZE_COUNT = {"box": 3, "sphere": 1, "capsule": 2, "cylinder": 2}


@dataclass(frozen=True)
class Shape:
    """A convex collision shape centred on its frame's origin.

    Attributes:
        kind: One of `SHAPE_KINDS`.
        size: Half extents or radius and half length, see `SHAPE_KINDS` [m].
    """

    kind: str
    size: tuple[float, ...]

    def __post_init__(self) -> None:
        if self.kind not in _SIZE_COUNT:
            raise ConfigurationError(f"Shape: kind must be one of {list(SHAPE_KINDS)}, "
                                     f"got {self.kind!r}")
        n = _SIZE_COUNT[self.kind]
        if len(self.size) != n or not all(math.isfinite(s) and s >= 0.0 for s in self.size):
            raise ConfigurationError(f"Shape: a {self.kind} takes {n} sizes >= 0 [m], "
                                     f"got {self.size!r}")

    def bounding_radius(self) -> float:
        """Radius [m] of a sphere about the origin that holds the shape."""
        s = self.size
        if self.kind == "box":
            return math.sqrt(s[0] ** 2 + s[1] ** 2 + s[2] ** 2)
        if self.kind == "sphere":
            return s[0]
        if self.kind == "capsule":
            return s[0] + s[1]
        return math.hypot(s[0], s[1])

    def half_extents_world(self, rotation: Array) -> Array:
        """Half extents [m] of the world-axis box around the shape turned by `rotation`."""
        s = self.size
        if self.kind == "box":
            return np.abs(rotation) @ np.array(s)
        if self.kind == "sphere":
            return np.full(3, s[0])
        axis = np.abs(rotation[:, 2]) * s[1]
        ends = axis + s[0]
        if self.kind == "cylinder":
            ends = axis + s[0] * np.sqrt(np.clip(1.0 - rotation[:, 2] ** 2, 0.0, 1.0))
        return np.asarray(ends, dtype=float)

    def geometry(self) -> coal.ShapeBase:
        """The coal shape."""
        s = self.size
        if self.kind == "box":
            return coal.Box(2.0 * s[0], 2.0 * s[1], 2.0 * s[2])
        if self.kind == "sphere":
            return coal.Sphere(s[0])
        if self.kind == "capsule":
            return coal.Capsule(s[0], 2.0 * s[1])
        return coal.Cylinder(s[0], 2.0 * s[1])


@dataclass(frozen=True)
class Obstacle:
    """A fixed shape of the cell.

    Attributes:
        name: What it is ("rack_post_left", "switch_body", ...).
        shape: Its shape.
        pose_world: T_world_shape.
        owner: Name of the arm it belongs to (its base), which ignores it; None for the
            cell's own.
    """

    name: str
    shape: Shape
    pose_world: Pose
    owner: str | None = None


@dataclass(frozen=True)
class ArmPart:
    """A shape moving with one body of an arm.

    Attributes:
        name: Its name ("wrist_3_link_c0", "xcvr_module", ...).
        frame: The Pinocchio frame it rides on: a link (`upper_arm_link`, ...) or `tool0`
            (the flange, for the tool's shapes).
        shape: Its shape.
        pose_frame: T_frame_shape.
    """

    name: str
    frame: str
    shape: Shape
    pose_frame: Pose


@dataclass(frozen=True)
class ArmGeometry:
    """One arm's kinematics and collision shapes.

    Attributes:
        name: The arm's name (as `Arm.name`).
        pose_world_base: T_world_base (the controller's base frame).
        pose_flange_tcp: T_flange_tcp of the tool.
        parts: Its links' and tool's shapes.
    """

    name: str
    pose_world_base: Pose
    pose_flange_tcp: Pose
    parts: tuple[ArmPart, ...]


@dataclass(frozen=True)
class CellGeometry:
    """Everything a move is checked against.

    Attributes:
        obstacles: The fixed shapes.
        arms: Both arms.
    """

    obstacles: tuple[Obstacle, ...]
    arms: tuple[ArmGeometry, ...]

    def arm(self, name: str) -> ArmGeometry:
        """The arm called `name`."""
        for arm in self.arms:
            if arm.name == name:
                return arm
        raise ConfigurationError(f"CellGeometry: no arm {name!r}; arms: "
                                 f"{[a.name for a in self.arms]}")


@dataclass(frozen=True)
class PredictedCollision:
    """Why a move was refused: the first sample of its path that comes too close.

    Attributes:
        arm: The moving arm.
        move: "joint-space" or "straight-line".
        part: The moving arm's shape.
        obstacle: What it would meet (an obstacle, or "<arm> <part>" of the other arm).
        fraction: Where along the path, 0 (start) to 1 (goal).
        distance: Signed distance there [m] (negative: penetration).
        threshold: The least distance allowed for that pair [m].
        point_world: The moving shape's nearest point there [m].
    """

    arm: str
    move: str
    part: str
    obstacle: str
    fraction: float
    distance: float
    threshold: float
    point_world: tuple[float, float, float]

    @property
    def reason(self) -> str:
        what = "would hit" if self.distance <= 0.0 else "would pass"
        return (f"{self.arm} arm: {self.move} move refused before it started: {self.part} "
                f"{what} {self.obstacle} at {self.fraction * 100.0:.0f} % of the path "
                f"(distance {self.distance * 1000.0:.1f} mm, at least "
                f"{self.threshold * 1000.0:.1f} mm needed)")

    def evidence(self) -> dict[str, float]:
        """The numbers, for a leaf's evidence."""
        x, y, z = self.point_world
        return {"collision_fraction": self.fraction, "collision_distance": self.distance,
                "collision_threshold": self.threshold, "collision_x": x, "collision_y": y,
                "collision_z": z}


@dataclass
class _Arm:
    geometry: ArmGeometry
    model: pin.Model
    data: pin.Data
    ik: DiffIK
    frame_ids: list[int]
    shapes: list[coal.ShapeBase]
    radii: Array
    part_rot: Array  # (P, 3, 3) T_frame_part rotations
    part_pos: Array  # (P, 3)
    reach: Array = field(default_factory=lambda: np.zeros(6))
    joint_ids: npt.NDArray[np.int64] = field(
        default_factory=lambda: np.zeros(0, dtype=np.int64))


@dataclass(frozen=True)
class _Target:
    name: str
    shape: coal.ShapeBase
    transform: coal.Transform3s
    lo: Array  # world-axis box around it [m]
    hi: Array


def _transform(pose: Pose) -> coal.Transform3s:
    return coal.Transform3s(np.array(pose.rotation), np.array(pose.translation))


class CollisionChecker:
    """Checks arm moves against a `CellGeometry`.

    Args:
        geometry: The cell.
        margin: Least distance kept from anything at a joint-space move's fastest [m].
        settled_margin: Least distance kept at rest and along straight lines [m].
        step: Largest displacement of any arm point between path samples [m].
        solver: QP solver of the joint-space goal IK (the arms' own).
    """

    def __init__(self, geometry: CellGeometry, *, margin: float = DEFAULT_MARGIN,
                 settled_margin: float = DEFAULT_SETTLED_MARGIN,
                 step: float = DEFAULT_STEP, solver: str = "daqp") -> None:
        if not (margin >= settled_margin >= 0.0 and step > 0.0):
            raise ConfigurationError(
                f"CollisionChecker: need margin >= settled_margin >= 0 and step > 0 [m], got "
                f"{margin!r}, {settled_margin!r}, {step!r}")
        self.margin = float(margin)
        self.settled_margin = float(settled_margin)
        self.step = float(step)
        self._solver = solver
        self._obstacles = list(geometry.obstacles)
        self._obstacle_shapes = [o.shape.geometry() for o in self._obstacles]
        self._obstacle_tf = [_transform(o.pose_world) for o in self._obstacles]
        centres = np.array([o.pose_world.translation for o in self._obstacles]).reshape(-1, 3)
        half = np.array([o.shape.half_extents_world(o.pose_world.rotation)
                         for o in self._obstacles]).reshape(-1, 3)
        self._obstacle_lo, self._obstacle_hi = centres - half, centres + half
        self._fixed_targets: dict[str, list[_Target]] = {}
        self._arms: dict[str, _Arm] = {}
        for arm in geometry.arms:
            model = build_pinocchio_model(pose_world_base=arm.pose_world_base,
                                          pose_tool0_tcp=arm.pose_flange_tcp)
            # The same offline solver (step size, gain) as the arms' joint-space goals.
            ik = DiffIK(model, frame="tcp", solver=solver, dt=0.01, gain=1.0)
            state = _Arm(arm, model, model.createData(), ik, [], [], np.zeros(0),
                         np.zeros((0, 3, 3)), np.zeros((0, 3)))
            self._arms[arm.name] = state
            self.set_parts(arm.name, arm.parts)

    @property
    def arm_names(self) -> tuple[str, ...]:
        return tuple(self._arms)

    def set_parts(self, arm: str, parts: tuple[ArmPart, ...]) -> None:
        """Replace an arm's shapes (a tool whose joints moved)."""
        state = self._state(arm)
        model = state.model
        for p in parts:
            if not model.existFrame(p.frame):
                raise ConfigurationError(f"CollisionChecker: {arm} part {p.name!r} rides on "
                                         f"unknown frame {p.frame!r}")
        state.frame_ids = [model.getFrameId(p.frame) for p in parts]
        state.shapes = [p.shape.geometry() for p in parts]
        state.radii = np.array([p.shape.bounding_radius() for p in parts])
        offsets = [float(np.linalg.norm(p.pose_frame.translation)) + p.shape.bounding_radius()
                   for p in parts]
        # Each part's pose in its joint's frame: the frame's placement, then the part's.
        in_joint = [model.frames[f].placement * pin.SE3(p.pose_frame.rotation,
                                                         p.pose_frame.translation)
                    for f, p in zip(state.frame_ids, parts, strict=True)]
        state.joint_ids = np.array([model.frames[f].parentJoint for f in state.frame_ids],
                                   dtype=np.int64)
        state.part_rot = np.array([m.rotation for m in in_joint]).reshape(-1, 3, 3)
        state.part_pos = np.array([m.translation for m in in_joint]).reshape(-1, 3)
        state.geometry = ArmGeometry(state.geometry.name, state.geometry.pose_world_base,
                                     state.geometry.pose_flange_tcp, tuple(parts))
        # Reach of everything beyond joint i from joint i's origin: the chain's link
        # lengths plus the farthest shape, a bound however the later joints turn.
        links = [float(np.linalg.norm(model.jointPlacements[j].translation))
                 for j in range(1, model.njoints)]
        farthest = max(offsets, default=0.0)
        tool = float(np.linalg.norm(model.frames[model.getFrameId("tool0")].placement
                                    .translation))
        state.reach = np.array([sum(links[i + 1:]) + tool + farthest for i in range(6)])

    def _state(self, arm: str) -> _Arm:
        try:
            return self._arms[arm]
        except KeyError:
            raise ConfigurationError(f"CollisionChecker: no arm {arm!r}; arms: "
                                     f"{list(self._arms)}") from None

    # -- kinematics ---------------------------------------------------------------------
    def tool_pose(self, arm: str, q: Array) -> Pose:
        """T_world_tcp of an arm at `q` [rad]."""
        return self._state(arm).ik.fk(np.asarray(q, dtype=float))

    def joint_goal(self, arm: str, q_start: Array, target_world: Pose) -> Array | None:
        """The joint-space move's goal: the IK solution near `q_start`, or None."""
        return self._state(arm).ik.solve(np.asarray(q_start, dtype=float), target_world)

    def _part_poses(self, state: _Arm, q: Array) -> tuple[Array, Array]:
        """World rotations (P, 3, 3) and positions (P, 3) of an arm's parts at `q`."""
        pin.forwardKinematics(state.model, state.data, q)
        joints = state.data.oMi
        rot_j = np.array([joints[j].rotation for j in range(state.model.njoints)])
        pos_j = np.array([joints[j].translation for j in range(state.model.njoints)])
        rot, pos = rot_j[state.joint_ids], pos_j[state.joint_ids]
        return (np.einsum("pij,pjk->pik", rot, state.part_rot),
                np.einsum("pij,pj->pi", rot, state.part_pos) + pos)

    # -- checks -------------------------------------------------------------------------
    def check_joint_move(self, arm: str, q_start: Array, target_world: Pose,
                         others: dict[str, Array]) -> PredictedCollision | None:
        """Check the joint-space move of `arm` from `q_start` to `target_world`.

        Args:
            arm: The moving arm.
            q_start: Its joints now [rad].
            target_world: The tool pose the move ends at.
            others: Joints of the other arms [rad], held where they are.

        Returns:
            The first collision along the path, or None (also for an unreachable
            target: the arm itself reports that).
        """
        q0 = np.asarray(q_start, dtype=float)
        q1 = self.joint_goal(arm, q0, target_world)
        if q1 is None:
            return None
        return self.check_joint_path(arm, q0, q1, others)

    def check_joint_path(self, arm: str, q_start: Array, q_goal: Array,
                         others: dict[str, Array]) -> PredictedCollision | None:
        """Check the straight joint-space path from `q_start` to `q_goal` [rad]."""
        state = self._state(arm)
        q0, q1 = np.asarray(q_start, dtype=float), np.asarray(q_goal, dtype=float)
        # A bound on any point's travel (joint turn times reach) sizes a coarse sampling;
        # each coarse interval is then cut by the travel measured across it.
        sweep = float(np.abs(q1 - q0) @ state.reach)
        coarse = np.linspace(0.0, 1.0, max(2, math.ceil(sweep / (COARSE_FACTOR * self.step))
                                           + 1))
        poses = [self._part_poses(state, q0 + s * (q1 - q0)) for s in coarse]
        fractions = [0.0]
        for (a, (rot_a, pos_a)), (b, (rot_b, pos_b)) in itertools.pairwise(
                zip(coarse, poses, strict=True)):
            cos = (np.einsum("pij,pij->p", rot_a, rot_b) - 1.0) / 2.0
            turn = np.arccos(np.clip(cos, -1.0, 1.0))
            travel = float(np.max(np.linalg.norm(pos_b - pos_a, axis=1) + turn * state.radii,
                                  initial=0.0))
            k = max(1, math.ceil(travel / self.step))
            fractions += [a + (b - a) * j / k for j in range(1, k + 1)]
        f = np.array(fractions)
        # Speed of the cubic time law relative to its peak: 4 s (1 - s).
        margins = self.settled_margin + (self.margin - self.settled_margin) * 4.0 * f * (1 - f)
        return self._check_samples(arm, "joint-space", [q0 + s * (q1 - q0) for s in f], f,
                                   margins, others)

    def check_line_move(self, arm: str, q_start: Array, target_world: Pose,
                        others: dict[str, Array]) -> PredictedCollision | None:
        """Check a straight-line tool move from where `q_start` puts the tool.

        The line is tracked by the IK from sample to sample, as the arm's controller
        tracks it; a sample the IK cannot reach ends the check there (the arm reports
        it when it gets there).
        """
        state = self._state(arm)
        q = np.asarray(q_start, dtype=float)
        start = state.ik.fk(q)
        distance, angle = start.error_to(target_world)
        n = max(1, math.ceil(max(distance, angle * float(state.reach[3])) / self.step))
        axis_angle = rotation_log(start.rotation.T @ target_world.rotation)
        qs, fractions = [q], [0.0]
        for s in np.linspace(0.0, 1.0, n + 1)[1:]:
            rot = start.rotation @ rotation_about(axis_angle, float(s) * angle) \
                if angle > 1e-12 else start.rotation
            pose = Pose(rot, start.translation + s * (target_world.translation
                                                       - start.translation))
            q_next = state.ik.solve(qs[-1], pose)
            if q_next is None:
                break
            # Densify where the tracked joints jump more than a step allows.
            sweep = float(np.abs(q_next - qs[-1]) @ state.reach)
            k = max(1, math.ceil(sweep / self.step))
            for j in range(1, k + 1):
                qs.append(qs[-1] + (q_next - qs[-1]) * (1.0 / (k - j + 1)))
                fractions.append(fractions[-1] + (float(s) - fractions[-1]) / (k - j + 1))
        return self._check_samples(arm, "straight-line", qs, np.array(fractions),
                                   np.full(len(qs), self.settled_margin), others)

    def distances(self, arm: str, q: Array, others: dict[str, Array]
                  ) -> list[tuple[str, str, float]]:
        """Every (part, obstacle, signed distance [m]) pair at one configuration (tests)."""
        state = self._state(arm)
        rot, pos = self._part_poses(state, np.asarray(q, dtype=float))
        out = []
        for t in self._targets(arm, others):
            for k, (part, geom) in enumerate(zip(state.geometry.parts, state.shapes,
                                                 strict=True)):
                d, _ = self._distance(geom, rot[k], pos[k], t.shape, t.transform)
                out.append((part.name, t.name, d))
        return out

    def _targets(self, arm: str, others: dict[str, Array]) -> list[_Target]:
        """The obstacles and the other arms' shapes the moving arm must keep clear of."""
        if arm not in self._fixed_targets:
            self._fixed_targets[arm] = [_Target(o.name, g, tf, lo, hi) for o, g, tf, lo, hi in zip(
                self._obstacles, self._obstacle_shapes, self._obstacle_tf, self._obstacle_lo,
                self._obstacle_hi, strict=True) if o.owner != arm]
        out = list(self._fixed_targets[arm])
        for other, q in others.items():
            if other == arm:
                continue
            st = self._state(other)
            rot, pos = self._part_poses(st, np.asarray(q, dtype=float))
            for k, (part, geom) in enumerate(zip(st.geometry.parts, st.shapes, strict=True)):
                half = part.shape.half_extents_world(rot[k])
                out.append(_Target(f"{other} arm {part.name}", geom,
                                   coal.Transform3s(rot[k], pos[k]), pos[k] - half,
                                   pos[k] + half))
        return out

    @staticmethod
    def _distance(geom: coal.ShapeBase, rot: Array, pos: Array, other: coal.ShapeBase,
                  tf: coal.Transform3s) -> tuple[float, Array]:
        result = coal.DistanceResult()
        d = coal.distance(geom, coal.Transform3s(rot, pos), other, tf, coal.DistanceRequest(),
                          result)
        return float(d), np.array(result.getNearestPoint1())

    def _check_samples(self, arm: str, move: str, qs: list[Array], fractions: Array,
                       margins: Array, others: dict[str, Array]) -> PredictedCollision | None:
        state = self._state(arm)
        targets = self._targets(arm, others)
        if not targets or not state.shapes:
            return None
        lo = np.array([t.lo for t in targets])
        hi = np.array([t.hi for t in targets])
        rot0, pos0 = self._part_poses(state, qs[0])
        start_distance: dict[tuple[int, int], float] = {}
        for q, s, margin in zip(qs[1:], fractions[1:], margins[1:], strict=True):
            rot, centres = self._part_poses(state, q)
            # Broad phase: the box around the whole arm, then bounding spheres of the
            # parts, against boxes around the targets.
            reach = margin + state.radii[:, None]
            arm_lo = np.min(centres - reach, axis=0)
            arm_hi = np.max(centres + reach, axis=0)
            close = np.nonzero(np.all((lo <= arm_hi) & (hi >= arm_lo), axis=1))[0]
            if close.size == 0:
                continue
            gap = np.maximum(np.maximum(lo[close][None] - centres[:, None],
                                        centres[:, None] - hi[close][None]), 0.0)
            near = np.einsum("ptk,ptk->pt", gap, gap) < reach * reach
            for i, jc in zip(*np.nonzero(near), strict=True):
                j = int(close[jc])
                t = targets[j]
                name, geom, tf = t.name, t.shape, t.transform
                d, point = self._distance(state.shapes[i], rot[i], centres[i], geom, tf)
                if d >= margin:
                    continue
                key = (int(i), int(j))
                if key not in start_distance:
                    start_distance[key] = self._distance(state.shapes[i], rot0[i], pos0[i],
                                                         geom, tf)[0]
                d0 = start_distance[key]
                threshold = margin if d0 >= 0.0 else d0 - CONTACT_TOLERANCE
                if 0.0 <= d0 < self.settled_margin:
                    threshold = min(threshold, d0 - CONTACT_TOLERANCE)
                if d < threshold:
                    found = PredictedCollision(
                        arm=arm, move=move, part=state.geometry.parts[i].name, obstacle=name,
                        fraction=float(s), distance=d, threshold=float(threshold),
                        point_world=(float(point[0]), float(point[1]), float(point[2])))
                    log.info("%s move of the %s arm would collide: %s within %.4f m of %s "
                             "(least %.4f m) at %.0f%% of the path", move, arm, found.part,
                             d, name, threshold, 100.0 * float(s))
                    return found
        return None


__all__ = ["CONTACT_TOLERANCE", "DEFAULT_MARGIN", "DEFAULT_STEP", "SHAPE_KINDS", "ArmGeometry",
           "ArmPart", "CellGeometry", "CollisionChecker", "Obstacle", "PredictedCollision",
           "Shape"]
