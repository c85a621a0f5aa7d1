"""Cable routes, kinds, rod discretisation and rest shape (sim/scene/cables.py)."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from bt_cable.sim.scene.cables import (
    CABLE_KINDS,
    Discretisation,
    _graded_vertices,
    bend_radii,
    cable_kind,
    limit_bend,
    make_rest_shape_straight,
)
from bt_cable.sim.scene.cell import SceneConfig, build, cable_bends, generate_scene, settle
from bt_cable.sim.scene.errors import SceneBuildError, SceneConfigError

pytestmark = pytest.mark.sim


def _rod_xml(points: np.ndarray, pins: str = "0 1") -> str:
    n = len(points) - 1
    elements = " ".join(f"{i} {i + 1}" for i in range(n))
    point = " ".join(f"{v:.6f}" for v in points.reshape(-1))
    return ('<mujoco><option integrator="discrete" gravity="0 0 0" timestep="0.002"/>'
            f'<worldbody><flexcomp name="c" type="direct" dim="1" point="{point}" '
            f'element="{elements}" radius="0.0015" mass="0.005"><edge equality="true"/>'
            '<elasticity young="3e7" damping="0.02"/>'
            f'<pin id="{pins}"/></flexcomp></worldbody></mujoco>')


def _bent_rod() -> np.ndarray:
    """A 20 cm rod along x whose last 15 cm curve through 90 deg."""
    t = np.linspace(0.0, np.pi / 2, 16)
    r = 0.15 / (np.pi / 2)
    arc = np.stack([0.05 + r * np.sin(t), r * (1 - np.cos(t)), 0 * t], axis=1)
    return np.concatenate([[[0.0, 0.0, 0.0]], arc])


def _relaxed_tip(points: np.ndarray, straight: bool) -> np.ndarray:
    model = mujoco.MjModel.from_xml_string(_rod_xml(points))
    if straight:
        make_rest_shape_straight(model, 0, points)
    data = mujoco.MjData(model)
    for _ in range(2000):
        mujoco.mj_step(model, data)
    return data.flexvert_xpos[-1].copy()


def test_a_straight_rest_shape_lets_a_bent_rod_spring_straight() -> None:
    points = _bent_rod()
    routed = _relaxed_tip(points, straight=False)
    straight = _relaxed_tip(points, straight=True)
    # Routed: the rod keeps its bend. Straight: free of gravity, it unbends onto the
    # line of its clamped first edge (the x axis), 20 cm out.
    np.testing.assert_allclose(routed, points[-1], atol=1e-3)
    assert abs(straight[1]) < 0.01
    assert straight[0] == pytest.approx(0.2, abs=0.01)


def test_rest_shape_refuses_points_that_do_not_match_the_model() -> None:
    points = _bent_rod()
    model = mujoco.MjModel.from_xml_string(_rod_xml(points))
    with pytest.raises(SceneBuildError, match="not laid out"):
        make_rest_shape_straight(model, 0, points[::-1] * np.array([1.0, 3.0, 1.0]))


def test_limit_bend_opens_a_sharp_corner_to_the_bend_radius() -> None:
    corner = np.array([[0.0, 0.0, 0.0], [0.1, 0.0, 0.0], [0.1, 0.1, 0.0]])
    dense = np.concatenate([np.linspace(corner[0], corner[1], 50),
                            np.linspace(corner[1], corner[2], 50)[1:]])
    smoothed, width = limit_bend(dense, 0.03)
    assert width > 0
    assert float(np.min(bend_radii(smoothed))) >= 0.03
    np.testing.assert_allclose(smoothed[0], corner[0], atol=1e-9)
    np.testing.assert_allclose(smoothed[-1], corner[2], atol=1e-9)


def test_cable_kinds_carry_their_datasheet_geometry() -> None:
    fibre, dac = cable_kind("fibre"), cable_kind("dac")
    assert 2 * fibre.radius == pytest.approx(0.003)
    assert fibre.min_bend_radius == pytest.approx(0.03)
    assert 2 * dac.radius == pytest.approx(0.0065)
    assert dac.min_bend_radius > fibre.min_bend_radius
    assert set(CABLE_KINDS) == {"fibre", "dac"}
    with pytest.raises(SceneConfigError, match="cable kind must be one of"):
        cable_kind("coax")


def test_uniform_segments_when_asked() -> None:
    spec = generate_scene(SceneConfig(preset="small", segments=12), np.random.default_rng(3))
    assert {len(c.route.points_world) - 1 for c in spec.cables} == {12}


def test_rod_edges_are_short_near_the_port_axis_and_long_away_from_it() -> None:
    disc = Discretisation(edge_length=0.02, port_edge_length=0.005, port_zone_radius=0.04)
    # A 60 cm cable crossing the port axis (the z axis) 10 cm out, along x.
    line = np.stack([np.linspace(-0.3, 0.3, 601), np.zeros(601), np.full(601, 0.1)], axis=1)
    p = _graded_vertices(line, disc, np.zeros(3), np.array([0.0, 0.0, 1.0]))
    e = np.linalg.norm(np.diff(p, axis=0), axis=1)
    mid_x = np.abs(0.5 * (p[1:, 0] + p[:-1, 0]))
    assert np.max(e[mid_x < 0.04 - 0.02]) <= 1.05 * disc.port_edge_length
    assert np.min(e[mid_x > 0.04 + 0.04]) >= 0.95 * disc.edge_length
    # Graded: no edge more than 1.5 times its neighbour.
    assert np.max(e[1:] / e[:-1]) < 1.5 and np.max(e[:-1] / e[1:]) < 1.5
    assert float(np.sum(e)) == pytest.approx(0.6, abs=1e-3)


def test_scene_rods_are_graded_around_the_target_port() -> None:
    cfg = SceneConfig(preset="small").resolved()
    spec = generate_scene(cfg, np.random.default_rng(1000))
    port = spec.layout.port(spec.target_port)
    axis_o, axis_d = port.pose_world.translation, port.out_dir_world
    near = []
    for cable in spec.cables:
        p = cable.route.points_world
        e = np.linalg.norm(np.diff(p, axis=0), axis=1)
        mid = 0.5 * (p[1:] + p[:-1]) - axis_o
        dist = np.linalg.norm(mid - np.outer(mid @ axis_d, axis_d), axis=1)
        near += list(e[dist < cfg.port_zone_radius - 0.03])
    assert near and max(near) <= 1.1 * cfg.discretisation.port_edge_length


def test_discretisation_is_validated_with_the_field_named() -> None:
    with pytest.raises(SceneConfigError, match="port_edge_length"):
        SceneConfig(preset="small", port_edge_length=0.05, edge_length=0.01).resolved()
    with pytest.raises(SceneConfigError, match="segments"):
        Discretisation(segments=2).validate()


@pytest.mark.parametrize("seed", [1000, 1001])
def test_settled_cables_near_the_port_bend_no_tighter_than_the_bend_radius(seed: int) -> None:
    cfg = SceneConfig(preset="small").resolved()
    assert cfg.physics is not None
    spec = generate_scene(cfg, np.random.default_rng(seed))
    model, data = build(spec)
    settle(model, data, 1.5)
    for bend in cable_bends(spec, model, data):
        if bend.tightest_near_port is not None:
            assert bend.tightest_near_port >= cfg.physics.min_bend_radius, bend.cable.name
