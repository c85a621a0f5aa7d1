"""AssessClutter: measure the clutter around the port and turn it into primitive parameters.

The measurement is `perception.clutter.assess_clutter` on one camera frame (the sim's
segmentation and depth, or perception/segmentation.py's mask on hardware). The mapping
from what was measured to the next primitives' parameters is here, each step with its
geometric reason (docs/adaptive.md says the same with the numbers):

* **Comb axis**: across the cables, so that the tool crosses them instead of dragging
  them along (paper IV-B 3). Comb moves along port x or y only, so the axis is the one
  of the two closer to the cables' normal.
* **Comb direction**: towards the side of that axis with more free space beyond the
  region (the cables need somewhere to go); when both sides are about as free (within
  `free_margin`), towards the side the region's cables already lean to (their centroid:
  the shorter way out); when they do not lean, down (cables pushed down stay there under
  their own weight; pushed up, they fall back).
* **Start offset and length**: the comb starts beyond the farthest cable of the region
  on the upstream side, by a cable radius plus a prong-tip radius (`start_margin`), so
  that it carries every one of them, but no farther out than `max_start` (vertical:
  below the row above's boots; sideways: `max_start_lateral`); it ends on the port axis,
  so that the Open straddles the port. `comb_min_travel` is the length less a cable
  radius: held back within a cable radius of the axis, the Open still straddles.
* **Rotation**: the prongs open along tool x, which before any Rotate lies along port x;
  the Rotate turns it onto the cables' normal, so that the Open pushes across them
  (paper IV-B 2).
* **Where the prongs go in**: the tool comes in tilted (`tilt` about port y), so the
  prongs cross the port axis at one depth only, the aim point, and are farther from the
  face left of it and nearer right of it (2.1 cm of depth per cm sideways at 25 deg).
  The aim point is put at the measured depth of the region's cables (the median
  distance before the face), so that the prongs meet those cables where they cross the
  region instead of passing in front of them; without depth, `default_aim`. The tips go
  `tip_past_aim` beyond the aim point along the tool axis (behind the cables), but stop
  `tip_min_distance` before the face (Insert's face clearance plus a margin).
* **Opening**: wide enough that each prong ends beyond the region's edge along the
  opening axis plus a cable diameter: the region's extent at the face is used (the view
  cone narrows towards the camera, so a cable outside that prism is outside the region
  at every depth); gap = 2 x crank x sin(angle).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from bt_cable.data import Output
from bt_cable.errors import BtCableError
from bt_cable.leaf import Leaf, Status
from bt_cable.leaves.prongs import MAX_OPENING
from bt_cable.params import ANGLE, FRACTION, LENGTH, Param
from bt_cable.perception.clearance import DEFAULT_REGION_HEIGHT, DEFAULT_REGION_WIDTH
from bt_cable.perception.clutter import (
    OPPOSITE,
    SIDES,
    ClutterAssessment,
    ClutterGeometry,
    assess_clutter,
    wrap_half_turn,
)
from bt_cable.registry import register_node
from bt_cable.robots.interface import CameraFrame

DIRECTIONS = ("left", "right", "up", "down")
#: Smallest Comb the Comb leaf takes [m].
MIN_COMB = 0.002
#: Smallest Open the Open leaf takes [rad].
MIN_OPEN = math.radians(2.0)


def choose_direction(a: ClutterAssessment, free_margin: float) -> str:
    """The comb direction (left/right/up/down) for an assessment (see the module doc)."""
    vertical = abs(a.cable_angle) <= math.pi / 4  # cables along x: comb along y
    first, second = ("up", "down") if vertical else ("left", "right")
    difference = a.free[second] - a.free[first]
    if abs(difference) > free_margin:
        return second if difference > 0 else first
    lean = a.centroid_y if vertical else a.centroid_x
    if abs(lean) > 1e-3:
        return second if lean > 0 else first
    return "down" if vertical else (second if difference >= 0 else first)


@register_node("AssessClutter")
class AssessClutter(Leaf):
    """Measure the clutter around the port in one frame and choose the next comb and open.

    Captures one frame of the wrist camera and measures, in and around the clearance
    region: the occlusion, the cables' dominant direction (structure tensor of the mask),
    where the region's cable points are (centroid, reach towards each side), the free
    space beyond each edge and, with depth, how far the cables are from the face. From
    these it derives the Comb's direction, start offset and length, the Rotate that turns
    the prongs' opening across the cables, and the Open angle (reasons in the module doc
    and docs/adaptive.md). Succeeds on its first tick, writing them all as outputs; fails
    only when the frame cannot be captured or the region is not in it.
    """

    PARAMS = (
        Param("region_width", unit=LENGTH, default=DEFAULT_REGION_WIDTH, min=1e-3, max=0.2,
              doc="clearance region along port x [m]"),
        Param("region_height", unit=LENGTH, default=DEFAULT_REGION_HEIGHT, min=1e-3, max=0.2,
              doc="clearance region along port y [m]"),
        Param("surround", unit=LENGTH, default=0.015, min=0.0, max=0.1,
              doc="margin around the region in which the cables' direction is taken [m]"),
        Param("band", unit=LENGTH, default=0.010, min=1e-3, max=0.05,
              doc="width of the band beyond each region edge whose free space is measured [m]"),
        Param("layer", unit=LENGTH, default=0.075, min=0.0, max=0.3,
              doc="distance before the face where pixels without depth are placed (the cable "
                  "layer) [m]"),
        Param("start_margin", unit=LENGTH, default=0.003, min=0.0, max=0.02,
              doc="the comb starts this far beyond the farthest region cable (a cable radius "
                  "plus a prong-tip radius) [m]"),
        Param("max_start", unit=LENGTH, default=0.008, min=MIN_COMB, max=0.05,
              doc="farthest start above or below the port axis (below the row above's boots) [m]"),
        Param("max_start_lateral", unit=LENGTH, default=0.025, min=MIN_COMB, max=0.1,
              doc="farthest start left or right of the port axis [m]"),
        Param("cable_diameter", unit=LENGTH, default=0.003, min=0.0, max=0.02,
              doc="the cables' diameter [m]"),
        Param("crank", unit=LENGTH, default=0.025, min=1e-3, max=0.1,
              doc="chopstick crank: each prong moves crank x sin(angle) sideways [m]"),
        Param("free_margin", unit=FRACTION, default=0.10, min=0.0, max=1.0,
              doc="free-space difference below which the sides count as equal"),
        Param("tilt", unit=ANGLE, default=math.radians(25.0), min=math.radians(-60.0),
              max=math.radians(60.0),
              doc="the tool's tilt about port y, as MoveToPort's `tilt` [rad]"),
        Param("standoff", unit=LENGTH, default=0.07, min=0.0, max=0.5,
              doc="MoveToPort's standoff: tips before the aim point [m]"),
        Param("tip_past_aim", unit=LENGTH, default=0.025, min=0.0, max=0.1,
              doc="how far the tips go past the aim point along the tool axis [m]"),
        Param("tip_min_distance", unit=LENGTH, default=0.068, min=0.0, max=0.3,
              doc="nearest the tips come to the face [m] (Insert's face_clearance and a margin)"),
        Param("default_aim", unit=LENGTH, default=0.09, min=0.0, max=0.3,
              doc="aim point before the face when the frame has no depth [m]"),
    )
    OUTPUTS = (
        Output("occlusion", unit=FRACTION, doc="cable fraction of the clearance region [1]"),
        Output("cable_angle", unit=ANGLE,
               doc="dominant cable direction in the port plane from port x towards y, in (-90, "
                   "90] deg [rad]"),
        Output("coherence", unit=FRACTION,
               doc="how dominant that direction is (0 none, 1 all parallel) [1]"),
        Output("centroid_x", unit=LENGTH, doc="mean port x of the region's cable points [m]"),
        Output("centroid_y", unit=LENGTH,
               doc="mean port y (down) of the region's cable points [m]"),
        Output("free_side", choices=DIRECTIONS,
               doc="the freer side of the region along the comb axis"),
        Output("cable_distance", unit=LENGTH,
               doc="median distance of the region's cables before the face [m] (NaN without "
                   "depth)"),
        Output("across", choices=DIRECTIONS,
               doc="comb direction: across the cables, through the region"),
        Output("aim_distance", unit=LENGTH,
               doc="MoveToPort aim point: the cables' depth before the face [m]"),
        Output("insert_depth", unit=LENGTH,
               doc="Insert depth that takes the tips past the aim point [m]"),
        Output("start_lateral", unit=LENGTH,
               doc="MoveToPort lateral offset where the comb starts [m]"),
        Output("start_vertical", unit=LENGTH,
               doc="MoveToPort vertical offset where the comb starts [m]"),
        Output("comb_length", unit=LENGTH, doc="comb travel from the start onto the port axis [m]"),
        Output("comb_min_travel", unit=LENGTH,
               doc="travel after which a held-back comb still succeeds [m]"),
        Output("open_roll", unit=ANGLE,
               doc="Rotate angle that turns the opening across the cables [rad]"),
        Output("open_angle", unit=ANGLE,
               doc="Open angle that puts each prong beyond the region [rad]"),
    )

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name, params)
        self.last_frame: CameraFrame | None = None
        self.last_assessment: ClutterAssessment | None = None

    def step(self) -> Status:
        p = self.params
        try:
            frame = self.robot.camera.capture()
        except BtCableError as error:
            return self.fail(f"AssessClutter: camera capture failed: {error}")
        self.last_frame = frame
        geometry = ClutterGeometry(p["region_width"], p["region_height"], p["surround"],
                                   p["band"], p["layer"])
        try:
            a = assess_clutter(frame.cable_mask, frame.ignore_mask, frame.depth,
                               frame.intrinsics, frame.camera_pose,
                               self.robot.target_port().pose_world, geometry)
        except BtCableError as error:
            return self.fail(f"AssessClutter cannot assess the region: {error}")
        self.last_assessment = a
        outputs = plan_from(a, p)
        self.set_outputs(**outputs)
        evidence = {"occlusion": a.occlusion, "cable_angle": a.cable_angle,
                    "coherence": a.coherence, "centroid_x": a.centroid_x,
                    "centroid_y": a.centroid_y, "region_pixels": float(a.region_pixels),
                    "cable_pixels": float(a.cable_pixels), "frame_time": frame.timestamp,
                    **{f"free_{side}": v for side, v in a.free.items()},
                    **{f"extent_{side}": v for side, v in a.extent.items()}}
        if math.isfinite(a.cable_distance):
            evidence.update(cable_distance=a.cable_distance, nearest_cable=a.nearest_cable)
        return self.succeed(
            f"occlusion {a.occlusion:.2%}, cables at {math.degrees(a.cable_angle):.0f} deg "
            f"(coherence {a.coherence:.2f}): comb {outputs['across']} "
            f"{outputs['comb_length'] * 100:.2g} cm, open "
            f"{math.degrees(outputs['open_angle']):.0f} deg after rotating "
            f"{math.degrees(outputs['open_roll']):.0f} deg", **evidence)


def plan_from(a: ClutterAssessment, p: dict[str, Any]) -> dict[str, Any]:
    """The outputs of AssessClutter for an assessment and its parameters [SI]."""
    across = choose_direction(a, p["free_margin"])
    vertical = across in ("up", "down")
    limit = p["max_start"] if vertical else p["max_start_lateral"]
    upstream = OPPOSITE[across]
    reach = a.extent[upstream] + p["start_margin"]
    start = float(np.clip(reach, MIN_COMB, limit))
    ux, uy = SIDES[upstream]
    roll = wrap_half_turn(a.cable_angle + math.pi / 2)
    # The opening axis is the cables' normal; the region's half extent along it at the face.
    normal = a.cable_angle + math.pi / 2
    half_extent = min(
        abs(p["region_width"] / 2 / math.cos(normal)) if abs(math.cos(normal)) > 1e-9
        else math.inf,
        abs(p["region_height"] / 2 / math.sin(normal)) if abs(math.sin(normal)) > 1e-9
        else math.inf)
    gap = 2 * (half_extent + p["cable_diameter"])
    opening = math.asin(min(1.0, gap / (2 * p["crank"])))
    aim = a.cable_distance if math.isfinite(a.cable_distance) else p["default_aim"]
    aim = max(aim, p["tip_min_distance"])
    cos_tilt = max(math.cos(p["tilt"]), 1e-6)
    past = min(p["tip_past_aim"], (aim - p["tip_min_distance"]) / cos_tilt)
    return {
        "aim_distance": aim, "insert_depth": max(p["standoff"] + past, 0.005),
        "occlusion": a.occlusion, "cable_angle": a.cable_angle, "coherence": a.coherence,
        "centroid_x": a.centroid_x, "centroid_y": a.centroid_y,
        "free_side": max(((across, a.free[across]), (upstream, a.free[upstream])),
                         key=lambda item: item[1])[0],
        "cable_distance": a.cable_distance, "across": across,
        "start_lateral": start * ux, "start_vertical": start * uy,
        "comb_length": start, "comb_min_travel": max(0.0, start - p["cable_diameter"] / 2),
        "open_roll": roll,
        "open_angle": float(np.clip(opening, MIN_OPEN, MAX_OPENING)),
    }
