"""The wrist camera: an Intel RealSense D405's colour stream, segmented into a cable mask,
and its depth stream aligned to the colour image.

`pyrealsense2` is optional (the `realsense` extra; wheels exist for x86-64 Linux, not for
aarch64) and imported only when a camera is started. Each `capture` waits for the next
frame set, segments the colour image with `perception.segmentation.CableSegmenter`, and
returns a `CameraFrame` with the device's colour intrinsics, the camera pose from the
arm's measured tool pose and the hand-eye calibration (T_tool_camera) and, unless
`RealSenseConfig.depth` is off, the depth image in metres on the colour image's pixels
(NaN where the camera has no depth).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from bt_cable.errors import BackendError
from bt_cable.perception.segmentation import CableSegmenter
from bt_cable.robots.interface import Camera, CameraFrame, Clock
from bt_cable.robots.pose import Pose

Array = npt.NDArray[np.float64]

INSTALL_HINT = ("pip install 'bt-cable[realsense]' (pyrealsense2 has wheels for x86-64 "
                "Linux, Windows and macOS, not for aarch64: build librealsense there)")


class CameraError(BackendError):
    """The camera cannot be found, started or read (names the serial number)."""


def import_realsense() -> Any:
    """The `pyrealsense2` module.

    Raises:
        CameraError: It is not installed (the message names the extra to install).
    """
    try:
        # here: optional extra [realsense]: only a real camera needs it
        import pyrealsense2
    except ImportError as exc:
        raise CameraError(f"the RealSense camera needs pyrealsense2, which is not "
                          f"installed: {INSTALL_HINT}") from exc
    return pyrealsense2


@dataclass(frozen=True)
class RealSenseConfig:
    """Which camera, and its stream.

    Attributes:
        serial: Serial number of the D405 (printed on it; `rs-enumerate-devices`), or ""
            for the only one connected.
        width: Colour image width [px].
        height: Colour image height [px].
        fps: Frame rate [Hz] (of both streams).
        timeout: Longest wait for one frame set [s].
        T_tool_camera: Hand-eye calibration: the camera's optical frame (+z forward, +x
            right, +y down) in the tool frame of the arm it is mounted on.
        depth: Also stream depth, at the colour stream's resolution and frame rate, and
            deliver it aligned to the colour image as `CameraFrame.depth`; False: colour
            only (`CameraFrame.depth` is None).
    """

    serial: str = ""
    width: int = 640
    height: int = 480
    fps: int = 30
    timeout: float = 1.0
    T_tool_camera: Pose = field(default_factory=Pose.identity)
    depth: bool = True

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0 or self.fps <= 0 or not self.timeout > 0:
            raise CameraError(f"camera width, height, fps and timeout must be > 0, got "
                              f"{self.width}x{self.height} at {self.fps} Hz, timeout "
                              f"{self.timeout} s")


def intrinsics_matrix(fx: float, fy: float, ppx: float, ppy: float) -> Array:
    """3x3 pinhole matrix K [px] from focal lengths and principal point [px]."""
    return np.array([[fx, 0.0, ppx], [0.0, fy, ppy], [0.0, 0.0, 1.0]])


class RealSenseCamera(Camera):
    """A D405 on the gripper arm's wrist.

    Args:
        config: Device and stream.
        segmenter: Turns the colour image into a cable mask.
        tool_pose: Returns T_world_tool of the arm carrying the camera, now.
        clock: The backend clock, for frame timestamps.
        realsense: The `pyrealsense2` module (None: import it at `start`).
    """

    def __init__(self, config: RealSenseConfig, segmenter: CableSegmenter,
                 tool_pose: Callable[[], Pose], clock: Clock, realsense: Any = None) -> None:
        self.config = config
        self.segmenter = segmenter
        self._tool_pose = tool_pose
        self._clock = clock
        self._rs = realsense
        self._pipeline: Any = None
        self._align: Any = None
        self.intrinsics: Array | None = None
        self.distortion: tuple[float, ...] = ()
        self.depth_scale: float | None = None

    @property
    def _name(self) -> str:
        return f"RealSense {self.config.serial or '(any)'}"

    def start(self) -> None:
        """Open the device and start the colour (and depth) stream; read the colour
        intrinsics and the depth scale.

        Raises:
            CameraError: pyrealsense2 missing, no such device, or a stream fails.
        """
        rs = self._rs if self._rs is not None else import_realsense()
        self._rs = rs
        cfg = self.config
        config = rs.config()
        if cfg.serial:
            config.enable_device(cfg.serial)
        config.enable_stream(rs.stream.color, cfg.width, cfg.height, rs.format.rgb8, cfg.fps)
        if cfg.depth:
            # z16: 16-bit linear depth, metres = depth scale x value (librealsense's
            # rs2_format). Same resolution and rate as colour: the D405 datasheet's
            # streaming notes support RGB-to-depth hardware sync only at one frame rate
            # for all streams, and recommend a colour resolution at or above the depth's.
            config.enable_stream(rs.stream.depth, cfg.width, cfg.height, rs.format.z16,
                                 cfg.fps)
        streams = (f"colour and depth streams {cfg.width}x{cfg.height}" if cfg.depth
                   else f"colour stream {cfg.width}x{cfg.height}")
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as exc:
            hint = (" (depth needs a resolution and rate the D405 streams depth at, as "
                    "rs-enumerate-devices lists them; camera.depth: false streams colour "
                    "only)" if cfg.depth else "")
            raise CameraError(f"cannot start {self._name} {streams} at {cfg.fps} Hz: "
                              f"{exc}{hint}") from exc
        try:
            intr = profile.get_stream(rs.stream.color).as_video_stream_profile() \
                .get_intrinsics()
            scale: float | None = None
            align: Any = None
            if cfg.depth:
                # The number of metres one depth unit represents (rs2_get_depth_scale).
                scale = float(profile.get_device().first_depth_sensor().get_depth_scale())
                if not scale > 0:
                    raise CameraError(f"{self._name}: depth scale {scale} m per unit is not "
                                      f"positive")
                # Reproject each depth frame onto the colour stream's pixels, so that it
                # matches the colour intrinsics below.
                align = rs.align(rs.stream.color)
        except RuntimeError as exc:
            pipeline.stop()
            raise CameraError(f"{self._name}: {streams} started, but reading the colour "
                              f"intrinsics{' or the depth scale' if cfg.depth else ''} "
                              f"failed: {exc}") from exc
        except CameraError:
            pipeline.stop()
            raise
        self.intrinsics = intrinsics_matrix(intr.fx, intr.fy, intr.ppx, intr.ppy)
        self.distortion = tuple(float(c) for c in intr.coeffs)
        self.depth_scale = scale
        self._align = align
        self._pipeline = pipeline

    def capture(self) -> CameraFrame:
        """Wait for the next frame set (at most `config.timeout`) and build its frame.

        Raises:
            CameraError: Not started, no frame set in time, or a frame missing or of
                the wrong size.
        """
        if self._pipeline is None or self.intrinsics is None:
            raise CameraError("RealSense camera not started (call start())")
        cfg = self.config
        try:
            frames = self._pipeline.wait_for_frames(int(cfg.timeout * 1000))
        except RuntimeError as exc:
            raise CameraError(f"{self._name}: no frame within {cfg.timeout:g} s: "
                              f"{exc}") from exc
        if self._align is not None:
            try:
                frames = self._align.process(frames)
            except RuntimeError as exc:
                raise CameraError(f"{self._name}: cannot align the depth frame to the "
                                  f"colour frame: {exc}") from exc
        colour = frames.get_color_frame()
        if not colour:
            raise CameraError(f"{self._name}: frame set without a colour frame")
        rgb = np.array(colour.get_data(), dtype=np.uint8, copy=True)
        if rgb.shape != (cfg.height, cfg.width, 3):
            raise CameraError(f"{self._name}: colour frame is {rgb.shape}, expected "
                              f"({cfg.height}, {cfg.width}, 3)")
        depth = self._depth_metres(frames) if self._align is not None else None
        stamp = self._clock.now()
        pose = self._tool_pose() @ cfg.T_tool_camera
        return CameraFrame(rgb=rgb, cable_mask=self.segmenter.segment(rgb), ignore_mask=None,
                           intrinsics=self.intrinsics.copy(), camera_pose=pose,
                           timestamp=stamp, depth=depth)

    def _depth_metres(self, aligned: Any) -> npt.NDArray[np.float32]:
        """The aligned frame set's depth image [m], float32, NaN where it has none."""
        cfg, scale = self.config, self.depth_scale
        frame = aligned.get_depth_frame()
        if not frame or scale is None:
            raise CameraError(f"{self._name}: frame set without a depth frame")
        raw = np.array(frame.get_data(), dtype=np.uint16, copy=True)
        if raw.shape != (cfg.height, cfg.width):
            raise CameraError(f"{self._name}: aligned depth frame is {raw.shape}, expected "
                              f"({cfg.height}, {cfg.width})")
        depth = raw.astype(np.float32) * np.float32(scale)
        depth[raw == 0] = np.nan  # z16 value 0: no depth at this pixel
        return depth

    def close(self) -> None:
        """Stop the stream (safe to call twice)."""
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            finally:
                self._pipeline = None
                self._align = None
