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
