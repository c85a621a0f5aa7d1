"""Seeing the robots: MP4 videos of the sim cameras (`--video`) and MuJoCo's viewer (`--show`).

Threads. `VideoRecorder.tick` runs on the tick thread: the frames must show the physics
state of that tick, so it renders there (one offscreen render per camera per frame) and
hands the pixels to an encoder thread per camera, which pipes them into ffmpeg (the
binary that imageio-ffmpeg ships). Frames are taken on the backend clock, one every
1/fps [s] of sim time, so video time = backend time - `t0` and the viewer can seek the
video to the scrubber's time. video.json in the run folder lists the files.
"""

from __future__ import annotations

import json
import queue
import threading
import time as wall
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bt_cable.errors import ConfigurationError
from bt_cable.recording.run_folder import write_atomic
from bt_cable.recording.snapshot import TickTracker
from bt_cable.recording.tick_log import TickEvent
from bt_cable.view.run_data import VIDEO_INDEX

if TYPE_CHECKING:
    from bt_cable.recording.run_record import RunRecord

OVERVIEW_CAMERA = "overview"
_END = None


class _Encoder:
    """One MP4 file fed from a queue by its own thread."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        # here: optional extra [video]: only a video recording needs ffmpeg
        import imageio_ffmpeg

        self.path = path
        self.frames = 0
        self.error: str | None = None
        self._queue: queue.Queue[Any] = queue.Queue(maxsize=64)
        self._writer = imageio_ffmpeg.write_frames(
            str(path), size, fps=fps, codec="libx264", pix_fmt_out="yuv420p", quality=6,
            macro_block_size=2, ffmpeg_log_level="error",
            output_params=["-movflags", "+faststart"])
        self._writer.send(None)  # starts ffmpeg
        self._thread = threading.Thread(target=self._run, name=f"bt-video {path.name}",
                                        daemon=True)
        self._thread.start()

    def put(self, frame: Any, repeat: int) -> None:
        self._queue.put((frame, repeat))

    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is _END:
                break
            frame, repeat = item
            if self.error is not None:
                continue
            try:
                for _ in range(repeat):
                    self._writer.send(frame)
                    self.frames += 1
            except Exception as exc:  # ffmpeg died: keep the run going, report at the end
                self.error = f"{type(exc).__name__}: {exc}"
        try:
            self._writer.close()
        except Exception as exc:
            self.error = self.error or f"{type(exc).__name__}: {exc}"

    def close(self) -> None:
        if self._thread.is_alive():
            self._queue.put(_END)
            self._thread.join()


class VideoRecorder:
    """A Recorder filming the overview and wrist cameras of a sim cell.

    Args:
        cell: The sim cell (has `model`, `data` and the wrist camera's name in `spec`).
        folder: The run folder; writes video_<camera>.mp4 and video.json.
        fps: Frames per second of backend time [Hz].
        size: (width, height) [px].
        cameras: Camera names; default the overview camera and the wrist camera.

    Raises:
        ConfigurationError: The cell is not a sim cell, a camera is missing, or the size
            is odd or exceeds the model's offscreen buffer.
    """

    def __init__(self, cell: Any, folder: Path, *, fps: float = 25.0,
                 size: tuple[int, int] = (640, 480),
                 cameras: Sequence[str] | None = None) -> None:
        model, data = getattr(cell, "model", None), getattr(cell, "data", None)
        if model is None or data is None:
            raise ConfigurationError("--video needs the sim backend (a MuJoCo model)")
        # here: mujoco is heavy: bt-view replays and hardware runs never load it
        import mujoco

        if cameras is None:
            wrist = getattr(getattr(cell, "spec", None), "camera", None)
            cameras = [OVERVIEW_CAMERA, *([wrist] if wrist else [])]
        for name in cameras:
            if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name) < 0:
                raise ConfigurationError(f"--video: the scene has no camera {name!r}")
        width, height = size
        if width % 2 or height % 2:
            raise ConfigurationError(f"--video-size {width}x{height}: width and height must be "
                                     "even (H.264, yuv420p)")
        buffer = (model.vis.global_.offwidth, model.vis.global_.offheight)
        if width > buffer[0] or height > buffer[1]:
            raise ConfigurationError(f"--video-size {width}x{height} exceeds the scene's "
                                     f"offscreen buffer {buffer[0]}x{buffer[1]}")
        self.model, self.data = model, data
        self.folder = Path(folder)
        self.fps = float(fps)
        self.size = (int(width), int(height))
        self.cameras = list(cameras)
        self._renderer: Any = None
        self._encoders: dict[str, _Encoder] = {}
        self._next_frame = 0  # index of the next frame slot
        self.t0: float | None = None
        self.render_s = 0.0  # tick-thread time spent rendering [s]

    def start(self, tracker: TickTracker) -> None:
        """Open the renderer and one encoder per camera."""
        # here: mujoco is heavy: bt-view replays and hardware runs never load it
        import mujoco

        self._renderer = mujoco.Renderer(self.model, self.size[1], self.size[0])
        for name in self.cameras:
            self._encoders[name] = _Encoder(self.folder / f"video_{name}.mp4", self.size,
                                            self.fps)

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        """Render every camera when a frame slot of backend time has passed."""
        if self.t0 is None:
            self.t0 = time
        due = int((time - self.t0) * self.fps + 1e-6) + 1 - self._next_frame
        if due <= 0 or self._renderer is None:
            return
        began = wall.perf_counter()
        self._next_frame += due
        for name, encoder in self._encoders.items():
            self._renderer.update_scene(self.data, camera=name)
            encoder.put(self._renderer.render().copy(), due)
        self.render_s += wall.perf_counter() - began

    def finish(self, record: RunRecord) -> None:
        """Close the videos and write video.json."""
        self.close()

    def close(self) -> None:
        """Flush the encoders and write video.json; safe to call twice."""
        if not self._encoders:
            return
        encoders, self._encoders = self._encoders, {}
        for encoder in encoders.values():
            encoder.close()
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        videos = [{"camera": name, "file": enc.path.name, "fps": self.fps,
                   "t0": self.t0 if self.t0 is not None else 0.0, "width": self.size[0],
                   "height": self.size[1], "frames": enc.frames,
                   **({"error": enc.error} if enc.error else {})}
                  for name, enc in encoders.items()]
        write_atomic(self.folder / VIDEO_INDEX,
                     json.dumps({"videos": videos, "render_s": self.render_s}, indent=2) + "\n")


class PassiveViewer:
    """A Recorder showing the running scene in MuJoCo's passive viewer (needs a display).

    Args:
        cell: The sim cell.

    Raises:
        ConfigurationError: Not a sim cell, or the viewer cannot open.
    """

    def __init__(self, cell: Any) -> None:
        self.model, self.data = getattr(cell, "model", None), getattr(cell, "data", None)
        if self.model is None or self.data is None:
            raise ConfigurationError("--show needs the sim backend (a MuJoCo model)")
        self._handle: Any = None

    def start(self, tracker: TickTracker) -> None:
        # here: mujoco.viewer needs a display: only for --show
        import mujoco.viewer

        try:
            self._handle = mujoco.viewer.launch_passive(self.model, self.data)
        except Exception as exc:
            raise ConfigurationError(f"--show: cannot open the MuJoCo viewer: {exc}") from None

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        """Copy the scene into the viewer while its window is open."""
        handle = self._handle
        if handle is not None and handle.is_running():
            handle.sync()

    def finish(self, record: RunRecord) -> None:
        """Leave the window open until close."""

    def close(self) -> None:
        if self._handle is not None:
            self._handle.close()
            self._handle = None
