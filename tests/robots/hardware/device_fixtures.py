"""Helpers of the device tests: labelled sim frames rendered in a child process.

The parent test process may have imported mujoco before `MUJOCO_GL=egl` was set (other
conftests import it), and mujoco picks its GL backend at import; a child process with
the variable set renders headless regardless.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

from bt_cable.robots.interface import Arm, Fault, MotionState
from bt_cable.robots.pose import Pose

SEEDS = (0, 1, 2, 3)
CAMERAS = ("clearance_eval", "overview")
REGION = (0.03, 0.015)  # clearance region width x height [m]


def render_labelled_frames(out: Path) -> list[dict[str, Any]]:
    """Render RGB + ground-truth cable masks of small scenes; one dict per frame."""
    env = dict(os.environ, MUJOCO_GL="egl")
    subprocess.run([sys.executable, __file__, str(out)], check=True, env=env, timeout=300)
    data = np.load(out)
    frames = []
    for seed in SEEDS:
        for name in CAMERAS:
            key = f"{seed}_{name}"
            region = data[f"region_{key}"] if name == "clearance_eval" else None
            frames.append({"seed": seed, "camera": name, "rgb": data[f"rgb_{key}"],
                           "mask": data[f"mask_{key}"], "region": region})
    return frames


def _render(out: str) -> None:
    from bt_cable.perception.clearance import clearance_region_mask
    from bt_cable.sim.render import SegmentationCamera
    from bt_cable.sim.scene import SceneConfig, build, generate_scene
    from bt_cable.sim.scene.cell import settle

    arrays: dict[str, np.ndarray] = {}
    for seed in SEEDS:
        spec = generate_scene(SceneConfig(preset="small"), np.random.default_rng(seed))
        model, data = build(spec)
        settle(model, data, 0.2)
        for name in CAMERAS:
            cam = SegmentationCamera(model, name, 320, 240)
            try:
                frame = cam.render(data)
                key = f"{seed}_{name}"
                assert frame.rgb is not None
                arrays[f"rgb_{key}"] = frame.rgb
                arrays[f"mask_{key}"] = frame.cable_mask
                if name == "clearance_eval":
                    arrays[f"region_{key}"] = clearance_region_mask(
                        spec.target_pose_world, *REGION, cam.intrinsics,
                        cam.camera_pose(data), (240, 320))
            finally:
                cam.close()
    np.savez_compressed(out, **arrays)


def fake_realsense(image: np.ndarray, depth: np.ndarray | None = None,
                   depth_scale: float = 1e-4, fail_depth_start: bool = False) -> Any:
    """Just enough of pyrealsense2's API for the camera's own logic.

    Args:
        image: The colour frame (HxWx3).
        depth: The raw z16 depth frame that aligning to colour gives (HxW, in depth
            units); None: 1000 units everywhere. The unaligned frame set's depth frame
            is of another size, so only an aligned one fits the colour image.
        depth_scale: Metres per depth unit, as the depth sensor reports it.
        fail_depth_start: The pipeline refuses to start when a depth stream is enabled.

    The module records what the camera asked of it: `rs.aligned_to` (the stream each
    `rs.align` was made for) and `rs.configs` (each config's enable_* calls); the frame
    sets it delivers are `rs.frameset` (from the pipeline) and `rs.aligned_frameset`.
    """
    aligned_raw = (np.full(image.shape[:2], 1000, np.uint16) if depth is None
                   else np.asarray(depth, dtype=np.uint16))
    intr = SimpleNamespace(fx=400.0, fy=401.0, ppx=159.5, ppy=119.5, coeffs=[0.1, 0, 0, 0, 0])
    sensor = SimpleNamespace(get_depth_scale=lambda: depth_scale)
    profile = SimpleNamespace(
        get_stream=lambda s: SimpleNamespace(
            as_video_stream_profile=lambda: SimpleNamespace(get_intrinsics=lambda: intr)),
        get_device=lambda: SimpleNamespace(first_depth_sensor=lambda: sensor))
    colour = SimpleNamespace(get_data=lambda: image)
    # The depth imager's own view: another size than colour until aligned.
    unaligned_depth = SimpleNamespace(get_data=lambda: np.ones((7, 9), np.uint16))
    aligned_depth = SimpleNamespace(get_data=lambda: aligned_raw)
    frames = SimpleNamespace(get_color_frame=lambda: colour,
                             get_depth_frame=lambda: unaligned_depth)
    aligned = SimpleNamespace(get_color_frame=lambda: colour,
                              get_depth_frame=lambda: aligned_depth)
    aligned_to: list[Any] = []
    configs: list[Any] = []

    class Pipeline:
        stopped = False

        def start(self, config: Any) -> Any:
            if fail_depth_start and any(c[:2] == ("stream", "depth") for c in config.calls):
                raise RuntimeError("Couldn't resolve requests")
            return profile

        def wait_for_frames(self, timeout_ms: int) -> Any:
            return frames

        def stop(self) -> None:
            Pipeline.stopped = True

    class Config:
        def __init__(self) -> None:
            self.calls: list[tuple[Any, ...]] = []
            configs.append(self)

        def enable_device(self, serial: str) -> None:
            self.calls.append(("device", serial))

        def enable_stream(self, *args: Any) -> None:
            self.calls.append(("stream", *args))

    class Align:
        def __init__(self, align_to: Any) -> None:
            aligned_to.append(align_to)
            self.align_to = align_to

        def process(self, frameset: Any) -> Any:
            assert frameset is frames
            return aligned

    return SimpleNamespace(pipeline=Pipeline, config=Config, align=Align,
                           stream=SimpleNamespace(color="color", depth="depth"),
                           format=SimpleNamespace(rgb8="rgb8", z16="z16"),
                           aligned_to=aligned_to, configs=configs, frameset=frames,
                           aligned_frameset=aligned)


class FakeArm(Arm):
    """An arm double for the cell's own logic (the UR arm has its own tests).

    Records the commands it gets; `fault()` reports `fault_now`.
    """

    def __init__(self, name: str, pose: Pose | None = None) -> None:
        self.name = name
        self.pose = pose or Pose.from_translation([0.4, 0.0, 0.3])
        self.calls: list[str] = []
        self.fault_now: Fault | None = None
        self.closed = False
        self.stop_raises = False

    def tool_pose(self) -> Pose:
        return self.pose

    def move_tool(self, target_world: Pose, *, linear_speed: float,
                  angular_speed: float) -> None:
        self.calls.append("move_tool")

    def move_tool_joint_space(self, target_world: Pose, *, linear_speed: float,
                              angular_speed: float) -> None:
        self.calls.append("move_tool_joint_space")

    def servo_twist(self, twist_tool: Any) -> None:
        self.calls.append("servo_twist")

    def motion_state(self) -> MotionState:
        return MotionState.IDLE

    def wrench_tool(self) -> Any:
        return np.zeros(6)

    def stop(self) -> None:
        self.calls.append("stop")
        if self.stop_raises:
            raise OSError("controller gone")

    def fault(self) -> Fault | None:
        return self.fault_now

    def close(self) -> None:
        self.closed = True


if __name__ == "__main__":
    _render(sys.argv[1])
