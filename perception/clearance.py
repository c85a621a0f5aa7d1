"""The clearance metric: project the port's clearance region into an image and measure occlusion.

Pure functions over numpy arrays and poses (no simulator). Conventions:

* Pinhole camera with intrinsics ``K`` [px]; the camera looks along its +z, +x is
  image right and +y image down. A pixel ``(row v, column u)`` has its centre at the
  image coordinates ``(u, v)`` (the OpenCV convention: the top-left pixel's centre is
  at (0, 0)).
* The clearance region is the ``width`` x ``height`` rectangle in the port plane
  (port z = 0), centred on the port origin, with ``width`` along port x and ``height``
  along port y (paper V-B, Fig. 4).
* A pixel belongs to the region when its centre lies inside or on the border of the
  projected quadrilateral; the part outside the image is clipped away.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bt_cable.errors import BtCableError
from bt_cable.robots.pose import Pose

Array = npt.NDArray[np.float64]
BoolImage = npt.NDArray[np.bool_]

#: Points closer to the camera than this along its optical axis cannot be projected [m].
MIN_DEPTH = 1e-3

#: Default clearance region: a QSFP module (18.4 x 8.5 mm) plus a margin, kept inside
#: the neighbouring ports' cables (pitch 21.5 mm across, 13 mm up and down) [m].
DEFAULT_REGION_WIDTH = 0.030
DEFAULT_REGION_HEIGHT = 0.015

#: Default occlusion threshold o_th (paper V-B and VI-C: 1 %).
DEFAULT_THRESHOLD = 0.01


class ClearanceError(BtCableError):
    """The clearance region or masks cannot be evaluated (off-screen, empty, mismatched)."""


def clearance_region_corners(pose_world_port: Pose, width: float, height: float) -> Array:
    """World coordinates of the region's corners (4x3) [m], in order around the rectangle.

    Args:
        pose_world_port: T_world_port.
        width: Region size along port x [m] (> 0).
        height: Region size along port y [m] (> 0).
    """
    if not (width > 0.0 and height > 0.0):
        raise ClearanceError(
            f"clearance region needs a positive width and height, got {width} m x {height} m"
        )
    hw, hh = width / 2.0, height / 2.0
    corners_port = np.array([[-hw, -hh, 0.0], [hw, -hh, 0.0], [hw, hh, 0.0], [-hw, hh, 0.0]])
    return pose_world_port.apply(corners_port)


def project_points(points_world: Array, intrinsics: Array, pose_world_camera: Pose) -> Array:
    """Project world points (Nx3) [m] to image coordinates (Nx2: u, v) [px].

    Raises:
        ClearanceError: a point lies behind the camera or closer than MIN_DEPTH.
    """
    K = _check_intrinsics(intrinsics)
    points_camera = pose_world_camera.inverse().apply(np.atleast_2d(points_world))
    depth = points_camera[:, 2]
    if np.any(depth < MIN_DEPTH):
        raise ClearanceError(
            "clearance region is behind the camera or too close to it "
            f"(point depths {np.array2string(depth, precision=3)} m along the optical axis; "
            f"expected > {MIN_DEPTH} m)"
        )
    homogeneous = points_camera @ K.T
    return homogeneous[:, :2] / homogeneous[:, 2:3]


def polygon_mask(vertices_uv: Array, image_shape: tuple[int, int]) -> BoolImage:
    """Pixels (HxW bool) whose centres lie inside or on a convex polygon given in (u, v) [px]."""
    rows, cols = _check_shape(image_shape)
    mask = np.zeros((rows, cols), dtype=bool)
    v_uv = np.asarray(vertices_uv, dtype=float)
    u_lo = max(int(np.ceil(v_uv[:, 0].min())), 0)
    u_hi = min(int(np.floor(v_uv[:, 0].max())), cols - 1)
    v_lo = max(int(np.ceil(v_uv[:, 1].min())), 0)
    v_hi = min(int(np.floor(v_uv[:, 1].max())), rows - 1)
    if u_lo > u_hi or v_lo > v_hi:
        return mask
    uu, vv = np.meshgrid(np.arange(u_lo, u_hi + 1, dtype=float),
                         np.arange(v_lo, v_hi + 1, dtype=float))
    # Signed area decides the winding; a point is inside when on the inner side of every edge.
    x, y = v_uv[:, 0], v_uv[:, 1]
    area2 = float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    if abs(area2) < 1e-12:
        return mask
    sign = 1.0 if area2 > 0 else -1.0
    inside = np.ones(uu.shape, dtype=bool)
    eps = 1e-9
    for i in range(len(v_uv)):
        x0, y0 = v_uv[i]
        x1, y1 = v_uv[(i + 1) % len(v_uv)]
        cross = (x1 - x0) * (vv - y0) - (y1 - y0) * (uu - x0)
        inside &= sign * cross >= -eps
    mask[v_lo:v_hi + 1, u_lo:u_hi + 1] = inside
    return mask


def clearance_region_mask(
    pose_world_port: Pose,
    width: float,
    height: float,
    intrinsics: Array,
    pose_world_camera: Pose,
    image_shape: tuple[int, int],
) -> BoolImage:
    """The clearance region as a pixel mask (HxW bool).

    Args:
        pose_world_port: T_world_port (the port plane is its z = 0 plane).
        width: Region size along port x [m].
        height: Region size along port y [m].
        intrinsics: 3x3 pinhole matrix K [px].
        pose_world_camera: T_world_camera (+z forward, +x right, +y down).
        image_shape: (rows, columns) of the image [px].

    Raises:
        ClearanceError: the region is behind the camera, or no pixel of it is in the
            image (the message gives the projected bounding box).
    """
    corners = clearance_region_corners(pose_world_port, width, height)
    uv = project_points(corners, intrinsics, pose_world_camera)
    mask = polygon_mask(uv, image_shape)
    if not mask.any():
        rows, cols = _check_shape(image_shape)
        raise ClearanceError(
            f"clearance region projects outside the {cols}x{rows} image: u in "
            f"[{uv[:, 0].min():.1f}, {uv[:, 0].max():.1f}], v in "
            f"[{uv[:, 1].min():.1f}, {uv[:, 1].max():.1f}] px covers no pixel centre"
        )
    return mask


@dataclass(frozen=True)
class Box:
    """An axis-aligned box in some frame, from its lowest to its highest corner [m]."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self) -> None:
        if not all(a < b for a, b in zip(self.lo, self.hi, strict=True)):
            raise ClearanceError(f"box needs lo < hi on every axis, got lo {self.lo}, "
                                 f"hi {self.hi}")

    def corners(self) -> Array:
        """The 8 corners (8x3), corner i taking hi on axis k where bit k of i is set."""
        lo, hi = np.asarray(self.lo, dtype=float), np.asarray(self.hi, dtype=float)
        bits = (np.arange(8)[:, None] >> np.arange(3)[None, :]) & 1
        return np.where(bits == 1, hi, lo)


#: The 12 edges of `Box.corners()`: corner pairs that differ on one axis.
_BOX_EDGES = [(i, i | 1 << k) for i in range(8) for k in range(3) if not i >> k & 1]


def convex_hull(points: Array) -> Array:
    """The convex hull (Kx2, counter-clockwise) of 2-D points (Andrew's monotone chain)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(pts) < 3:
        return np.asarray(pts, dtype=float).reshape(-1, 2)

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.asarray(lower[:-1] + upper[:-1], dtype=float)


def box_silhouette_mask(pose_world_frame: Pose, boxes: Sequence[Box], intrinsics: Array,
                        pose_world_camera: Pose, image_shape: tuple[int, int]) -> BoolImage:
    """Pixels (HxW bool) on which any of `boxes` (given in `pose_world_frame`) is seen.

    A box that reaches behind the camera is cut at MIN_DEPTH in front of it (the part
    behind cannot be seen); a box entirely behind it adds nothing. Occlusion between
    the boxes and the scene is not modelled: a pixel is in the silhouette when the line
    of sight crosses a box.
    """
    K = _check_intrinsics(intrinsics)
    rows, cols = _check_shape(image_shape)
    mask = np.zeros((rows, cols), dtype=bool)
    T_camera_frame = pose_world_camera.inverse() @ pose_world_frame
    for box in boxes:
        corners = T_camera_frame.apply(box.corners())
        depth = corners[:, 2]
        visible = [corners[i] for i in range(8) if depth[i] >= MIN_DEPTH]
        for i, j in _BOX_EDGES:  # where an edge crosses the near plane
            if (depth[i] - MIN_DEPTH) * (depth[j] - MIN_DEPTH) < 0:
                t = (MIN_DEPTH - depth[i]) / (depth[j] - depth[i])
                visible.append(corners[i] + t * (corners[j] - corners[i]))
        if len(visible) < 3:
            continue
        points = np.asarray(visible) @ K.T
        hull = convex_hull(points[:, :2] / points[:, 2:3])
        if len(hull) >= 3:
            mask |= polygon_mask(hull, (rows, cols))
    return mask


def box_depth_map(pose_world_frame: Pose, boxes: Sequence[Box], intrinsics: Array,
                  pose_world_camera: Pose, image_shape: tuple[int, int]
                  ) -> npt.NDArray[np.float64]:
    """Where each pixel's line of sight first enters one of `boxes`: HxW depth [m].

    Depth is along the optical axis (as a depth camera and MuJoCo's depth rendering
    report it); +inf on pixels whose line of sight misses every box, and 0 on those
    whose camera sits inside a box.
    """
    K = _check_intrinsics(intrinsics)
    rows, cols = _check_shape(image_shape)
    uu, vv = np.meshgrid(np.arange(cols, dtype=float), np.arange(rows, dtype=float))
    rays_camera = np.stack([uu, vv, np.ones_like(uu)], axis=-1) @ np.linalg.inv(K).T
    T_frame_camera = pose_world_frame.inverse() @ pose_world_camera
    origin = T_frame_camera.translation
    rays = rays_camera @ np.asarray(T_frame_camera.rotation).T  # z_camera = 1: t is depth
    best = np.full((rows, cols), np.inf)
    with np.errstate(divide="ignore", invalid="ignore"):
        inverse = 1.0 / rays
        for box in boxes:
            t1 = (np.asarray(box.lo) - origin) * inverse
            t2 = (np.asarray(box.hi) - origin) * inverse
            t_in = np.nanmax(np.minimum(t1, t2), axis=-1)
            t_out = np.nanmin(np.maximum(t1, t2), axis=-1)
            hit = t_out >= np.maximum(t_in, 0.0)
            best = np.where(hit, np.minimum(best, np.maximum(t_in, 0.0)), best)
    return best


def attached_plug_mask(depth: npt.ArrayLike, plug_depth: npt.ArrayLike, tolerance: float
                       ) -> BoolImage:
    """Pixels (HxW bool) that show the seated plug or its cable, not something in front.

    A pixel shows the plug when its line of sight meets the plug (`plug_depth` finite,
    from `box_depth_map`) and what the depth camera measured there is no closer than the
    plug's surface minus `tolerance` [m]. A pixel without a depth reading (0 or not
    finite) never counts as the plug: an unknown pixel stays occlusion.

    Raises:
        ClearanceError: Images of different shapes, or a negative tolerance.
    """
    measured = np.asarray(depth, dtype=float)
    expected = np.asarray(plug_depth, dtype=float)
    if measured.shape != expected.shape or measured.ndim != 2:
        raise ClearanceError(f"depth is {measured.shape} but plug_depth is {expected.shape}; "
                             f"expected equal 2-D shapes")
    if not tolerance >= 0.0:
        raise ClearanceError(f"tolerance must be >= 0 m, got {tolerance}")
    known = np.isfinite(measured) & (measured > 0.0)
    return np.isfinite(expected) & known & (measured >= expected - tolerance)


def occlusion_fraction(
    cable_mask: npt.ArrayLike,
    region_mask: npt.ArrayLike,
    ignore_mask: npt.ArrayLike | None = None,
) -> float:
    """Fraction of the region's pixels that are cable and not ignored, in [0, 1].

    ``|cable & region & ~ignore| / |region|``: ignored pixels (the port's own cable
    when it is occupied) count as clear, and the denominator is the whole region, so a
    region that is entirely ignored reads 0.0.

    Raises:
        ClearanceError: masks of different shapes, not 2-D, or an empty region.
    """
    cable = _as_mask(cable_mask, "cable_mask")
    region = _as_mask(region_mask, "region_mask")
    if cable.shape != region.shape:
        raise ClearanceError(
            f"cable_mask is {cable.shape} but region_mask is {region.shape}; expected equal shapes"
        )
    n_region = int(np.count_nonzero(region))
    if n_region == 0:
        raise ClearanceError("clearance region is empty (0 pixels); occlusion is undefined")
    occluded = cable & region
    if ignore_mask is not None:
        ignore = _as_mask(ignore_mask, "ignore_mask")
        if ignore.shape != region.shape:
            raise ClearanceError(
                f"ignore_mask is {ignore.shape} but region_mask is {region.shape}; "
                "expected equal shapes"
            )
        occluded &= ~ignore
    return float(np.count_nonzero(occluded)) / float(n_region)


def _as_mask(mask: npt.ArrayLike, name: str) -> BoolImage:
    array = np.asarray(mask)
    if array.ndim != 2:
        raise ClearanceError(f"{name} must be a 2-D HxW mask, got shape {array.shape}")
    if array.dtype != np.bool_:
        if not np.issubdtype(array.dtype, np.integer):
            raise ClearanceError(f"{name} must be bool or integer 0/1, got dtype {array.dtype}")
        array = array != 0
    return array


def _check_intrinsics(intrinsics: Array) -> Array:
    K = np.asarray(intrinsics, dtype=float)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)) or K[0, 0] <= 0 or K[1, 1] <= 0:
        raise ClearanceError(
            f"intrinsics must be a finite 3x3 pinhole matrix with fx, fy > 0, got {K.tolist()}"
        )
    return K


def _check_shape(image_shape: tuple[int, int]) -> tuple[int, int]:
    if len(image_shape) < 2 or image_shape[0] <= 0 or image_shape[1] <= 0:
        raise ClearanceError(f"image_shape must be (rows, columns) > 0, got {image_shape}")
    return int(image_shape[0]), int(image_shape[1])
