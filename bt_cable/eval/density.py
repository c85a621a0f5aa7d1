"""Cable pixel density over the clearance region, resampled to a small fixed grid."""

from __future__ import annotations

import cv2
import numpy as np

from bt_cable.robots.interface import ClearanceMeasurement


def density_grid(measurement: ClearanceMeasurement, cols: int = 32,
                 rows: int = 16) -> list[list[float]]:
    """Share of counted cable pixels in each cell of the region's bounding box.

    Counted pixels are cable pixels inside the region that the frame does not ignore
    (the target's own cable at an occupied port). The region's bounding box is divided
    into `rows` x `cols` cells by area resampling; a cell's value is the fraction of its
    pixels that are counted [0..1]. Row 0 is the top of the image.

    Args:
        measurement: A clearance measurement (mask, ignore mask, region).
        cols: Grid columns (image x).
        rows: Grid rows (image y).

    Returns:
        `rows` lists of `cols` floats (rounded to 4 decimals); all zeros when the region
        is not in view.
    """
    region = measurement.region_mask
    counted = measurement.frame.cable_mask & region
    if measurement.frame.ignore_mask is not None:
        counted &= ~measurement.frame.ignore_mask
    ys, xs = np.nonzero(region)
    if ys.size == 0:
        return [[0.0] * cols for _ in range(rows)]
    crop = counted[ys.min(): ys.max() + 1, xs.min(): xs.max() + 1].astype(np.float32)
    grid = cv2.resize(crop, (cols, rows), interpolation=cv2.INTER_AREA)
    return [[round(float(v), 4) for v in row] for row in np.clip(grid, 0.0, 1.0)]
