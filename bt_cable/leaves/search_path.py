"""Lateral sweep paths for the insertion Search: an expanding spiral and a raster, by arc length."""

from __future__ import annotations

import math

import numpy as np
import numpy.typing as npt

from bt_cable.errors import ParameterError

Array = npt.NDArray[np.float64]


class SweepPath:
    """A 2-D polyline [m] starting at the origin, sampled by arc length.

    Attributes:
        points: Nx2 vertices [m]; points[0] is (0, 0).
        length: Total arc length [m].
    """

    def __init__(self, points: Array) -> None:
        pts = np.asarray(points, dtype=float)
        if pts.ndim != 2 or pts.shape[1] != 2 or len(pts) < 2:
            raise ParameterError(f"a sweep path needs at least 2 points (Nx2), got {pts.shape}")
        seg = np.linalg.norm(np.diff(pts, axis=0), axis=1)
        keep = np.concatenate([[True], seg > 1e-12])
        self.points = pts[keep]
        seg = np.linalg.norm(np.diff(self.points, axis=0), axis=1)
        self._cumulative = np.concatenate([[0.0], np.cumsum(seg)])
        self.length = float(self._cumulative[-1])

    def _segment(self, s: float) -> tuple[int, float]:
        s = min(max(s, 0.0), self.length)
        i = int(np.searchsorted(self._cumulative, s, side="right") - 1)
        i = min(max(i, 0), len(self.points) - 2)
        seg = self._cumulative[i + 1] - self._cumulative[i]
        return i, (s - self._cumulative[i]) / seg if seg > 0 else 0.0

    def point_at(self, s: float) -> Array:
        """Position [m] after arc length `s` [m] (clamped to the path)."""
        i, f = self._segment(s)
        result: Array = self.points[i] + f * (self.points[i + 1] - self.points[i])
        return result

    def tangent_at(self, s: float) -> Array:
        """Unit direction of travel at arc length `s`."""
        i, _ = self._segment(s)
        d = self.points[i + 1] - self.points[i]
        result: Array = d / np.linalg.norm(d)
        return result


def spiral_path(step: float, radius: float, max_chord: float | None = None) -> SweepPath:
    """Archimedean spiral from the origin, `step` [m] between turns, out to `radius` [m]."""
    check_sweep(step, radius)
    chord = max_chord if max_chord is not None else step / 8.0
    b = step / (2.0 * math.pi)
    theta_end = radius / b
    thetas = [0.0]
    while thetas[-1] < theta_end:
        r = b * thetas[-1]
        # Angular increment keeping the chord below `chord` (and at most 10 degrees).
        d_theta = min(math.radians(10.0), chord / max(math.hypot(r, b), 1e-12))
        thetas.append(min(thetas[-1] + d_theta, theta_end))
    t = np.array(thetas)
    return SweepPath(np.column_stack([b * t * np.cos(t), b * t * np.sin(t)]))


def raster_path(step: float, radius: float) -> SweepPath:
    """Boustrophedon over the square [-radius, radius]^2, rows `step` [m] apart.

    Starts at the origin, goes to the (-radius, -radius) corner, then sweeps rows of
    increasing y in alternating x directions.
    """
    check_sweep(step, radius)
    rows = math.floor(2.0 * radius / step + 1e-9) + 1
    points: list[tuple[float, float]] = [(0.0, 0.0)]
    for k in range(rows):
        y = -radius + k * step
        xs = (-radius, radius) if k % 2 == 0 else (radius, -radius)
        points.extend([(xs[0], y), (xs[1], y)])
    return SweepPath(np.array(points))


def check_sweep(step: float, radius: float) -> None:
    """Raise ParameterError unless `step` [m] and `radius` [m] make a sweep that covers.

    A step wider than the swept width (2 x radius) would leave the middle unswept.
    """
    if not (step > 0.0 and radius > 0.0):
        raise ParameterError(f"sweep step and radius must be > 0, got {step * 1e3:g} mm and "
                             f"{radius * 1e3:g} mm")
    if step > 2.0 * radius:
        raise ParameterError(f"step {step * 1e3:g} mm exceeds the swept width 2 x radius = "
                             f"{2.0 * radius * 1e3:g} mm")
