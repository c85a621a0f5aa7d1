"""The swept-path collision checker on hand-made cells: what it refuses, and what it names."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_cable.errors import ConfigurationError
from bt_cable.robots.collision import (
    ArmGeometry,
    ArmPart,
    CellGeometry,
    CollisionChecker,
    Obstacle,
    Shape,
)
from bt_cable.robots.pose import Pose

Q0 = np.array([0.0, -1.2, 1.4, -1.6, -1.57, 0.0])
BALL = 0.02  # radius of the ball on the flange [m]
WALL = 0.03  # half size of the cube in its way [m]


def _arm(name: str, base: Pose | None = None) -> ArmGeometry:
    parts = (ArmPart("ball", "tool0", Shape("sphere", (BALL,)), Pose.identity()),
             ArmPart("forearm_tube", "forearm_link", Shape("capsule", (0.04, 0.15)),
                     Pose.from_translation([-0.2, 0.0, 0.0]).rotated_local([0, 1, 0],
                                                                         math.pi / 2)))
    return ArmGeometry(name, base or Pose.identity(), Pose.from_translation([0.0, 0.0, 0.1]),
                       parts)


def _flange(checker: CollisionChecker, q: np.ndarray) -> np.ndarray:
    """Where the ball is at `q` (tool0 = tcp moved back 10 cm along its z)."""
    return checker.tool_pose("a", q).translated_local([0.0, 0.0, -0.1]).translation


def _wall_at(point: np.ndarray, name: str = "wall", owner: str | None = None) -> Obstacle:
    return Obstacle(name, Shape("box", (WALL, WALL, WALL)), Pose.from_translation(point),
                    owner=owner)


@pytest.fixture(scope="module")
def probe() -> CollisionChecker:
    return CollisionChecker(CellGeometry((), (_arm("a"),)))


def test_a_joint_move_through_a_cube_is_refused_naming_the_part_and_the_cube(
        probe: CollisionChecker) -> None:
    turn = np.array([math.pi / 2, 0, 0, 0, 0, 0])
    halfway = _flange(probe, Q0 + turn / 2)
    checker = CollisionChecker(CellGeometry((_wall_at(halfway),), (_arm("a"),)))
    hit = checker.check_joint_path("a", Q0, Q0 + turn, {})
    assert hit is not None
    assert (hit.arm, hit.move, hit.part, hit.obstacle) == ("a", "joint-space", "ball", "wall")
    # The ball's surface reaches the margin (1 cm at the middle of the move) around the
    # cube when its centre is WALL + BALL + 1 cm before the cube's centre on its arc.
    radius = float(np.hypot(*halfway[:2]))
    expected = 0.5 - (WALL + BALL + 0.01) / radius / (math.pi / 2)
    assert hit.fraction == pytest.approx(expected, abs=0.03)
    assert hit.distance < hit.threshold <= checker.margin
    assert np.linalg.norm(np.array(hit.point_world) - halfway) < WALL + BALL + 0.02
    assert f"ball would hit wall at {hit.fraction * 100:.0f} % of the path" in hit.reason
    assert hit.evidence()["collision_fraction"] == hit.fraction
    # Turning the other way never comes near it.
    assert checker.check_joint_path("a", Q0, Q0 - turn, {}) is None


def test_the_goal_of_a_joint_move_comes_from_the_arms_ik(probe: CollisionChecker) -> None:
    q_goal = Q0 + np.array([0.4, 0.2, -0.3, 0.1, 0.2, 0.3])
    target = probe.tool_pose("a", q_goal)
    found = probe.joint_goal("a", Q0, target)
    assert found is not None
    assert probe.tool_pose("a", found).error_to(target)[0] < 1e-5
    inside = CollisionChecker(CellGeometry((_wall_at(_flange(probe, q_goal)),), (_arm("a"),)))
    hit = inside.check_joint_move("a", Q0, target, {})
    assert hit is not None and hit.fraction > 0.8 and hit.distance < hit.threshold
    assert hit.reason.startswith("a arm: joint-space move refused before it started: ball "
                                 "would ")


def test_the_other_arm_is_an_obstacle_where_it_stands(probe: CollisionChecker) -> None:
    turn = np.array([math.pi / 2, 0, 0, 0, 0, 0])
    halfway = _flange(probe, Q0 + turn / 2)
    # Arm b stands so that its ball (at Q0) is where a's ball passes halfway.
    b_base = Pose.from_translation(halfway - _flange(probe, Q0))
    cell = CellGeometry((), (_arm("a"), _arm("b", b_base)))
    checker = CollisionChecker(cell)
    hit = checker.check_joint_path("a", Q0, Q0 + turn, {"b": Q0})
    assert hit is not None and hit.obstacle == "b arm ball" and hit.part == "ball"
    # Moved out of the way, b is no obstacle.
    assert checker.check_joint_path("a", Q0, Q0 + turn, {"b": Q0 - turn}) is None


def test_an_arm_ignores_its_own_base_but_the_other_arm_does_not(
        probe: CollisionChecker) -> None:
    turn = np.array([math.pi / 2, 0, 0, 0, 0, 0])
    base_a = _wall_at(_flange(probe, Q0 + turn / 2), "a base", owner="a")
    checker = CollisionChecker(CellGeometry((base_a,), (_arm("a"), _arm("b"))))
    assert checker.check_joint_path("a", Q0, Q0 + turn, {"b": Q0 - turn}) is None
    hit = checker.check_joint_path("b", Q0, Q0 + turn, {"a": Q0 - turn})
    assert hit is not None and hit.obstacle == "a base"


def test_a_move_that_starts_close_may_leave_but_not_come_closer(
        probe: CollisionChecker) -> None:
    # The cube 0.5 mm beyond the ball's surface, along the tool axis (below the settled
    # margin of 1 mm).
    pose = probe.tool_pose("a", Q0).translated_local([0.0, 0.0, -0.1])
    centre = pose.apply(np.array([0.0, 0.0, BALL + 0.0005 + WALL]))
    cube = Obstacle("wall", Shape("box", (WALL, WALL, WALL)), Pose(pose.rotation, centre))
    checker = CollisionChecker(CellGeometry((cube,), (_arm("a"),)))
    backwards = checker.tool_pose("a", Q0).translated_local([0.0, 0.0, -0.05])
    forwards = checker.tool_pose("a", Q0).translated_local([0.0, 0.0, 0.01])
    assert checker.check_line_move("a", Q0, backwards, {}) is None
    hit = checker.check_line_move("a", Q0, forwards, {})
    assert hit is not None and hit.move == "straight-line" and hit.part == "ball"
    assert hit.threshold == pytest.approx(0.0005 - 0.001, abs=1e-4)  # no closer than it was


def test_a_straight_line_is_checked_along_the_line(probe: CollisionChecker) -> None:
    start = probe.tool_pose("a", Q0)
    target = start.translated_local([0.2, 0.0, 0.0])  # 20 cm sideways
    middle = start.translated_local([0.1, 0.0, -0.1]).translation  # the ball's midway
    checker = CollisionChecker(CellGeometry((_wall_at(middle),), (_arm("a"),)))
    hit = checker.check_line_move("a", Q0, target, {})
    assert hit is not None and hit.part == "ball"
    # It reaches the 1 mm margin WALL + BALL + 1 mm before the middle of the 20 cm line.
    assert hit.fraction == pytest.approx(0.5 - (WALL + BALL + 0.001) / 0.2, abs=0.03)
    assert checker.check_joint_path("a", Q0, Q0, {}) is None  # no motion, nothing to hit


def test_distances_are_signed_and_exact_for_simple_shapes(probe: CollisionChecker) -> None:
    ball = _flange(probe, Q0)
    wall = _wall_at(ball + np.array([0.0, 0.0, 0.1]))
    checker = CollisionChecker(CellGeometry((wall,), (_arm("a"),)))
    d = {(p, o): v for p, o, v in checker.distances("a", Q0, {})}
    assert d[("ball", "wall")] == pytest.approx(0.1 - WALL - BALL, abs=1e-6)


@pytest.mark.parametrize(("kind", "size", "message"), [
    ("cone", (0.1,), "kind must be one of ['box', 'sphere', 'capsule', 'cylinder']"),
    ("box", (0.1, 0.1), "a box takes 3 sizes >= 0"),
    ("sphere", (-0.1,), "a sphere takes 1 sizes >= 0"),
    ("capsule", (0.1, math.nan), "a capsule takes 2 sizes >= 0"),
])
def test_malformed_shapes_are_refused_with_the_valid_choices(
        kind: str, size: tuple[float, ...], message: str) -> None:
    with pytest.raises(ConfigurationError, match=message.replace("[", r"\[")):
        Shape(kind, size)


def test_a_part_on_an_unknown_frame_or_an_unknown_arm_is_a_configuration_error() -> None:
    arm = _arm("a")
    bad = ArmGeometry("a", arm.pose_world_base, arm.pose_flange_tcp,
                      (ArmPart("x", "elbow", Shape("sphere", (0.1,)), Pose.identity()),))
    with pytest.raises(ConfigurationError, match="part 'x' rides on unknown frame 'elbow'"):
        CollisionChecker(CellGeometry((), (bad,)))
    checker = CollisionChecker(CellGeometry((), (arm,)))
    with pytest.raises(ConfigurationError, match="no arm 'b'; arms: \\['a'\\]"):
        checker.check_joint_path("b", Q0, Q0, {})
    with pytest.raises(ConfigurationError, match="margin >= settled_margin"):
        CollisionChecker(CellGeometry((), (arm,)), margin=0.001, settled_margin=0.003)
