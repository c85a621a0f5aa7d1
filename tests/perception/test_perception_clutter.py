"""AssessClutter's measurement on synthetic masks whose cables have a known direction and place."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_cable.leaves.assess import AssessClutter, choose_direction, plan_from
from bt_cable.perception.clutter import (
    ClutterError,
    ClutterGeometry,
    assess_clutter,
    wrap_half_turn,
)
from bt_cable.robots.pose import Pose

ROWS, COLS = 240, 320
FOCAL = (ROWS / 2) / math.tan(math.radians(29.0))  # 58 deg vertical field of view
K = np.array([[FOCAL, 0.0, (COLS - 1) / 2], [0.0, FOCAL, (ROWS - 1) / 2], [0.0, 0.0, 1.0]])
PORT = Pose.identity()
#: On the port axis 15 cm before the face, looking at it (camera x right, y down = port's).
CAMERA = Pose.from_translation([0.0, 0.0, -0.15])
LAYER = 0.075  # the cables are drawn 7.5 cm before the face
PX = LAYER / FOCAL  # one pixel at the cable layer [m]


def cable_mask(angle_deg: float, offset: tuple[float, float] = (0.0, 0.0),
               width: float = 0.003, count: int = 1, pitch: float = 0.006) -> np.ndarray:
    """Straight cables `width` wide at the layer, at `angle_deg` from port x towards y,
    the middle one through `offset` (port x, y) [m], `count` of them `pitch` apart."""
    vv, uu = np.mgrid[0:ROWS, 0:COLS].astype(float)
    x = (uu - K[0, 2]) * PX - offset[0]
    y = (vv - K[1, 2]) * PX - offset[1]
    t = math.radians(angle_deg)
    across = -x * math.sin(t) + y * math.cos(t)
    mask = np.zeros((ROWS, COLS), dtype=bool)
    for k in range(count):
        centre = (k - (count - 1) / 2) * pitch
        mask |= np.abs(across - centre) < width / 2
    return mask


def assess(mask: np.ndarray, depth: np.ndarray | None = None, ignore: np.ndarray | None = None):
    return assess_clutter(mask, ignore, depth, K, CAMERA, PORT, ClutterGeometry(layer=LAYER))


def plan(mask: np.ndarray):
    return plan_from(assess(mask), AssessClutter.parse_params({}))


@pytest.mark.parametrize("angle", [0.0, 20.0, 45.0, 70.0, 90.0, -30.0])
def test_the_cable_direction_is_measured(angle: float) -> None:
    a = assess(cable_mask(angle, count=3))
    assert math.degrees(abs(wrap_half_turn(a.cable_angle - math.radians(angle)))) < 2.0
    assert a.coherence > 0.9


def test_parallel_cables_filling_the_window_give_their_direction_not_the_windows() -> None:
    # Seven vertical cables side by side: the blob is wider than tall, the cables are not
    # (a principal-component fit of the pixels would say "along x").
    a = assess(cable_mask(90.0, count=7, pitch=0.005))
    assert math.degrees(abs(wrap_half_turn(a.cable_angle - math.pi / 2))) < 2.0


def test_crossing_cables_have_a_low_coherence() -> None:
    a = assess(cable_mask(0.0) | cable_mask(90.0))
    assert a.coherence < 0.3


def test_the_centroid_is_where_the_cable_is() -> None:
    a = assess(cable_mask(0.0, offset=(0.0, 0.002)))
    assert a.centroid_y == pytest.approx(0.002, abs=0.3e-3)
    assert a.centroid_x == pytest.approx(0.0, abs=0.3e-3)
    # 3 mm of the region's 0.75 cm half height at the layer (the view cone halves it).
    assert 0.2 < a.occlusion < 0.5


def test_depth_places_the_cables_and_measures_their_distance_from_the_face() -> None:
    mask = cable_mask(0.0, offset=(0.0, 0.002))
    depth = np.full((ROWS, COLS), 0.15 - 0.08, dtype=np.float32)  # 8 cm before the face
    a = assess(mask, depth=depth)
    assert a.cable_distance == pytest.approx(0.08, abs=1e-6)
    assert a.nearest_cable == pytest.approx(0.08, abs=1e-6)
    # Drawn at 7.5 cm and seen at 8 cm: farther from the camera, so larger in the port plane.
    assert a.centroid_y == pytest.approx(0.002 * 0.07 / 0.075, abs=0.3e-3)
    assert math.isnan(assess(mask).cable_distance)


def test_free_space_is_measured_beyond_each_edge() -> None:
    # The bands lie beyond the region as the camera sees it: at the cable layer, 7.5 cm
    # before the face and the camera 15 cm, the region's 7.5 mm half height is 3.75 mm.
    # A cable 3.8-7.8 mm below the axis there is in the band below, not in the region.
    a = assess(cable_mask(0.0, offset=(0.0, 0.0058), width=0.004))
    assert a.occlusion == 0.0
    assert a.free["up"] == 1.0 and a.free["down"] < 0.5
    assert a.free["left"] == 1.0 and a.free["right"] == 1.0
    # One through the region crosses the bands left and right of it as well.
    a = assess(cable_mask(0.0, offset=(0.0, 0.003), width=0.004))
    assert a.free["left"] < 1.0 and a.free["right"] < 1.0 and a.free["up"] == 1.0


def test_the_ignored_cable_does_not_count() -> None:
    mask = cable_mask(0.0)
    a = assess(mask, ignore=mask)
    assert a.occlusion == 0.0 and a.coherence == 0.0 and a.centroid_y == 0.0


def test_sideways_cables_are_combed_down_and_opened_up_and_down() -> None:
    out = plan(cable_mask(0.0, offset=(0.0, 0.002)))
    assert out["across"] == "down"  # across them; they lean down (both sides as free)
    assert out["open_roll"] == pytest.approx(math.pi / 2)  # the opening along port y
    # The cable's upper edge is 0.5 mm below the axis: nothing of the region above it,
    # so the comb starts the 3 mm margin above the axis.
    assert out["start_lateral"] == 0.0 and out["start_vertical"] == pytest.approx(-0.003)
    assert out["comb_length"] == pytest.approx(0.003)
    # Gap 2 x (7.5 + 3) mm = 21 mm from a 25 mm crank: asin(0.42).
    assert out["open_angle"] == pytest.approx(math.asin(0.021 / 0.05))


def test_hanging_cables_are_combed_sideways_and_opened_sideways() -> None:
    out = plan(cable_mask(90.0, offset=(-0.004, 0.0)))
    assert out["across"] == "left"  # the cable leans left of the port
    assert out["open_roll"] == pytest.approx(0.0, abs=math.radians(2))
    # Starts right of the region's cable points by the margin, ends on the axis.
    assert out["start_lateral"] > 0.0 and out["start_vertical"] == 0.0
    assert out["comb_length"] == pytest.approx(out["start_lateral"])
    assert out["open_angle"] == pytest.approx(math.asin(2 * (0.015 + 0.003) / 0.05), abs=0.03)


def test_free_space_wins_over_the_lean() -> None:
    # Sideways cables leaning up, but the band below is free and the one above is not.
    mask = cable_mask(0.0, offset=(0.0, -0.002)) | cable_mask(0.0, offset=(0.0, -0.006),
                                                              width=0.004)
    a = assess(mask)
    assert a.centroid_y < 0 and a.free["down"] - a.free["up"] > 0.1
    assert choose_direction(a, 0.10) == "down"


def test_the_start_is_bounded() -> None:
    # Cables all over the region: the comb starts beyond the farthest (3.7 mm above the
    # axis at the layer) by the margin, but never beyond max_start.
    mask = cable_mask(0.0, count=5, pitch=0.004)
    params = AssessClutter.parse_params({})
    assert -plan_from(assess(mask), params)["start_vertical"] == pytest.approx(0.0067, abs=3e-4)
    bounded = plan_from(assess(mask), {**params, "max_start": 0.005})
    assert -bounded["start_vertical"] == pytest.approx(0.005)


def test_a_region_outside_the_image_is_an_error() -> None:
    away = Pose.from_translation([0.5, 0.0, -0.15])
    with pytest.raises(ClutterError):
        assess_clutter(cable_mask(0.0), None, None, K, away, PORT, ClutterGeometry())


def test_the_prongs_aim_at_the_cables_depth_and_the_tips_keep_off_the_face() -> None:
    params = AssessClutter.parse_params({})
    mask = cable_mask(0.0, offset=(0.0, 0.002))
    depth = np.full((ROWS, COLS), 0.15 - 0.08, dtype=np.float32)  # cables 8 cm out
    out = plan_from(assess(mask, depth=depth), params)
    assert out["aim_distance"] == pytest.approx(0.08, abs=1e-6)
    # 2.5 cm past the aim would put the tips 5.7 cm out; they stop at 6.8 cm.
    past = (0.08 - 0.068) / math.cos(math.radians(25.0))
    assert out["insert_depth"] == pytest.approx(0.07 + past, abs=1e-6)
    # Without depth: the fixed policies' aim (9 cm); their 9.5 cm insertion ends the
    # tips 6.73 cm out, here they stop at 6.8 cm.
    flat = plan_from(assess(mask), params)
    assert flat["aim_distance"] == pytest.approx(0.09)
    assert flat["insert_depth"] == pytest.approx(0.07 + 0.022 / math.cos(math.radians(25.0)))
