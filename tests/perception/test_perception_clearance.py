"""Clearance region projection and occlusion fraction, against analytic cases."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_cable.perception.clearance import (
    Box,
    ClearanceError,
    attached_plug_mask,
    box_depth_map,
    box_silhouette_mask,
    clearance_region_corners,
    clearance_region_mask,
    occlusion_fraction,
    polygon_mask,
    project_points,
)
from bt_cable.robots.pose import Pose

F = 500.0
SHAPE = (240, 320)


def k_matrix(cx: float = 160.5, cy: float = 120.0) -> np.ndarray:
    return np.array([[F, 0.0, cx], [0.0, F, cy], [0.0, 0.0, 1.0]])


def facing_port(distance: float = 1.0) -> Pose:
    """A port on the optical axis, facing away from the camera (port z = camera z)."""
    return Pose.from_translation([0.0, 0.0, distance])


def test_fronto_parallel_region_covers_exactly_the_projected_rectangle() -> None:
    # 10 cm x 5 cm at 1 m with f = 500 px -> 50 x 25 px; edges fall between pixel centres.
    mask = clearance_region_mask(facing_port(), 0.10, 0.05, k_matrix(), Pose.identity(), SHAPE)
    assert mask.sum() == 50 * 25
    rows, cols = np.nonzero(mask)
    assert (cols.min(), cols.max()) == (136, 185)
    assert (rows.min(), rows.max()) == (108, 132)


def test_region_scales_inversely_with_distance() -> None:
    near = clearance_region_mask(facing_port(0.5), 0.10, 0.05, k_matrix(160.5, 120.5),
                                 Pose.identity(), SHAPE)
    assert near.sum() == 100 * 50


def test_camera_translation_shifts_the_region() -> None:
    camera = Pose.from_translation([0.02, 0.0, 0.0])  # camera 2 cm right: image moves left 10 px
    mask = clearance_region_mask(facing_port(), 0.10, 0.05, k_matrix(), camera, SHAPE)
    cols = np.nonzero(mask)[1]
    assert (cols.min(), cols.max()) == (126, 175)


def test_roll_of_the_camera_swaps_width_and_height() -> None:
    camera = Pose(np.eye(3), np.zeros(3)).rotated_local([0, 0, 1], math.pi / 2)
    mask = clearance_region_mask(facing_port(), 0.10, 0.05, k_matrix(160.0, 120.5), camera,
                                 SHAPE)
    rows, cols = np.nonzero(mask)
    assert cols.max() - cols.min() + 1 == 25
    assert rows.max() - rows.min() + 1 == 50


def test_tilted_port_is_foreshortened_to_the_analytic_area() -> None:
    tilt = math.radians(60.0)
    port = facing_port(1.0).rotated_local([0, 1, 0], tilt)  # width axis tilts away
    corners = project_points(clearance_region_corners(port, 0.10, 0.05), k_matrix(),
                             Pose.identity())
    x, y = corners[:, 0], corners[:, 1]
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    mask = clearance_region_mask(port, 0.10, 0.05, k_matrix(), Pose.identity(), SHAPE)
    perimeter = float(np.sum(np.linalg.norm(corners - np.roll(corners, -1, axis=0), axis=1)))
    assert abs(mask.sum() - area) <= perimeter / 2 + 4
    # about half the fronto-parallel width (cos 60 deg, with perspective)
    assert 0.4 * 1250 < mask.sum() < 0.6 * 1250


def test_partially_visible_region_is_clipped_to_the_image() -> None:
    port = Pose.from_translation([0.30, 0.0, 1.0])  # centre at u = 310.5, half-width 25 px
    mask = clearance_region_mask(port, 0.10, 0.05, k_matrix(), Pose.identity(), SHAPE)
    assert mask.sum() == (319 - 286 + 1) * 25


def test_region_off_screen_is_a_clear_error() -> None:
    port = Pose.from_translation([1.0, 0.0, 1.0])
    with pytest.raises(ClearanceError, match=r"outside the 320x240 image: u in \[635\.5, 685\.5\]"):
        clearance_region_mask(port, 0.10, 0.05, k_matrix(), Pose.identity(), SHAPE)


def test_region_behind_the_camera_is_a_clear_error() -> None:
    with pytest.raises(ClearanceError, match="behind the camera"):
        clearance_region_mask(facing_port(-1.0), 0.10, 0.05, k_matrix(), Pose.identity(), SHAPE)


def test_degenerate_region_and_intrinsics_are_rejected() -> None:
    with pytest.raises(ClearanceError, match="positive width and height"):
        clearance_region_mask(facing_port(), 0.0, 0.05, k_matrix(), Pose.identity(), SHAPE)
    with pytest.raises(ClearanceError, match="3x3 pinhole"):
        clearance_region_mask(facing_port(), 0.1, 0.05, np.eye(2), Pose.identity(), SHAPE)


def test_polygon_mask_includes_centres_on_the_border() -> None:
    square = np.array([[1.0, 1.0], [3.0, 1.0], [3.0, 3.0], [1.0, 3.0]])
    assert polygon_mask(square, (5, 5)).sum() == 9
    assert polygon_mask(square[::-1], (5, 5)).sum() == 9  # either winding


def test_occlusion_fraction_counts_cable_in_region_and_skips_ignored() -> None:
    region = np.zeros((10, 10), dtype=bool)
    region[2:6, 2:7] = True  # 20 pixels
    cable = np.zeros_like(region)
    cable[2, 2:7] = True  # 5 in the region
    cable[9, :] = True  # outside: does not count
    assert occlusion_fraction(cable, region) == pytest.approx(5 / 20)
    ignore = np.zeros_like(region)
    ignore[2, 2:4] = True
    assert occlusion_fraction(cable, region, ignore) == pytest.approx(3 / 20)
    assert occlusion_fraction(cable, region, region) == 0.0  # everything ignored -> clear
    assert occlusion_fraction(cable.astype(np.uint8), region) == pytest.approx(0.25)


def test_occlusion_fraction_edge_cases_raise() -> None:
    region = np.ones((4, 4), dtype=bool)
    with pytest.raises(ClearanceError, match="empty"):
        occlusion_fraction(np.zeros((4, 4), bool), np.zeros((4, 4), bool))
    with pytest.raises(ClearanceError, match=r"cable_mask is \(4, 5\)"):
        occlusion_fraction(np.zeros((4, 5), bool), region)
    with pytest.raises(ClearanceError, match="ignore_mask"):
        occlusion_fraction(region, region, np.zeros((3, 3), bool))
    with pytest.raises(ClearanceError, match="2-D"):
        occlusion_fraction(np.zeros(16, bool), region)
    with pytest.raises(ClearanceError, match="dtype float"):
        occlusion_fraction(np.zeros((4, 4)), region)


def test_box_silhouette_and_depth_of_a_box_facing_the_camera() -> None:
    # A 10 x 5 x 20 cm box whose near face is 1 m away: the near face projects to 50 x 25
    # px, the far face (1.2 m) to less, so the silhouette is the near face.
    box = Box((-0.05, -0.025, 0.0), (0.05, 0.025, 0.2))
    sil = box_silhouette_mask(facing_port(), [box], k_matrix(), Pose.identity(), SHAPE)
    assert sil.sum() == 50 * 25
    depth = box_depth_map(facing_port(), [box], k_matrix(), Pose.identity(), SHAPE)
    assert np.all(np.isinf(depth[~sil]))
    np.testing.assert_allclose(depth[sil], 1.0)  # along the optical axis, not the ray


def test_box_seen_from_the_side_shows_its_side_at_the_analytic_depth() -> None:
    # Camera 0.5 m left of a long box on the optical axis' parallel: pixels on the box's
    # left side face (x = -0.01) lie at depth z along the side.
    box = Box((-0.01, -0.01, 1.0), (0.01, 0.01, 1.5))
    camera = Pose.from_translation([-0.3, 0.0, 0.0])
    depth = box_depth_map(Pose.identity(), [box], k_matrix(), camera, SHAPE)
    hit = np.isfinite(depth)
    assert hit.any()
    rows, cols = np.nonzero(hit)
    u = cols.astype(float)
    # A side-face pixel: its ray x(t) = -0.3 + t (u - cx) / F reaches -0.01 at t = depth.
    side = depth[rows, cols] > 1.0 + 1e-9
    assert side.sum() > 10
    t_side = 0.29 * F / (u[side] - 160.5)
    np.testing.assert_allclose(depth[rows[side], cols[side]], t_side, rtol=1e-9)


def test_a_box_reaching_behind_the_camera_is_cut_at_the_near_plane() -> None:
    box = Box((-0.01, -0.01, -1.0), (0.01, 0.01, 1.0))  # the camera sits inside it
    sil = box_silhouette_mask(Pose.identity(), [box], k_matrix(), Pose.identity(), SHAPE)
    assert sil.all()  # seen from inside, it fills the image
    assert np.all(box_depth_map(Pose.identity(), [box], k_matrix(), Pose.identity(),
                                SHAPE) == 0.0)
    behind = Box((-0.01, -0.01, -1.0), (0.01, 0.01, -0.5))
    assert not box_silhouette_mask(Pose.identity(), [behind], k_matrix(), Pose.identity(),
                                   SHAPE).any()


def test_attached_plug_mask_keeps_what_lies_in_front_of_the_plug() -> None:
    plug = np.array([[1.0, 1.0, 1.0, np.inf]])
    measured = np.array([[1.0, 0.9, 0.0, 1.0]])  # the plug, a cable 10 cm in front, no
    mask = attached_plug_mask(measured, plug, 0.005)  # reading, and off the plug
    assert mask.tolist() == [[True, False, False, False]]
    assert attached_plug_mask(np.array([[0.996]]), np.array([[1.0]]), 0.005).all()
    with pytest.raises(ClearanceError, match="equal 2-D shapes"):
        attached_plug_mask(np.zeros((2, 2)), np.zeros((2, 3)), 0.005)
    with pytest.raises(ClearanceError, match="lo < hi"):
        Box((0.0, 0.0, 0.0), (1.0, 0.0, 1.0))
