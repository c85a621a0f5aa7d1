"""Shared pieces of the leaves: time limits, stall detection and value formatting."""

from __future__ import annotations

import math

import numpy as np

from bt_cable.robots.interface import Array, Fault

#: A motion may take this many times its nominal duration (distance / speed) ...
TIME_FACTOR = 1.5
#: ... plus this margin for acceleration and settling [s].
TIME_MARGIN = 2.0
#: A motion that gains less than its minimum progress for this long has stalled [s].
STALL_WINDOW = 1.0

#: A motion stalled by contact this close to its goal has done its job [m, rad].
GOAL_LENGTH_TOLERANCE = 0.002
GOAL_ANGLE_TOLERANCE = math.radians(2.0)


def time_limit(*durations: float) -> float:
    """Time allowed for an activation whose nominal durations [s] run one after another."""
    return TIME_FACTOR * sum(max(d, 0.0) for d in durations) + TIME_MARGIN


def duration(amount: float, speed: float) -> float:
    """Nominal time [s] to cover `amount` at `speed` (0 for a zero amount)."""
    if amount == 0.0:
        return 0.0
    return abs(amount) / speed if speed > 0.0 else math.inf


class StallMonitor:
    """Detects a motion that stops progressing.

    Progress must grow by at least `min_progress` within every `window` seconds of
    backend time, measured from the last time it did.
    """

    def __init__(self, now: float, progress: float, min_progress: float,
                 window: float = STALL_WINDOW) -> None:
        self.min_progress = min_progress
        self.window = window
        self._mark_time = now
        self._mark_progress = progress

    def stalled(self, now: float, progress: float) -> bool:
        """Record one measurement; True when no progress was made for `window` [s]."""
        if progress - self._mark_progress >= self.min_progress:
            self._mark_time, self._mark_progress = now, progress
            return False
        return now - self._mark_time >= self.window


def fault_evidence(fault: Fault) -> dict[str, float]:
    """A fault's evidence, with keys prefixed so they do not clash with the leaf's own."""
    return {f"fault_{k}": float(v) for k, v in fault.evidence.items()}


def wrench_evidence(wrench_tool: Array) -> dict[str, float]:
    """Axial and lateral force of a tool-frame wrench [N]."""
    w = np.asarray(wrench_tool, dtype=float)
    return {
        "force_z": float(w[2]),
        "force_lateral": float(np.hypot(w[0], w[1])),
    }


def cm(value: float) -> str:
    """A length [m] as text in centimetres."""
    return f"{value * 100.0:.1f} cm"


def mm(value: float) -> str:
    """A length [m] as text in millimetres."""
    return f"{value * 1000.0:.1f} mm"


def deg(value: float) -> str:
    """An angle [rad] as text in degrees."""
    return f"{math.degrees(value):.1f} deg"


def newton(value: float) -> str:
    """A force [N] as text."""
    return f"{value + 0.0:.1f} N" if abs(value) >= 0.05 else "0.0 N"


def seconds(value: float) -> str:
    """A duration [s] as text."""
    return f"{value:.1f} s"
