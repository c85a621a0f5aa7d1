"""Simulated tools and sensors: the clock, the chopstick servo, the gripper, the wrist camera."""

from __future__ import annotations

import mujoco
import numpy as np

from bt_cable.errors import BackendError
from bt_cable.robots.interface import Camera, CameraFrame, ChopstickTool, Clock, Fault, Gripper
from bt_cable.sim.render import SegmentationCamera
from bt_cable.sim.scene.tools import GRIPPER_STROKE, MAX_OPENING, PRONG_LENGTH


class SimClock(Clock):
    """Simulation time of a MuJoCo state."""

    def __init__(self, data: mujoco.MjData) -> None:
        self._data = data

    def now(self) -> float:
        return float(self._data.time)


class SimChopstick(ChopstickTool):
    """The chopstick servo: its position command moves toward the target at the set speed."""

    prong_length = PRONG_LENGTH

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, actuator: str,
                 hinge_joint: str) -> None:
        self._data = data
        self._act = model.actuator(actuator).id
        self._qadr = int(model.joint(hinge_joint).qposadr[0])
        self._target = float(data.ctrl[self._act])
        self._speed = 1.0

    def set_opening(self, angle: float, *, speed: float) -> None:
        if not 0.0 <= angle <= MAX_OPENING:
            raise BackendError(f"opening must be in [0, {MAX_OPENING:.3f}] rad, got {angle}")
        if not speed > 0.0:
            raise BackendError(f"opening speed must be > 0 rad/s, got {speed}")
        self._target = float(angle)
        self._speed = float(speed)

    def opening(self) -> float:
        return float(self._data.qpos[self._qadr])

    def target_opening(self) -> float:
        return self._target

    def control(self, dt: float) -> None:
        """Rate-limit the servo command toward the target for the next step of `dt` [s]."""
        ctrl = float(self._data.ctrl[self._act])
        step = self._speed * dt
        self._data.ctrl[self._act] = ctrl + float(np.clip(self._target - ctrl, -step, step))

    def fault(self) -> Fault | None:
        return None


class SimGripper(Gripper):
    """The parallel gripper (finger separation servo on a tendon)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, actuator: str,
                 finger_joints: tuple[str, ...], object_width: float) -> None:
        self._data = data
        self._act = model.actuator(actuator).id
        self._qadr = [int(model.joint(j).qposadr[0]) for j in finger_joints]
        self._object_width = object_width

    def grip(self, *, force: float) -> None:
        self._data.ctrl[self._act] = 0.0

    def release(self) -> None:
        self._data.ctrl[self._act] = GRIPPER_STROKE

    def width(self) -> float:
        return float(sum(self._data.qpos[a] for a in self._qadr))

    def is_holding(self) -> bool:
        return abs(self.width() - self._object_width) < 2e-3

    def fault(self) -> Fault | None:
        return None


class SimCamera(Camera):
    """The wrist camera: RGB, depth (a D405 has both) and cable segmentation from MuJoCo's
    segmentation pass."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, camera: str, *,
                 width: int, height: int, ignore_cable: int | None) -> None:
        self._model = model
        self._data = data
        self._camera = SegmentationCamera(model, camera, width=width, height=height)
        self._ignore = ignore_cable

    def capture(self) -> CameraFrame:
        mujoco.mj_forward(self._model, self._data)
        frame = self._camera.render(self._data, ignore_cable=self._ignore, rgb=True,
                                    depth=True)
        assert frame.rgb is not None
        return CameraFrame(rgb=frame.rgb, cable_mask=frame.cable_mask,
                           ignore_mask=frame.ignore_mask,
                           intrinsics=self._camera.intrinsics,
                           camera_pose=self._camera.camera_pose(self._data),
                           timestamp=float(self._data.time), depth=frame.depth)

    def close(self) -> None:
        self._camera.close()
