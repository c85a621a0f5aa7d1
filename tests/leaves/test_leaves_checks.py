"""IsPortClear over scripted camera masks."""

from __future__ import annotations

import numpy as np
import pytest
from fake_cell import FakeCell, run_leaf

from bt_cable.leaf import Status
from bt_cable.leaves import IsPortClear, ViewPort


@pytest.fixture
def viewing(cell: FakeCell, make) -> FakeCell:
    assert run_leaf(make(ViewPort, distance="15 cm"), cell) == Status.SUCCESS
    return cell


def region_of(cell: FakeCell, make) -> np.ndarray:
    leaf = make(IsPortClear)
    leaf.tick_once()
    assert leaf.last_region_mask is not None
    return leaf.last_region_mask


def cover(region: np.ndarray, fraction: float) -> np.ndarray:
    """A cable mask covering `fraction` of the region's pixels (first rows first)."""
    mask = np.zeros_like(region)
    rows, cols = np.nonzero(region)
    n = round(fraction * len(rows))
    mask[rows[:n], cols[:n]] = True
    return mask


def test_empty_scene_is_clear_and_keeps_frame_and_region(viewing: FakeCell, make) -> None:
    leaf = make(IsPortClear)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert leaf.last_frame is not None and leaf.last_frame.timestamp == viewing.clock.now()
    region = leaf.last_region_mask
    # The default 3 cm x 1.5 cm at 15 cm with f = 300 px: 60 x 30 px
    assert region.sum() == pytest.approx(60 * 30, rel=0.05)
    assert leaf.outcome.evidence["occlusion"] == 0.0


def test_cables_above_threshold_fail_with_the_fraction(viewing: FakeCell, make) -> None:
    region = region_of(viewing, make)
    viewing.camera.cable_mask = cover(region, 0.05)
    leaf = make(IsPortClear, threshold="1 %")
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    ev = leaf.outcome.evidence
    assert ev["occlusion"] == pytest.approx(0.05, abs=1e-3)
    assert ev["threshold"] == pytest.approx(0.01)
    assert leaf.outcome.reason.startswith("port not clear: occlusion 5.00% of")


def test_threshold_is_strict(viewing: FakeCell, make) -> None:
    region = region_of(viewing, make)
    viewing.camera.cable_mask = cover(region, 0.02)
    frac = float((viewing.camera.cable_mask & region).sum() / region.sum())
    below, at = make(IsPortClear, threshold=frac + 1e-6), make(IsPortClear, threshold=frac)
    below.tick_once()
    at.tick_once()
    assert (below.status, at.status) == (Status.SUCCESS, Status.FAILURE)


def test_ignore_mask_discounts_the_ports_own_cable(viewing: FakeCell, make) -> None:
    region = region_of(viewing, make)
    viewing.camera.cable_mask = cover(region, 0.3)
    viewing.camera.ignore_mask = viewing.camera.cable_mask.copy()
    leaf = make(IsPortClear)
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS


def test_region_out_of_view_fails_with_the_reason(cell: FakeCell, make) -> None:
    cell.gripper_arm.set_pose(cell.port_pose.translated_local([0.5, 0.0, -0.3]))
    leaf = make(IsPortClear)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason.startswith(
        "IsPortClear cannot evaluate the clearance region: clearance region projects outside")
    assert leaf.last_frame is not None and leaf.last_region_mask is None


def test_camera_failure(viewing: FakeCell, make) -> None:
    viewing.camera.fail_with = "USB reset"
    leaf = make(IsPortClear)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "IsPortClear: camera capture failed: USB reset"


def test_each_activation_captures_a_new_frame(viewing: FakeCell, make) -> None:
    region = region_of(viewing, make)
    viewing.camera.queue = [cover(region, 0.5), np.zeros_like(region)]
    leaf = make(IsPortClear)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
