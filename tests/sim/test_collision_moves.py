"""Free-space moves in the MuJoCo cell: checked before they start, and then no contact.

Contacts are counted between a moving arm's geoms (links and tool) and anything but
cables and the arm itself: the cell's scenery and the other arm.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from pathlib import Path

import mujoco
import numpy as np
import numpy.typing as npt
import pytest

import bt_cable.leaves  # noqa: F401  (registers the leaves)
from bt_cable.backends import BackendOptions
from bt_cable.cli.bt_run import main
from bt_cable.leaf import Leaf, Status
from bt_cable.leaves import ViewPort
from bt_cable.robots.interface import MotionState
from bt_cable.sim.backend import SettledScene, SimCell, create_backend_from, settle_scene
from bt_cable.sim.collision_geometry import SimMoveChecker, cell_geometry
from bt_cable.sim.scene import compile_scene

pytestmark = pytest.mark.sim

ARMS = ("chop", "grip")


@pytest.fixture(scope="module")
def settled() -> SettledScene:
    return settle_scene(BackendOptions(seed=0, scene="small"))


@pytest.fixture
def cell(settled: SettledScene) -> Iterator[SimCell]:
    cell = create_backend_from(settled)
    yield cell
    cell.close()


class ContactWatch:
    """Which non-cable geoms outside an arm touch it (a model of its own, no cables)."""

    def __init__(self, model: mujoco.MjModel) -> None:
        self.model = model
        owner = []
        for g in range(model.ngeom):
            name = model.geom(g).name
            owner.append(next((k + 1 for k, a in enumerate(ARMS) if name.startswith(a + "_")),
                              0))
        self._owner = np.array([*owner, -1])  # index -1: the flex side of a contact

    def touching(self, data: mujoco.MjData, arm: str) -> list[tuple[str, str]]:
        geoms = data.contact.geom[:data.ncon]
        own = self._owner[geoms]
        mine = ARMS.index(arm) + 1
        hit = (geoms.min(axis=1) >= 0) & (own[:, 0] != own[:, 1]) & \
            ((own[:, 0] == mine) | (own[:, 1] == mine))
        return [(self.model.geom(a).name, self.model.geom(b).name) for a, b in geoms[hit]]


def _run_leaf(leaf: Leaf, cell: SimCell, watch: ContactWatch, arm: str) -> list[tuple[str, str]]:
    """Tick at 50 Hz until done; every contact of `arm` seen on the way."""
    seen: list[tuple[str, str]] = []
    t_end = cell.clock.now() + 30.0
    leaf.tick_once()
    while leaf.status == Status.RUNNING and cell.clock.now() < t_end:
        cell.advance(0.02)
        seen += watch.touching(cell.data, arm)
        leaf.tick_once()
    return seen


@pytest.mark.parametrize("distance", ["10 cm", "15 cm", "20 cm"])
def test_viewport_straight_from_home_never_stops_on_contact(cell: SimCell,
                                                            distance: str) -> None:
    # Unchecked, 15 cm and 18 cm ran the held module into the rack post (protective stop
    # at 160-220 N), 10 cm and 12 cm scraped it at 137 N (issue 15).
    leaf = ViewPort("ViewPort", {"distance": distance})
    leaf.setup(robot=cell)
    q_home = cell.gripper_arm.joint_positions()
    contacts = _run_leaf(leaf, cell, ContactWatch(cell.model), "grip")
    assert contacts == []
    assert cell.gripper_arm.fault() is None
    assert leaf.outcome is not None
    if distance == "10 cm":  # no clear path: refused, and nothing moved
        assert leaf.status == Status.FAILURE
        assert "refused before it started: xcvr_module would pass rack_post_right" in \
            leaf.outcome.reason
        assert np.abs(cell.gripper_arm.joint_positions() - q_home).max() < 1e-3
    else:  # the joint-space swing is refused; the straight line is clear and taken
        assert leaf.status == Status.SUCCESS, leaf.outcome.reason
        assert leaf.outcome.evidence["joint_space_refused"] == 1.0


def test_a_refused_move_names_part_obstacle_and_place_in_the_attribution(
        tmp_path: Path) -> None:
    tree = tmp_path / "look.yaml"
    tree.write_text("bt_cable: 1\nname: look\nroot:\n  ViewPort: {distance: 10 cm}\n")
    code = main([str(tree), "--backend", "sim", "--scene", "small", "--seed", "0",
                 "--out", str(tmp_path / "run")])
    record = json.loads((tmp_path / "run" / "record.json").read_text())
    assert code == 1 and record["outcome"] == "failure"
    failure = record["attribution"]["failure"]
    assert failure["path"] == "/look"
    assert failure["reason"].startswith(
        "ViewPort: grip arm: joint-space move refused before it started: xcvr_module would "
        "pass rack_post_right at 71 % of the path")
    assert "straight-line move refused before it started" in failure["reason"]
    evidence = failure["evidence"]
    assert 0.6 < evidence["collision_fraction"] < 0.8
    assert 0.0 < evidence["collision_distance"] < evidence["collision_threshold"] <= 0.01
    assert 0.6 < evidence["collision_x"] < 0.8  # at the rack post, beside the switch


def test_the_geometry_read_from_mujoco_measures_as_mujoco_does(cell: SimCell) -> None:
    m, d = cell.model, cell.data
    geometry = cell_geometry(m, d, (cell.spec.chopstick, cell.spec.gripper))  # type: ignore[arg-type]
    names = {o.name for o in geometry.obstacles}
    assert {"rack_post_left", "rack_post_right", "switch_body", "shared_base", "floor",
            "chop_base_c0"} <= names
    assert not any(n.startswith(("grip_wrist", "chop_wrist")) for n in names)
    assert {p.name for p in geometry.arm("grip").parts} >= {
        "wrist_3_link_c0", "xcvr_module", "camera_housing", "finger_left_pad"}
    checker = SimMoveChecker(cell).checker
    q = {a.name: a.joint_positions() for a in (cell.chopstick_arm, cell.gripper_arm)}
    ours = {(p, o): dist for p, o, dist in checker.distances("grip", q["grip"],
                                                             {"chop": q["chop"]})}
    for part, obstacle in (("xcvr_module", "shared_base"), ("upper_arm_link_c1", "floor"),
                           ("finger_left_pad", "rack_post_right")):
        theirs = mujoco.mj_geomDistance(m, d, m.geom("grip_" + part).id,
                                        m.geom(obstacle).id, 10.0, None)
        assert ours[(part, obstacle)] == pytest.approx(theirs, abs=1e-4)


def _random_walk_target(checker_rng: np.random.Generator, q: npt.NDArray[np.float64]
                        ) -> npt.NDArray[np.float64]:
    out: npt.NDArray[np.float64] = q + checker_rng.uniform(-0.6, 0.6, 6)
    return out


def test_a_thousand_random_targets_are_reached_without_contact_or_refused(
        cell: SimCell) -> None:
    """Each arm in turn is sent to a random tool pose (a random joint step from where it
    is, up to 0.6 rad per joint): the checker refuses it, the IK finds no goal (the arm
    would refuse it too), or its joint path is swept in MuJoCo at 1.5 cm steps of travel
    and never touches the cell or the other arm."""
    checker = SimMoveChecker(cell).checker
    model = compile_scene(cell.spec)  # kinematics only: no cables
    model.flex_contype[:] = 0
    model.flex_conaffinity[:] = 0
    data = mujoco.MjData(model)
    data.qpos[:] = cell.data.qpos
    watch = ContactWatch(model)
    arms = {a.name: a for a in (cell.chopstick_arm, cell.gripper_arm)}
    qadr = {name: np.array([model.joint(j).qposadr[0] for j in
                            (cell.spec.chopstick if name == "chop" else cell.spec.gripper)
                            .joints]) for name in arms}  # type: ignore[union-attr]
    q = {name: arm.joint_positions() for name, arm in arms.items()}
    rng = np.random.default_rng(0)
    outcome = {"reached": 0, "refused": 0, "unreachable": 0}
    contacts = []
    for k in range(1000):
        arm, other = ARMS[k % 2], ARMS[1 - k % 2]
        target = checker.tool_pose(arm, _random_walk_target(rng, q[arm]))
        goal = checker.joint_goal(arm, q[arm], target)
        if goal is None:
            outcome["unreachable"] += 1
            continue
        if checker.check_joint_path(arm, q[arm], goal, {other: q[other]}) is not None:
            outcome["refused"] += 1
            continue
        outcome["reached"] += 1
        data.qpos[qadr[other]] = q[other]
        steps = max(2, int(np.ceil(np.abs(goal - q[arm]).sum() / 0.015)))
        for s in np.linspace(0.0, 1.0, steps + 1):
            data.qpos[qadr[arm]] = q[arm] + s * (goal - q[arm])
            mujoco.mj_kinematics(model, data)
            mujoco.mj_collision(model, data)
            contacts += [(k, s, pair) for pair in watch.touching(data, arm)]
        q[arm] = goal
    assert contacts == []
    assert sum(outcome.values()) == 1000
    # Both kinds of answer happen, and most targets are reached.
    assert outcome["reached"] > 500 and outcome["refused"] > 50, outcome


def test_reached_random_targets_are_reached_in_the_physics_too(cell: SimCell) -> None:
    """Two random joint-space targets the checker lets through, driven in MuJoCo."""
    rng = np.random.default_rng(1)
    checker = SimMoveChecker(cell).checker
    watch = ContactWatch(cell.model)
    driven = 0
    for _ in range(50):  # random draws; two are let through long before this
        if driven == 2:
            break
        arm = cell.gripper_arm if driven % 2 else cell.chopstick_arm
        target = checker.tool_pose(arm.name, _random_walk_target(rng, arm.joint_positions()))
        if cell.check_free_move(arm, target, joint_space=True) is not None or \
                checker.joint_goal(arm.name, arm.joint_positions(), target) is None:
            continue
        arm.move_tool_joint_space(target, linear_speed=0.2, angular_speed=0.5)
        seen = []
        t_end = cell.clock.now() + 15.0
        while arm.motion_state() is MotionState.MOVING and cell.clock.now() < t_end:
            cell.advance(0.02)
            seen += watch.touching(cell.data, arm.name)
        assert arm.motion_state() is MotionState.REACHED, arm.fault()
        assert seen == []
        driven += 1
    assert driven == 2
