"""One trial: clearance before, the tree run on a cell, clearance after, and result.json."""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import py_trees

from bt_cable.leaves.checks import IsPortClear
from bt_cable.perception.clearance import (
    DEFAULT_REGION_HEIGHT,
    DEFAULT_REGION_WIDTH,
    DEFAULT_THRESHOLD,
)
from bt_cable.recording.recorder import Recorder
from bt_cable.recording.run_folder import write_atomic
from bt_cable.robots.interface import Cell, ClearanceMeasurement, ClearanceProbe
from bt_cable.runner import DEFAULT_BUDGET_S, Runner, RunRecord

log = logging.getLogger(__name__)

RESULT_FILE = "result.json"


@dataclass(frozen=True)
class ClearanceSettings:
    """How a trial judges clearance (paper V-B).

    Attributes:
        region_width: Clearance region width along port x [m].
        region_height: Clearance region height along port y [m].
        threshold: Occlusion threshold o_th: cleared below this fraction.
    """

    region_width: float = DEFAULT_REGION_WIDTH
    region_height: float = DEFAULT_REGION_HEIGHT
    threshold: float = DEFAULT_THRESHOLD


@dataclass(frozen=True)
class ClearanceResult:
    """Occlusion of the clearance region before and after the tree ran.

    Attributes:
        before: Occlusion fraction before the first tick [0..1] (evaluation camera).
        after: Occlusion fraction after the last tick [0..1] (evaluation camera).
        settings: Region and threshold used.
        in_tree: The tree's own last clearance check (the wrist camera), or None when the
            tree has no IsPortClear or it never measured.
    """

    before: float
    after: float
    settings: ClearanceSettings
    in_tree: InTreeClearance | None = None

    @property
    def cleared(self) -> bool:
        """True when the region is clear (occlusion below o_th) after the run."""
        return self.after < self.settings.threshold

    def to_dict(self) -> dict[str, Any]:
        return {"before": self.before, "after": self.after, "cleared": self.cleared,
                "cleared_before": self.before < self.settings.threshold,
                "threshold": self.settings.threshold,
                "region_width": self.settings.region_width,
                "region_height": self.settings.region_height,
                "in_tree": self.in_tree.to_dict() if self.in_tree is not None else None}


@dataclass(frozen=True)
class InTreeClearance:
    """The last clearance measurement a tree made itself (its latest IsPortClear).

    Attributes:
        occlusion: Occluded fraction of the region in the wrist camera [0..1].
        threshold: That leaf's o_th [0..1].
        time: Backend time of the frame [s].
        path: Tree path of the leaf.
    """

    occlusion: float
    threshold: float
    time: float
    path: str

    @property
    def cleared(self) -> bool:
        """True when that check found the port clear."""
        return self.occlusion < self.threshold

    def to_dict(self) -> dict[str, Any]:
        return {"occlusion": self.occlusion, "threshold": self.threshold,
                "cleared": self.cleared, "time": self.time, "path": self.path}


def last_in_tree_clearance(root: py_trees.behaviour.Behaviour) -> InTreeClearance | None:
    """The most recent measurement of any IsPortClear in the tree under `root`, or None."""
    latest: InTreeClearance | None = None
    for node in root.iterate():
        if not isinstance(node, IsPortClear) or node.last_occlusion is None \
                or node.last_frame is None:
            continue
        if latest is None or node.last_frame.timestamp > latest.time:
            latest = InTreeClearance(occlusion=node.last_occlusion,
                                     threshold=float(node.params["threshold"]),
                                     time=node.last_frame.timestamp, path=node.node_path)
    return latest


@dataclass
class TrialResult:
    """Everything one trial produced.

    Attributes:
        record: The runner's record (outcome, attribution, per-node outcomes).
        clearance: Before/after clearance, or None when the cell cannot measure it.
        backend: What the backend reports about itself (seed, scene parameters).
    """

    record: RunRecord
    clearance: ClearanceResult | None
    backend: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        return {
            "outcome": self.record.outcome,
            "reason": self.record.reason,
            "sim_time": self.record.duration_s,
            "wall_time": self.record.wall_s,
            "ticks": self.record.ticks,
            "clearance": self.clearance.to_dict() if self.clearance is not None else None,
            "failed_leaf": _failed_leaf(self.record),
            "backend": self.backend,
        }


def _failed_leaf(record: RunRecord) -> dict[str, Any] | None:
    failure = record.attribution.failure
    if failure is None:
        return None
    return {"path": failure.path, "node_type": failure.node_type, "reason": failure.reason}


def run_trial(root: py_trees.behaviour.Behaviour, cell: Cell, *,
              folder: Path | None = None, recorder: Recorder | None = None,
              tick_rate_hz: float = 50.0, budget_s: float = DEFAULT_BUDGET_S,
              clearance: ClearanceSettings | None = None,
              operator: Any = None) -> TrialResult:
    """Run a built tree once on a cell, measuring clearance before and after.

    Args:
        root: The built tree.
        cell: The backend's cell (already created; not closed here).
        folder: Run folder for result.json and the before/after images, or None.
        recorder: Recorder of the run (tick log, snapshots, progress).
        tick_rate_hz: Tick rate [Hz].
        budget_s: Budget on the backend clock [s].
        clearance: Region and threshold; the defaults of perception.clearance if None.
        operator: Operator for escalation leaves.

    Returns:
        The trial's result; also written to `folder/result.json` when a folder is given.
    """
    settings = clearance or ClearanceSettings()
    probe = cell if isinstance(cell, ClearanceProbe) else None
    before = _measure(probe, settings)
    if before is not None:
        log.info("clearance before the run: %.2f%% of the region occluded", 100 * before.occlusion)
    if folder is not None and before is not None:
        save_clearance_images(folder, "before", before)
    record = Runner(root, cell, tick_rate_hz=tick_rate_hz, budget_s=budget_s,
                    recorder=recorder, operator=operator).run()
    after = _measure(probe, settings) if cell.health() is None else None
    if after is not None:
        log.info("clearance after the run: %.2f%% of the region occluded", 100 * after.occlusion)
    elif before is not None:
        log.info("clearance after the run not measured: the cell reports %s", cell.health())
    if folder is not None and after is not None:
        save_clearance_images(folder, "after", after)
    result = TrialResult(
        record=record,
        clearance=(ClearanceResult(before.occlusion, after.occlusion, settings,
                                   last_in_tree_clearance(root))
                   if before is not None and after is not None else None),
        backend=cell.describe())
    if folder is not None:
        write_atomic(folder / RESULT_FILE, json.dumps(result.to_dict(), indent=2) + "\n",
                     durable=True)
    return result


def _measure(probe: ClearanceProbe | None,
             settings: ClearanceSettings) -> ClearanceMeasurement | None:
    if probe is None:
        return None
    return probe.measure_clearance(region_width=settings.region_width,
                                   region_height=settings.region_height)


def save_clearance_images(folder: Path, stage: str, measurement: ClearanceMeasurement) -> None:
    """Write the RGB image, the cable mask and an overlay of the region for one stage.

    Files: `clearance_<stage>_rgb.png`, `clearance_<stage>_mask.png` (white: counted
    cable pixels) and `clearance_<stage>_overlay.png` (region outlined in red, counted
    cable pixels tinted).
    """
    frame = measurement.frame
    counted = frame.cable_mask.copy()
    if frame.ignore_mask is not None:
        counted &= ~frame.ignore_mask
    bgr = np.ascontiguousarray(frame.rgb[:, :, ::-1])
    overlay = bgr.copy()
    overlay[counted] = (0.5 * overlay[counted] + [0, 90, 127]).astype(np.uint8)
    contours, _ = cv2.findContours(measurement.region_mask.astype(np.uint8), cv2.RETR_EXTERNAL,
                                   cv2.CHAIN_APPROX_SIMPLE)
    cv2.drawContours(overlay, contours, -1, (0, 0, 255), 1)
    for name, image in (("rgb", bgr), ("mask", counted.astype(np.uint8) * 255),
                        ("overlay", overlay)):
        ok, data = cv2.imencode(".png", image)
        if ok:
            write_atomic(folder / f"clearance_{stage}_{name}.png", data.tobytes())
