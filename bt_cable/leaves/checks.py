"""Checks: IsPortClear measures the clearance of the target port from one camera frame."""

from __future__ import annotations

import numpy as np

from bt_cable.errors import BtCableError
from bt_cable.leaf import Leaf, Status
from bt_cable.params import FRACTION, LENGTH, Param
from bt_cable.perception.clearance import (
    DEFAULT_REGION_HEIGHT,
    DEFAULT_REGION_WIDTH,
    DEFAULT_THRESHOLD,
    clearance_region_mask,
    occlusion_fraction,
)
from bt_cable.registry import register_node
from bt_cable.robots.interface import CameraFrame


@register_node("IsPortClear")
class IsPortClear(Leaf):
    """Is the clearance region around the port free of cables (occlusion below threshold)?

    Captures one frame, projects the `region_width` x `region_height` rectangle centred
    on the port into it (paper V-B) and measures the fraction of its pixels that are
    cable (pixels in the frame's ignore mask, the port's own cable, do not count).
    Finishes on its first tick. The frame and region are kept in `last_frame` and
    `last_region_mask` for the recorder.
    """

    PARAMS = (
        Param("threshold", unit=FRACTION, default=DEFAULT_THRESHOLD, min=0.0, max=1.0,
              doc="occlusion threshold o_th: clear below this fraction"),
        Param("region_width", unit=LENGTH, default=DEFAULT_REGION_WIDTH, min=1e-3, max=0.2,
              doc="clearance region width along port x [m]"),
        Param("region_height", unit=LENGTH, default=DEFAULT_REGION_HEIGHT, min=1e-3, max=0.2,
              doc="clearance region height along port y [m]"),
    )

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name, params)
        self.last_frame: CameraFrame | None = None
        self.last_region_mask: np.ndarray | None = None
        self.last_occlusion: float | None = None

    def step(self) -> Status:
        p = self.params
        try:
            frame = self.robot.camera.capture()
        except BtCableError as error:
            return self.fail(f"IsPortClear: camera capture failed: {error}")
        self.last_frame = frame
        self.last_region_mask = None
        self.last_occlusion = None
        port = self.robot.target_port()
        try:
            region = clearance_region_mask(port.pose_world, p["region_width"],
                                           p["region_height"], frame.intrinsics,
                                           frame.camera_pose, frame.cable_mask.shape[:2])
            self.last_region_mask = region
            fraction = occlusion_fraction(frame.cable_mask, region, frame.ignore_mask)
        except BtCableError as error:
            return self.fail(f"IsPortClear cannot evaluate the clearance region: {error}")
        self.last_occlusion = fraction
        region_px = int(np.count_nonzero(region))
        evidence = {"occlusion": fraction, "threshold": p["threshold"],
                    "region_pixels": float(region_px),
                    "cable_pixels": float(round(fraction * region_px)),
                    "frame_time": frame.timestamp}
        if fraction < p["threshold"]:
            return self.succeed(f"port clear: occlusion {fraction:.2%} below "
                                f"{p['threshold']:.2%}", **evidence)
        return self.fail(f"port not clear: occlusion {fraction:.2%} of {region_px} region "
                         f"pixels, threshold {p['threshold']:.2%}", **evidence)
