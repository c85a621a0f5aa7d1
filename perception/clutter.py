"""Clutter around a port from one segmented frame: how much, which way the cables run, where.

Pure functions over numpy arrays and poses (no simulator), in the conventions of
`perception.clearance`. Frames: the port frame has +x right, +y down (as seen from the
robot) and +z into the face; angles in the port plane are measured from +x towards +y.

What is measured (`assess_clutter`):

* **occlusion**: the clearance metric itself (cable pixels in the region, the ignored
  cable left out).
* **cable direction**: the dominant orientation of the cable edges in a window around
  the region (the region grown by `surround` on each side), from the structure tensor of
  the smoothed mask. A principal-component fit of the mask pixels would give the shape
  of the blob, which for several parallel cables filling the window is the window's own
  long side; the structure tensor sums the edge normals, which all cables share.
  `coherence` (0: no dominant direction, 1: all edges parallel) says how far to trust it.
* **where the cables are**: the cable pixels of the region back-projected into the port
  frame (onto the depth image where there is one, else onto the plane `layer` before
  the face), and their centroid.
* **free space**: the cable fraction of a band beyond each edge of the region.
* **depth**: with a depth image, the distance of the cables in the region from the face
  (median and nearest).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np
import numpy.typing as npt

from bt_cable.errors import BtCableError
from bt_cable.perception.clearance import (
    clearance_region_corners,
    occlusion_fraction,
    polygon_mask,
    project_points,
)
from bt_cable.robots.pose import Pose

Array = npt.NDArray[np.float64]
BoolImage = npt.NDArray[np.bool_]

#: The four sides of the region, as unit vectors in the port plane (x right, y down).
SIDES: dict[str, tuple[float, float]] = {
    "left": (-1.0, 0.0), "right": (1.0, 0.0), "up": (0.0, -1.0), "down": (0.0, 1.0)}
OPPOSITE = {"left": "right", "right": "left", "up": "down", "down": "up"}

#: Smoothing of the mask before its gradients are taken [px] (Gaussian sigma).
GRADIENT_SIGMA = 1.5


class ClutterError(BtCableError):
    """The frame cannot be assessed (shapes, the region outside the image)."""


@dataclass(frozen=True)
class ClutterGeometry:
    """Where to look, in the port frame.

    Attributes:
        region_width: Clearance region along port x [m].
        region_height: Clearance region along port y [m].
        surround: How far around the region the cable direction is taken [m].
        band: Width of the band beyond each region edge whose free space is measured [m].
        layer: Distance before the face onto which pixels without depth are placed [m].
    """

    region_width: float = 0.030
    region_height: float = 0.015
    surround: float = 0.015
    band: float = 0.010
    layer: float = 0.075


@dataclass
class ClutterAssessment:
    """What one frame says about the clutter around the port.

    Attributes:
        occlusion: Cable fraction of the clearance region [0..1].
        region_pixels: Pixels of the region.
        cable_pixels: Cable pixels in the window around the region.
        cable_angle: Dominant cable direction in the port plane, in (-pi/2, pi/2] [rad]
            (0: the cables run along port x, sideways).
        coherence: How dominant that direction is [0..1].
        centroid_x: Mean port x of the cable points in the region [m] (0 if none).
        centroid_y: Mean port y of the cable points in the region [m] (0 if none).
        extent: For each side, how far the region's cable points reach towards it along
            its direction [m] (port frame, at their depth; 0 if none).
        free: For each side, the cable-free fraction of the band beyond that edge [0..1].
        cable_distance: Median distance of the region's cable points before the face
            [m], or NaN without depth.
        nearest_cable: The smallest such distance [m], or NaN without depth.
        points_port: The region's cable points in the port frame (Nx3) [m].
    """

    occlusion: float
    region_pixels: int
    cable_pixels: int
    cable_angle: float
    coherence: float
    centroid_x: float
    centroid_y: float
    extent: dict[str, float]
    free: dict[str, float]
    cable_distance: float
    nearest_cable: float
    points_port: Array = field(repr=False)


def rectangle_mask(pose_world_port: Pose, centre: tuple[float, float], width: float,
                   height: float, intrinsics: Array, pose_world_camera: Pose,
                   shape: tuple[int, int]) -> BoolImage:
    """Pixels of a `width` x `height` rectangle in the port plane centred at `centre` [m]."""
    corners = clearance_region_corners(pose_world_port.translated_local(
        [centre[0], centre[1], 0.0]), width, height)
    return polygon_mask(project_points(corners, intrinsics, pose_world_camera), shape)


def back_project(pixels_vu: npt.NDArray[np.int64] | Array, intrinsics: Array,
                 pose_world_camera: Pose, pose_world_port: Pose,
                 depth: npt.NDArray[np.floating] | None, layer: float) -> Array:
    """Port-frame points (Nx3) [m] of pixels (N x (row, column); whole pixels with `depth`).

    With `depth` (distance along the optical axis [m]), each pixel's own depth; pixels
    without a finite positive depth, and every pixel when `depth` is None, are placed
    where their ray meets the plane `layer` before the face (port z = -layer).
    """
    if len(pixels_vu) == 0:
        return np.zeros((0, 3))
    K_inv = np.linalg.inv(np.asarray(intrinsics, dtype=float))
    uv1 = np.column_stack([pixels_vu[:, 1], pixels_vu[:, 0], np.ones(len(pixels_vu))])
    rays_camera = uv1 @ K_inv.T  # z = 1
    port_from_camera = pose_world_port.inverse() @ pose_world_camera
    origin_port = port_from_camera.translation
    rays_port = rays_camera @ port_from_camera.rotation.T
    # Along each ray: the plane z = -layer ...
    dz = rays_port[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        scale = np.where(np.abs(dz) > 1e-9, (-layer - origin_port[2]) / dz, np.nan)
    if depth is not None:
        index = np.asarray(pixels_vu).round().astype(np.int64)
        d = np.asarray(depth, dtype=float)[index[:, 0], index[:, 1]]
        good = np.isfinite(d) & (d > 0.0)
        scale = np.where(good, d, scale)  # ... or the measured depth (rays have z = 1)
    return origin_port + scale[:, None] * rays_port


def structure_orientation(mask: BoolImage, window: BoolImage) -> tuple[float, float]:
    """(edge-normal angle in the image [rad], coherence [0..1]) of `mask` inside `window`.

    The angle is of the dominant gradient direction, from image +u towards +v; the
    cables run perpendicular to it. (0, 0) when the window holds no edge.
    """
    smooth = cv2.GaussianBlur(mask.astype(np.float32), (0, 0), GRADIENT_SIGMA)
    gu = cv2.Sobel(smooth, cv2.CV_32F, 1, 0, ksize=3)
    gv = cv2.Sobel(smooth, cv2.CV_32F, 0, 1, ksize=3)
    w = window.astype(np.float32)
    juu = float(np.sum(w * gu * gu))
    jvv = float(np.sum(w * gv * gv))
    juv = float(np.sum(w * gu * gv))
    trace = juu + jvv
    if trace <= 1e-12:
        return 0.0, 0.0
    angle = 0.5 * math.atan2(2.0 * juv, juu - jvv)
    coherence = math.sqrt((juu - jvv) ** 2 + 4.0 * juv ** 2) / trace
    return angle, float(coherence)


def _image_angle_to_port(angle: float, centre_vu: tuple[float, float], intrinsics: Array,
                         pose_world_camera: Pose, pose_world_port: Pose, layer: float) -> float:
    """A direction in the image at `centre_vu` as a direction in the port plane [rad]."""
    step = 5.0
    a = np.array([[centre_vu[0], centre_vu[1]]])
    b = a + step * np.array([[math.sin(angle), math.cos(angle)]])
    pts = back_project(np.vstack([a, b]), intrinsics,
                       pose_world_camera, pose_world_port, None, layer)
    d = pts[1] - pts[0]
    return math.atan2(float(d[1]), float(d[0]))


def wrap_half_turn(angle: float) -> float:
    """An undirected line's angle in (-pi/2, pi/2] [rad]."""
    wrapped = math.remainder(angle, math.pi)
    return math.pi / 2 if math.isclose(wrapped, -math.pi / 2) else wrapped


def assess_clutter(cable_mask: npt.ArrayLike, ignore_mask: npt.ArrayLike | None,
                   depth: npt.ArrayLike | None, intrinsics: Array, pose_world_camera: Pose,
                   pose_world_port: Pose, geometry: ClutterGeometry) -> ClutterAssessment:
    """Measure the clutter around the port in one segmented frame (see the module doc).

    Args:
        cable_mask: HxW bool, cable pixels (sim segmentation or perception.segmentation).
        ignore_mask: HxW bool of pixels that do not count (the port's own cable), or None.
        depth: HxW distance along the optical axis [m], or None.
        intrinsics: 3x3 pinhole matrix K [px].
        pose_world_camera: T_world_camera.
        pose_world_port: T_world_port (as believed).
        geometry: Region, window and bands.

    Raises:
        ClutterError: Shapes disagree, or the region is not in the image.
    """
    mask = np.asarray(cable_mask, dtype=bool)
    if mask.ndim != 2:
        raise ClutterError(f"cable mask must be HxW, got shape {mask.shape}")
    shape = (int(mask.shape[0]), int(mask.shape[1]))
    ignore = np.zeros(shape, dtype=bool) if ignore_mask is None else np.asarray(ignore_mask,
                                                                                dtype=bool)
    if ignore.shape != shape:
        raise ClutterError(f"ignore mask {ignore.shape} does not match the cable mask {shape}")
    depth_image = None if depth is None else np.asarray(depth, dtype=float)
    if depth_image is not None and depth_image.shape != shape:
        raise ClutterError(f"depth image {depth_image.shape} does not match the cable mask "
                           f"{shape}")
    g = geometry
    K = np.asarray(intrinsics, dtype=float)

    def rect(cx: float, cy: float, w: float, h: float) -> BoolImage:
        return rectangle_mask(pose_world_port, (cx, cy), w, h, K, pose_world_camera, shape)

    region = rect(0.0, 0.0, g.region_width, g.region_height)
    if not region.any():
        raise ClutterError("the clearance region projects outside the image")
    counted = mask & ~ignore
    occlusion = occlusion_fraction(mask, region, ignore)
    window = rect(0.0, 0.0, g.region_width + 2 * g.surround, g.region_height + 2 * g.surround)

    image_angle, coherence = structure_orientation(counted, window)
    rows, cols = np.nonzero(region)
    centre_vu = (float(rows.mean()), float(cols.mean()))
    normal_port = _image_angle_to_port(image_angle, centre_vu, K, pose_world_camera,
                                       pose_world_port, g.layer)
    cable_angle = wrap_half_turn(normal_port + math.pi / 2) if coherence > 0 else 0.0

    pixels = np.argwhere(counted & region)
    points = back_project(pixels, K, pose_world_camera, pose_world_port, depth_image, g.layer)
    if len(points):
        cx, cy = float(points[:, 0].mean()), float(points[:, 1].mean())
        extent = {side: max(0.0, float(np.max(points[:, :2] @ np.array(v))))
                  for side, v in SIDES.items()}
    else:
        cx = cy = 0.0
        extent = dict.fromkeys(SIDES, 0.0)

    hw, hh, b = g.region_width / 2, g.region_height / 2, g.band
    bands = {"left": rect(-hw - b / 2, 0.0, b, g.region_height),
             "right": rect(hw + b / 2, 0.0, b, g.region_height),
             "up": rect(0.0, -hh - b / 2, g.region_width, b),
             "down": rect(0.0, hh + b / 2, g.region_width, b)}
    free = {side: (1.0 - float(np.count_nonzero(counted & m)) / float(np.count_nonzero(m))
                   if m.any() else 0.0) for side, m in bands.items()}

    if depth_image is not None and len(points):
        before_face = -points[:, 2]
        cable_distance, nearest = float(np.median(before_face)), float(np.min(before_face))
    else:
        cable_distance = nearest = math.nan
    return ClutterAssessment(
        occlusion=occlusion, region_pixels=int(np.count_nonzero(region)),
        cable_pixels=int(np.count_nonzero(counted & window)), cable_angle=cable_angle,
        coherence=coherence, centroid_x=cx, centroid_y=cy, extent=extent, free=free,
        cable_distance=cable_distance, nearest_cable=nearest, points_port=points)
