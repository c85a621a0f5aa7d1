"""Scene generation: compiles for every class and port state, determinism, settling."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bt_cable.sim.scene import (
    EnvClass,
    SceneConfig,
    SceneConfigError,
    assemble,
    build,
    generate_scene,
    settle,
)
from bt_cable.sim.scene.cables import HARNESS_LAYERS
from bt_cable.sim.scene.cell import cable_ports, kinetic_energy

pytestmark = pytest.mark.sim


@pytest.mark.parametrize("env_class", [e.value for e in EnvClass])
@pytest.mark.parametrize("port_state", ["empty", "occupied"])
def test_every_class_and_port_state_compiles(env_class: str, port_state: str) -> None:
    spec = generate_scene(SceneConfig(preset="small", env_class=env_class,
                                      port_state=port_state), np.random.default_rng(1))
    model, data = build(spec)
    assert model.nflex == len(spec.cables) == 8
    occupied = port_state == "occupied"
    assert (spec.target_port in spec.occupied_ports) == occupied
    assert (spec.target_cable is not None) == occupied
    if occupied:
        assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_FLEX,
                                 spec.target_cable_flex_id) == spec.target_cable
    for cable in spec.cables:
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, cable.name) == cable.flex_id
    for name in (spec.chopstick.tool_actuator, spec.gripper.tool_actuator,
                 *spec.chopstick.actuators, *spec.gripper.actuators):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, name) >= 0
    for name in (spec.chopstick.tcp_site, spec.gripper.tcp_site, spec.target_site):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, name) >= 0
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, spec.camera) >= 0
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_DISCRETE
    assert np.all(np.isfinite(data.qpos))


def test_structured_has_a_bundle_per_row_and_chaotic_one() -> None:
    s = generate_scene(SceneConfig(preset="small", env_class="structured"),
                       np.random.default_rng(2))
    c = generate_scene(SceneConfig(preset="small", env_class="chaotic"),
                       np.random.default_rng(2))
    assert len(s.bundles) == 2 and len(c.bundles) == 1
    rows = {b: {s.layout.port(x.port).row for x in s.cables if x.route.bundle == b}
            for b in range(2)}
    assert rows == {0: {0}, 1: {1}}


def test_same_seed_same_model_and_settled_state_new_seed_new_scene() -> None:
    cfg = SceneConfig(preset="small", env_class="chaotic", port_state="occupied")
    a = generate_scene(cfg, np.random.default_rng(11))
    b = generate_scene(cfg, np.random.default_rng(11))
    c = generate_scene(cfg, np.random.default_rng(12))
    assert assemble(a).to_xml() == assemble(b).to_xml()
    assert assemble(a).to_xml() != assemble(c).to_xml()
    assert a.randomization() != c.randomization()
    (ma, da), (mb, db) = build(a), build(b)
    settle(ma, da, 0.2)
    settle(mb, db, 0.2)
    np.testing.assert_array_equal(da.qpos, db.qpos)
    assert not np.allclose(da.flexvert_xpos[:5], build(c)[1].flexvert_xpos[:5])


def test_cables_settle_and_stay_finite() -> None:
    spec = generate_scene(SceneConfig(preset="small", env_class="chaotic"),
                          np.random.default_rng(3))
    model, data = build(spec)
    energies = []
    for _ in range(8):
        report = settle(model, data, 0.1)
        energies.append(kinetic_energy(model, data))
    assert report.steps == 25
    assert np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.flexvert_xpos))
    assert max(energies) > 0.0
    assert energies[-1] < 0.05 * max(energies)
    # The cables stay in front of the switch face, with both ends where they were pinned.
    face_x = spec.layout.face_center_world[0]
    assert np.all(data.flexvert_xpos[:, 0] < face_x)
    for cable in spec.cables:
        adr, num = model.flex_vertadr[cable.flex_id], model.flex_vertnum[cable.flex_id]
        verts = data.flexvert_xpos[adr:adr + num]
        np.testing.assert_allclose(verts[[0, 1, -2, -1]],
                                   cable.route.points_world[[0, 1, -2, -1]], atol=1e-6)


def test_settle_holds_the_parked_arms() -> None:
    spec = generate_scene(SceneConfig(preset="small"), np.random.default_rng(4))
    model, data = build(spec)
    qadr = [model.joint(j).qposadr[0] for j in spec.chopstick.joints + spec.gripper.joints]
    settle(model, data, 0.1)
    np.testing.assert_array_equal(
        data.qpos[qadr], list(spec.chopstick.park_qpos) + list(spec.gripper.park_qpos))
    # Parked tools are well clear of the cables, and each is out on its own arm's side.
    for arm in (spec.chopstick, spec.gripper):
        tcp = data.site(arm.tcp_site).xpos
        assert np.min(np.linalg.norm(data.flexvert_xpos - tcp, axis=1)) > 0.2
        assert abs(tcp[1]) > abs(arm.base_pose_world.translation[1])


def test_randomization_values_are_in_the_paper_ranges() -> None:
    for seed in range(5):
        spec = generate_scene(SceneConfig(preset="small", env_class="structured"),
                              np.random.default_rng(seed))
        r = spec.randomization()
        for b in r["bundles"]:
            assert 0.0 <= b["attachment_height"] <= 0.10
            assert 0.01 <= b["bundle_diameter"] <= 0.06
            assert b["bundle_diameter_effective"] >= b["bundle_diameter"]
            assert 0.03 <= b["slack"] <= 0.10
        for c in r["cables"]:
            assert 0.03 - 1e-6 <= c["slack"] <= 0.10 + 1e-6


def test_default_cables_run_in_a_harness_in_front_of_the_target() -> None:
    # 31 cables stand off in at most HARNESS_LAYERS depth layers (not one layer each, which
    # put the far cables 13 cm out and left the port clear), and the cables from ports on
    # the far side of the target run across its front, close to the face.
    spec = generate_scene(SceneConfig(preset="default"), np.random.default_rng(0))
    stand_offs = sorted({round(c.route.stand_off, 6) for c in spec.cables})
    assert len(stand_offs) <= HARNESS_LAYERS
    T_port_world = spec.target_pose_world.inverse()
    crossing = 0
    for cable in spec.cables:
        p = np.array([T_port_world.apply(x) for x in cable.route.points_world])
        in_front = (p[:, 2] < 0.0) & (p[:, 2] > -0.12)
        if np.any(in_front & (np.abs(p[:, 0]) < 0.015) & (np.abs(p[:, 1]) < 0.03)):
            crossing += 1
    assert crossing >= 5


def test_presets_pick_their_constraint_solver_and_a_config_overrides_it() -> None:
    rng = np.random.default_rng
    assert build(generate_scene(SceneConfig(preset="default"), rng(0)))[0].opt.solver == \
        mujoco.mjtSolver.mjSOL_NEWTON
    assert build(generate_scene(SceneConfig(preset="small"), rng(0)))[0].opt.solver == \
        mujoco.mjtSolver.mjSOL_NEWTON
    assert build(generate_scene(SceneConfig(preset="small", solver="cg"), rng(0)))[0] \
        .opt.solver == mujoco.mjtSolver.mjSOL_CG


def test_cable_ports_surround_the_target() -> None:
    # Directly below first, then left/right neighbours, then the diagonals.
    assert cable_ports(15, 8, occupied_target=False) == [16, 13, 17, 14, 18, 11, 19, 12]
    occupied = cable_ports(15, 8, occupied_target=True)
    assert occupied[0] == 15 and len(set(occupied)) == 8
    assert sorted(cable_ports(15, 31, occupied_target=False)) == [
        n for n in range(1, 33) if n != 15]


@pytest.mark.parametrize(("field", "value", "message"), [
    ("preset", "huge", "unknown scene preset 'huge'"),
    ("env_class", "messy", "env_class must be one of"),
    ("port_state", "full", "port_state must be one of"),
    ("target_port", 0, "port number must be"),
    ("n_cables", 32, r"n_cables must be an integer in 1\.\.31"),
    ("segments", 2, "segments must be"),
    ("solver", "pgs", "solver must be one of"),
    ("timestep", 0.5, "timestep must be"),
    ("bundle_side", "up", "bundle_side must be"),
    ("switch_face_center", (1.0, 2.0), "switch_face_center must be 3 finite"),
])
def test_bad_config_is_rejected_with_a_clear_error(field: str, value: object,
                                                   message: str) -> None:
    kwargs: dict[str, object] = {"preset": "small", field: value}
    cfg = SceneConfig(**kwargs)  # type: ignore[arg-type]
    with pytest.raises(SceneConfigError, match=message):
        generate_scene(cfg, np.random.default_rng(0))


def test_rng_must_be_a_generator() -> None:
    with pytest.raises(SceneConfigError, match=r"numpy\.random\.Generator"):
        generate_scene(SceneConfig(preset="small"), 42)  # type: ignore[arg-type]
