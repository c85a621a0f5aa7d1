"""Test doubles for the runner, recording and CLI tests: a minimal cell and scripted leaves."""

from __future__ import annotations

from typing import Any

import numpy as np
import py_trees

from bt_cable.backends import BackendOptions
from bt_cable.leaf import Leaf, Status
from bt_cable.params import LENGTH, Param
from bt_cable.robots.interface import (
    CameraFrame,
    Cell,
    ChopstickTool,
    Clock,
    Fault,
    FaultKind,
    PortInfo,
)
from bt_cable.robots.pose import Pose


class ManualClock(Clock):
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t


class KinematicChopstick(ChopstickTool):
    """Opening moves toward the target at the commanded speed; `stuck` freezes it."""

    prong_length = 0.1

    def __init__(self) -> None:
        self._opening = 0.0
        self._target = 0.0
        self._speed = 0.0
        self.stuck = False

    def set_opening(self, angle: float, *, speed: float) -> None:
        self._target, self._speed = angle, speed

    def opening(self) -> float:
        return self._opening

    def target_opening(self) -> float:
        return self._target

    def fault(self) -> Fault | None:
        return None

    def advance(self, dt: float) -> None:
        if self.stuck:
            return
        step = self._speed * dt
        delta = self._target - self._opening
        self._opening = (self._target if abs(delta) <= step
                         else self._opening + float(np.sign(delta)) * step)


class NoopCell(Cell):
    """A cell whose only moving part is the chopstick hinge; scripted faults and interrupts.

    Args:
        fault_at: Backend time [s] from which health() reports a fault.
        interrupt_at: Backend time [s] at which advance() raises KeyboardInterrupt.
        raise_at: Backend time [s] at which advance() raises RuntimeError.
    """

    def __init__(self, fault_at: float | None = None, interrupt_at: float | None = None,
                 raise_at: float | None = None) -> None:
        self.clock = ManualClock()
        self.chopstick = KinematicChopstick()
        self.fault_at = fault_at
        self.interrupt_at = interrupt_at
        self.raise_at = raise_at
        self.safe_stops = 0
        self.advances: list[float] = []

    def target_port(self) -> PortInfo:
        return PortInfo(Pose.identity(), 0.014, 0.009, False)

    def advance(self, dt: float) -> None:
        t = self.clock.t
        if self.interrupt_at is not None and t >= self.interrupt_at - 1e-9:
            raise KeyboardInterrupt
        if self.raise_at is not None and t >= self.raise_at - 1e-9:
            raise RuntimeError("physics diverged (test)")
        self.advances.append(dt)
        self.chopstick.advance(dt)
        self.clock.t = t + dt

    def health(self) -> Fault | None:
        if self.fault_at is not None and self.clock.t >= self.fault_at - 1e-9:
            return Fault(FaultKind.PROTECTIVE_STOP, "protective stop (test)", {"fz": -42.0})
        return None

    def safe_stop(self) -> None:
        self.safe_stops += 1


def create_backend(options: BackendOptions) -> Cell:
    """Factory with the backend signature (for CLI tests)."""
    cell = NoopCell()
    if options.extra.get("stuck"):
        cell.chopstick.stuck = True
    return cell


class Scripted(Leaf):
    """A leaf following a script per activation: 'R' running, 'S' success, 'F' failure, 'X' raise.

    `scripts[k]` is used for activation k (the last one repeats); one letter per tick.
    """

    NODE_TYPE = "Scripted"
    PARAMS = (
        Param("depth", unit=LENGTH, default=0.05, doc="how deep [m]"),
        Param("direction", choices=("left", "right"), default="left", doc="which way"),
    )

    def __init__(self, name: str, *scripts: str, reason: str = "it failed",
                 evidence: dict[str, float] | None = None,
                 params: dict[str, Any] | None = None) -> None:
        super().__init__(name, params)
        self.scripts = scripts or ("S",)
        self.reason = reason
        self.evidence = evidence or {}
        self.activations = 0
        self.halts = 0
        self.setup_kwargs: dict[str, Any] = {}
        self._step = 0

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self.setup_kwargs = kwargs

    def start(self) -> Status:
        self.activations += 1
        self._step = 0
        return Status.RUNNING

    def step(self) -> Status:
        script = self.scripts[min(self.activations - 1, len(self.scripts) - 1)]
        letter = script[min(self._step, len(script) - 1)]
        self._step += 1
        self.measure(step=self._step)
        if letter == "S":
            return self.succeed(f"{self.name} done", **self.evidence)
        if letter == "F":
            return self.fail(f"{self.reason} (attempt {self.activations})", **self.evidence)
        if letter == "X":
            raise RuntimeError(f"{self.name} blew up")
        if letter == "K":
            raise KeyboardInterrupt
        return Status.RUNNING

    def halt(self) -> None:
        self.halts += 1


class Camera(Leaf):
    """Finishes at once, keeping a tiny camera frame like IsPortClear does."""

    NODE_TYPE = "CameraCheck"

    def __init__(self, name: str) -> None:
        super().__init__(name)
        self.last_frame: CameraFrame | None = None
        self.last_region_mask: np.ndarray | None = None

    def step(self) -> Status:
        rgb = np.zeros((8, 12, 3), dtype=np.uint8)
        rgb[..., 0] = 200  # red
        mask = np.zeros((8, 12), dtype=bool)
        mask[2:4, 3:9] = True
        self.last_frame = CameraFrame(rgb, mask, None, np.eye(3), Pose.identity(), self.now())
        self.last_region_mask = ~mask
        return self.fail("port occluded", occlusion=0.2)


def seq(name: str, *children: py_trees.behaviour.Behaviour,
        memory: bool = True) -> py_trees.composites.Sequence:
    return py_trees.composites.Sequence(name=name, memory=memory, children=list(children))


def fallback(name: str, *children: py_trees.behaviour.Behaviour) -> py_trees.composites.Selector:
    return py_trees.composites.Selector(name=name, memory=True, children=list(children))


def create_stuck_backend(options: BackendOptions) -> Cell:
    """Factory of a cell whose chopstick hinge never moves."""
    cell = NoopCell()
    cell.chopstick.stuck = True
    return cell


def create_broken_backend(options: BackendOptions) -> Cell:
    """Factory that fails like a backend whose simulator cannot start."""
    raise OSError("no display")
