"""Sweep paths of Search: geometry and arc-length sampling."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_cable.errors import ParameterError
from bt_cable.leaves.search_path import SweepPath, raster_path, spiral_path


def test_spiral_expands_by_one_step_per_turn() -> None:
    path = spiral_path(step=0.5e-3, radius=3e-3)
    r = np.linalg.norm(path.points, axis=1)
    assert r[0] == 0.0 and r[-1] == pytest.approx(3e-3)
    assert np.all(np.diff(r) >= -1e-12)
    # Archimedean spiral length ~ pi R^2 / step
    assert path.length == pytest.approx(math.pi * 3e-3**2 / 0.5e-3, rel=0.05)
    # chords are short: the sweep never skips more than a fraction of a step
    assert np.max(np.linalg.norm(np.diff(path.points, axis=0), axis=1)) <= 1.05 * 0.5e-3 / 8


def test_raster_covers_the_square_row_by_row() -> None:
    path = raster_path(step=1e-3, radius=2e-3)
    ys = sorted(set(np.round(path.points[1:, 1], 9)))
    assert ys == pytest.approx([-2e-3, -1e-3, 0.0, 1e-3, 2e-3])
    assert np.max(np.abs(path.points)) == pytest.approx(2e-3)
    assert path.length == pytest.approx(math.hypot(2e-3, 2e-3) + 5 * 4e-3 + 4 * 1e-3)


def test_sampling_by_arc_length() -> None:
    path = SweepPath(np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]))
    assert path.length == 2.0
    np.testing.assert_allclose(path.point_at(1.5), [1.0, 0.5])
    np.testing.assert_allclose(path.tangent_at(1.5), [0.0, 1.0])
    np.testing.assert_allclose(path.point_at(5.0), [1.0, 1.0])  # clamped


def test_bad_paths_are_rejected() -> None:
    with pytest.raises(ParameterError, match="must be > 0"):
        spiral_path(0.0, 1e-3)
    with pytest.raises(ParameterError, match="exceeds the swept width"):
        raster_path(5e-3, 1e-3)
    with pytest.raises(ParameterError, match="at least 2 points"):
        SweepPath(np.zeros((1, 2)))
