"""Headless RGB and cable-segmentation rendering of a scene camera, with its intrinsics.

MuJoCo's segmentation pass labels each pixel with (object id, object type); cables are
flex objects (`mjOBJ_FLEX`) whose id is the flex id, so there is one id per cable. Uses
one `mujoco.Renderer` per camera object; run with `MUJOCO_GL=egl` on machines without a
display.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from bt_cable.errors import BtCableError
from bt_cable.robots.pose import Pose


class RenderError(BtCableError):
    """Rendering was asked for something the model or the renderer cannot give."""


class GLContextError(RenderError):
    """No OpenGL context could be created for offscreen rendering."""


def _gl_hint(cause: object) -> str:
    current = os.environ.get("MUJOCO_GL")
    return (f"could not create an OpenGL context for offscreen rendering "
            f"(MUJOCO_GL={current!r}): {cause}. Set MUJOCO_GL=egl (or MUJOCO_GL=osmesa) "
            f"for headless rendering (before mujoco is first imported), and install Mesa "
            f"(libegl1 / libosmesa6) if it is missing.")


try:
    import mujoco
except RuntimeError as _exc:  # mujoco rejects an invalid MUJOCO_GL at import time
    raise GLContextError(_gl_hint(_exc)) from _exc

Array = npt.NDArray[np.float64]

_CV_FROM_GL = np.diag([1.0, -1.0, -1.0])
"""MuJoCo camera axes (x right, y up, looking along -z) to OpenCV (x right, y down, +z)."""


@dataclass(frozen=True)
class SegmentationFrame:
    """One rendered frame.

    Attributes:
        rgb: HxWx3 uint8 colour image (None when not requested).
        cable_ids: HxW int32 flex id of the cable seen at each pixel, -1 elsewhere.
        cable_mask: HxW bool, True where any cable is seen.
        ignore_mask: HxW bool, True where the ignored cable is seen (None if no cable
            was named to ignore).
        depth: HxW float32 distance along the optical axis [m] (None when not
            requested).
    """

    rgb: npt.NDArray[np.uint8] | None
    cable_ids: npt.NDArray[np.int32]
    cable_mask: npt.NDArray[np.bool_]
    ignore_mask: npt.NDArray[np.bool_] | None
    depth: npt.NDArray[np.float32] | None = None

    @property
    def occluding_mask(self) -> npt.NDArray[np.bool_]:
        """Cable pixels that count as occlusion: `cable_mask` without `ignore_mask`."""
        if self.ignore_mask is None:
            return self.cable_mask
        return self.cable_mask & ~self.ignore_mask


class SegmentationCamera:
    """Renders RGB and per-cable segmentation from one named camera of a model.

    Args:
        model: The compiled scene.
        camera_name: A camera of the model (e.g. the wrist camera).
        width: Image width [px].
        height: Image height [px].

    Raises:
        RenderError: Unknown camera, or a size beyond the model's offscreen buffer.
        GLContextError: No OpenGL context can be created (set MUJOCO_GL=egl).
    """

    def __init__(self, model: mujoco.MjModel, camera_name: str, width: int = 424,
                 height: int = 240) -> None:
        cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, camera_name)
        if cam_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise RenderError(f"camera {camera_name!r} not in the model; cameras: {names}")
        if not (isinstance(width, int) and isinstance(height, int) and width > 0
                and height > 0):
            raise RenderError(f"width and height must be positive integers [px], got "
                              f"{width!r} x {height!r}")
        max_w, max_h = int(model.vis.global_.offwidth), int(model.vis.global_.offheight)
        if width > max_w or height > max_h:
            raise RenderError(f"image {width}x{height} exceeds the model's offscreen buffer "
                              f"{max_w}x{max_h} (<visual><global offwidth/offheight>)")
        self._model = model
        self.camera_name = camera_name
        self.camera_id = int(cam_id)
        self.width = width
        self.height = height
        self._renderer: mujoco.Renderer | None = None
        try:
            self._renderer = mujoco.Renderer(model, height, width)
        except Exception as exc:  # FatalError, ImportError, AttributeError from GL loaders
            raise GLContextError(_gl_hint(exc)) from exc

    @property
    def intrinsics(self) -> Array:
        """3x3 pinhole matrix K [px] (square pixels, principal point at the image centre).

        Pixel coordinates have (0, 0) at the centre of the top-left pixel.
        """
        fovy = np.deg2rad(float(self._model.cam_fovy[self.camera_id]))
        f = 0.5 * self.height / np.tan(0.5 * fovy)
        return np.array([[f, 0.0, 0.5 * (self.width - 1)],
                         [0.0, f, 0.5 * (self.height - 1)],
                         [0.0, 0.0, 1.0]])

    def camera_pose(self, data: mujoco.MjData) -> Pose:
        """T_world_camera in the OpenCV convention (looks along +z, x right, y down).

        Uses the camera pose of the last forward pass (`mj_forward` / `mj_step`).
        """
        rot = np.asarray(data.cam_xmat[self.camera_id], dtype=float).reshape(3, 3)
        return Pose(rot @ _CV_FROM_GL, np.asarray(data.cam_xpos[self.camera_id], dtype=float))

    def project(self, data: mujoco.MjData, points_world: Array) -> Array:
        """Pixel coordinates (u, v) of world points (Nx3) -> Nx2 [px]."""
        pts = self.camera_pose(data).inverse().apply(np.atleast_2d(points_world))
        uvw = pts @ self.intrinsics.T
        return uvw[:, :2] / uvw[:, 2:3]

    def render(self, data: mujoco.MjData, *, ignore_cable: int | None = None,
               rgb: bool = True, depth: bool = False) -> SegmentationFrame:
        """Render the colour image and the cable segmentation of the current state.

        Args:
            data: The simulation state (after a forward pass).
            ignore_cable: Flex id of a cable to report in `ignore_mask` (the target
                port's own cable); it is still part of `cable_mask` and `cable_ids`.
            rgb: Also render the colour image.
            depth: Also render the depth image.

        Raises:
            RenderError: If `ignore_cable` is not a flex id of the model.
        """
        if ignore_cable is not None and not 0 <= ignore_cable < self._model.nflex:
            raise RenderError(f"ignore_cable must be a flex id in 0..{self._model.nflex - 1}, "
                              f"got {ignore_cable!r}")
        r = self._renderer
        if r is None:
            raise RenderError("render() called after close()")
        image = None
        if rgb:
            r.disable_segmentation_rendering()
            r.update_scene(data, camera=self.camera_id)
            image = r.render().copy()
        depth_image = None
        if depth:
            r.enable_depth_rendering()
            r.update_scene(data, camera=self.camera_id)
            depth_image = r.render().astype(np.float32)
            r.disable_depth_rendering()
        r.enable_segmentation_rendering()
        r.update_scene(data, camera=self.camera_id)
        seg = r.render()
        r.disable_segmentation_rendering()
        is_flex = seg[..., 1] == int(mujoco.mjtObj.mjOBJ_FLEX)
        ids = np.where(is_flex, seg[..., 0], -1).astype(np.int32)
        mask = ids >= 0
        ignore = (ids == ignore_cable) if ignore_cable is not None else None
        return SegmentationFrame(rgb=image, cable_ids=ids, cable_mask=mask, ignore_mask=ignore,
                                 depth=depth_image)

    def close(self) -> None:
        """Free the renderer's GL resources (safe to call twice)."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
