"""The wrist camera: an Intel RealSense D405 colour stream, segmented into a cable mask.

`pyrealsense2` is optional (the `realsense` extra; wheels exist for x86-64 Linux, not for
aarch64) and imported only when a camera is started. Each `capture` waits for the next
colour frame, segments it with `perception.segmentation.CableSegmenter`, and returns a
`CameraFrame` with the device's intrinsics and the camera pose from the arm's measured
tool pose and the hand-eye calibration (T_tool_camera).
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
        fps: Frame rate [Hz].
        timeout: Longest wait for one frame [s].
        T_tool_camera: Hand-eye calibration: the camera's optical frame (+z forward, +x
            right, +y down) in the tool frame of the arm it is mounted on.
    """

    serial: str = ""
    width: int = 640
    height: int = 480
    fps: int = 30
    timeout: float = 1.0
    T_tool_camera: Pose = field(default_factory=Pose.identity)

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
        self.intrinsics: Array | None = None
        self.distortion: tuple[float, ...] = ()

    def start(self) -> None:
        """Open the device and start the colour stream; read its intrinsics.

        Raises:
            CameraError: pyrealsense2 missing, no such device, or the stream fails.
        """
        rs = self._rs if self._rs is not None else import_realsense()
        self._rs = rs
        cfg = self.config
        config = rs.config()
        if cfg.serial:
            config.enable_device(cfg.serial)
        config.enable_stream(rs.stream.color, cfg.width, cfg.height, rs.format.rgb8, cfg.fps)
        pipeline = rs.pipeline()
        try:
            profile = pipeline.start(config)
        except RuntimeError as exc:
            raise CameraError(f"cannot start RealSense {cfg.serial or '(any)'} colour stream "
                              f"{cfg.width}x{cfg.height} at {cfg.fps} Hz: {exc}") from exc
        intr = profile.get_stream(rs.stream.color).as_video_stream_profile().get_intrinsics()
        self.intrinsics = intrinsics_matrix(intr.fx, intr.fy, intr.ppx, intr.ppy)
        self.distortion = tuple(float(c) for c in intr.coeffs)
        self._pipeline = pipeline

    def capture(self) -> CameraFrame:
        if self._pipeline is None or self.intrinsics is None:
            raise CameraError("RealSense camera not started (call start())")
        try:
            frames = self._pipeline.wait_for_frames(int(self.config.timeout * 1000))
        except RuntimeError as exc:
            raise CameraError(f"RealSense {self.config.serial or '(any)'}: no frame within "
                              f"{self.config.timeout:g} s: {exc}") from exc
        colour = frames.get_color_frame()
        if not colour:
            raise CameraError(f"RealSense {self.config.serial or '(any)'}: frame set without "
                              f"a colour frame")
        rgb = np.array(colour.get_data(), dtype=np.uint8, copy=True)
        if rgb.shape != (self.config.height, self.config.width, 3):
            raise CameraError(f"RealSense colour frame is {rgb.shape}, expected "
                              f"({self.config.height}, {self.config.width}, 3)")
        stamp = self._clock.now()
        pose = self._tool_pose() @ self.config.T_tool_camera
        return CameraFrame(rgb=rgb, cable_mask=self.segmenter.segment(rgb), ignore_mask=None,
                           intrinsics=self.intrinsics.copy(), camera_pose=pose,
                           timestamp=stamp)

    def close(self) -> None:
        """Stop the stream (safe to call twice)."""
        if self._pipeline is not None:
            try:
                self._pipeline.stop()
            finally:
                self._pipeline = None
