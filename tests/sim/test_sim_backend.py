"""The MuJoCo backend behind the robot abstraction: tracking, sensing, determinism, faults."""

from __future__ import annotations

import numpy as np
import pytest

from bt_cable.backends import BackendOptions
from bt_cable.errors import BackendError
from bt_cable.leaf import Status
from bt_cable.leaves import RecoverArm
from bt_cable.leaves.chopstick import pre_insert_pose
from bt_cable.robots.interface import MotionState
from bt_cable.robots.pose import Pose
from bt_cable.sim.backend import MAX_CABLE_STRAIN, SimCell, create_backend

pytestmark = pytest.mark.sim


def _small(seed: int = 7, cables: int | None = None, **extra: object) -> SimCell:
    return create_backend(BackendOptions(seed=seed, scene="small", cables=cables,
                                         extra=dict(extra)))


def _run_until_reached(cell: SimCell, arm_name: str, limit: float) -> MotionState:
    arm = getattr(cell, arm_name)
    t_end = cell.clock.now() + limit
    while cell.clock.now() < t_end:
        cell.advance(0.02)
        if arm.motion_state() is not MotionState.MOVING:
            break
    return arm.motion_state()


@pytest.fixture(scope="module")
def cell() -> SimCell:
    return _small()


def test_arm_reaches_a_cartesian_target_and_reports_it(cell: SimCell) -> None:
    arm = cell.chopstick_arm
    target = cell.pose_in_front_of_port(0.12)
    arm.move_tool(target, linear_speed=0.25, angular_speed=1.5)
    assert arm.motion_state() is MotionState.MOVING
    assert _run_until_reached(cell, "chopstick_arm", 8.0) is MotionState.REACHED
    dp, dr = arm.tool_pose().error_to(target)
    assert dp < 1e-3
    assert dr < np.deg2rad(0.5)


def test_servo_twist_moves_along_the_tool_axis(cell: SimCell) -> None:
    arm = cell.chopstick_arm
    start = arm.tool_pose()
    arm.servo_twist(np.array([0.0, 0.0, 0.02, 0.0, 0.0, 0.0]))
    for _ in range(25):  # 0.5 s at 2 cm/s
        cell.advance(0.02)
    arm.stop()
    moved = start.inverse().apply(arm.tool_pose().translation)
    assert moved[2] == pytest.approx(0.01, abs=1.5e-3)
    assert np.hypot(moved[0], moved[1]) < 1e-3
    assert arm.motion_state() is MotionState.IDLE


def test_chopstick_opens_to_the_commanded_angle(cell: SimCell) -> None:
    cell.chopstick.set_opening(0.6, speed=2.0)
    for _ in range(40):
        cell.advance(0.02)
    assert cell.chopstick.target_opening() == 0.6
    assert cell.chopstick.opening() == pytest.approx(0.6, abs=0.03)
    cell.chopstick.set_opening(0.0, speed=2.0)
    for _ in range(40):
        cell.advance(0.02)
    assert cell.chopstick.opening() == pytest.approx(0.0, abs=0.03)


def test_wrench_reads_the_push_against_the_switch_face() -> None:
    cell = _small(seed=3, cables=1)
    arm = cell.gripper_arm
    port = cell.target_port().pose_world
    # Half a port pitch aside: the module hits the wall between two cages.
    pitch = cell.spec.layout.port(2 * 8 + 1).pose_world.translation - \
        cell.spec.layout.port(2 * 7 + 1).pose_world.translation
    contact = port.translated_local([0.5 * float(np.linalg.norm(pitch)), 0.0, 0.0])
    arm.move_tool(contact.translated_local([0.0, 0.0, -0.05]), linear_speed=0.25,
                  angular_speed=1.5)
    _run_until_reached(cell, "gripper_arm", 8.0)
    assert np.linalg.norm(arm.wrench_tool()[:3]) < 0.5
    arm.move_tool(contact.translated_local([0.0, 0.0, 0.004]), linear_speed=0.01,
                  angular_speed=1.0)
    _run_until_reached(cell, "gripper_arm", 8.0)
    wrench = arm.wrench_tool()
    assert wrench[2] < -2.0  # the face pushes the tool back along -z
    assert arm.fault() is None


def test_a_faulted_arm_ignores_motion_until_recovered_by_the_leaf() -> None:
    cell = _small(seed=3, cables=1)
    arm = cell.chopstick_arm
    arm.move_tool_joint_space(Pose.from_translation([3.0, 0.0, 0.3]), linear_speed=0.1,
                              angular_speed=0.5)  # out of reach
    fault = arm.fault()
    assert fault is not None and fault.reason == "IK: joint-space target unreachable"
    # P4's pre-insert pose: tips 7 cm before the aim point, 9 cm out, tilted 25 deg.
    target = pre_insert_pose(cell.target_port().pose_world, 0.07, 0.0, 0.0, 0.0,
                             np.radians(25.0), 0.09)
    arm.move_tool(target, linear_speed=0.25, angular_speed=1.5)
    cell.advance(0.5)
    assert arm.motion_state() is MotionState.FAULT  # latched: the move was not executed
    leaf = RecoverArm("RecoverArm", {"ask": False})
    leaf.setup(robot=cell)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert leaf.outcome.reason == ("chopstick arm recovered from: IK: joint-space target "
                                   "unreachable")
    assert arm.fault() is None and arm.motion_state() is MotionState.IDLE
    arm.move_tool(target, linear_speed=0.25, angular_speed=1.5)
    assert _run_until_reached(cell, "chopstick_arm", 8.0) is MotionState.REACHED


def test_camera_sees_cables_and_gives_its_geometry(cell: SimCell) -> None:
    frame = cell.camera.capture()
    h, w = cell.settings.camera_height, cell.settings.camera_width
    assert frame.rgb.shape == (h, w, 3)
    assert frame.cable_mask.shape == (h, w)
    assert frame.intrinsics.shape == (3, 3)
    assert frame.timestamp == cell.clock.now()


def test_same_seed_same_motion_new_seed_new_scene() -> None:
    def trial(seed: int) -> np.ndarray:
        c = _small(seed=seed)
        c.chopstick_arm.move_tool(c.pose_in_front_of_port(0.12), linear_speed=0.3,
                                  angular_speed=2.0)
        for _ in range(50):
            c.advance(0.02)
        return np.array(c.data.qpos)

    a, b, other = trial(11), trial(11), trial(12)
    assert np.array_equal(a, b)
    assert not np.array_equal(a[: len(other)], other[: len(a)])


def test_diverging_physics_becomes_a_fault_not_a_crash() -> None:
    c = _small(seed=5)
    c.data.qvel[-1] = np.nan
    c.advance(0.02)
    fault = c.health()
    assert fault is not None and fault.reason == "physics diverged"
    t = c.clock.now()
    c.advance(0.02)  # no further stepping once diverged
    assert c.clock.now() == t


def test_a_stretched_cable_is_a_physics_fault_with_its_strain() -> None:
    c = _small(seed=5)
    m = c.model
    c.advance(0.02)
    assert c.health() is None
    assert c.max_cable_strain < MAX_CABLE_STRAIN
    # Drag one free vertex in the middle of cable 0 half a metre off its neighbours.
    vertex = int(m.flex_vertadr[0] + m.flex_vertnum[0] // 2)
    body = int(m.flex_vertbodyid[vertex])
    adr = int(m.jnt_qposadr[m.body_jntadr[body]])
    c.data.qpos[adr] += 0.5
    c.advance(0.02)
    fault = c.health()
    assert fault is not None and fault.reason == "physics diverged"
    assert fault.evidence["cable_strain"] > MAX_CABLE_STRAIN
    assert c.describe()["max_cable_strain"] > MAX_CABLE_STRAIN


def test_a_fast_but_finite_cable_spin_is_not_a_divergence() -> None:
    """Seen after settling default scenes (with the softer edge constraint of before): a
    cable twist DOF spinning at ~2700 rad/s. At 2000 rad/s the rod stays within
    `MAX_CABLE_STRAIN`; at 3000 rad/s the twist coupling stretches it by more than a
    quarter, which is a fault by strain, not by speed."""
    c = _small(seed=5)
    cable_dof = c.model.nv - 1  # the last DOFs belong to the cables
    c.data.qvel[cable_dof] = 2000.0
    c.advance(0.02)
    assert c.health() is None
    assert np.all(np.isfinite(c.data.qvel))


def test_port_belief_noise_is_seeded_and_bounded() -> None:
    a = _small(seed=9, port_noise=0.003).target_port().pose_world
    b = _small(seed=9, port_noise=0.003).target_port().pose_world
    truth = _small(seed=9).target_port().pose_world
    assert np.array_equal(a.translation, b.translation)
    offset = truth.inverse().apply(a.translation)
    assert 0.0 < np.linalg.norm(offset) < 0.02
    assert offset[2] == pytest.approx(0.0, abs=1e-12)


def test_unknown_backend_option_is_a_clear_error() -> None:
    with pytest.raises(BackendError, match=r"unknown option.*settle_tiem"):
        _small(settle_tiem=1.0)


def test_a_settled_scene_restores_the_same_start_state() -> None:
    from bt_cable.sim.backend import create_backend_from, settle_scene

    options = BackendOptions(seed=21, scene="small")
    settled = settle_scene(options)
    fresh = create_backend(options)
    a, b = create_backend_from(settled), create_backend_from(settled)
    assert np.array_equal(a.data.qpos, fresh.data.qpos)
    assert np.array_equal(a.data.qvel, fresh.data.qvel)
    assert a.clock.now() == fresh.clock.now()
    np.testing.assert_array_equal(a.data.qacc_warmstart, fresh.data.qacc_warmstart)
    for cell in (a, b, fresh):  # trials from one settled scene evolve identically, and
        # as the cell made in place (bt-run) does: the solver's warm start is kept too
        cell.chopstick_arm.move_tool(cell.pose_in_front_of_port(0.12), linear_speed=0.3,
                                     angular_speed=2.0)
        for _ in range(20):
            cell.advance(0.02)
    assert np.array_equal(a.data.qpos, b.data.qpos)
    assert np.array_equal(a.data.qpos, fresh.data.qpos)


@pytest.mark.slow
def test_default_scenes_start_with_the_port_occluded() -> None:
    # The point of the default preset: settled cables cover the target port before any
    # policy acts (the paper's dense clutter), measured as the trials measure it.
    occlusion = []
    for seed in (0, 1):
        cell = create_backend(BackendOptions(seed=seed, scene="default"))
        try:
            occlusion.append(cell.measure_clearance(region_width=0.03,
                                                    region_height=0.015).occlusion)
        finally:
            cell.close()
    assert min(occlusion) > 0.05
