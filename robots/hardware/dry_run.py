"""The dry run: tick a tree against the sim under the hardware cell's safety envelope.

`create_dry_run_cell` builds a sim cell whose geometry comes from the cell configuration
where the sim can take it (switch face centre, target port and port state, the arm
bases' positions) and wraps both arms in `EnvelopeGuardedArm` with each arm's limits
from the configuration, and the chopstick and gripper in guards checking the servo's
angle and speed limits and the gripper's force range. Every command the tree would send
to the real cell is checked; a violation stops that arm and fails the leaf that sent it,
and `violations()` lists them all for the report (`bt-run --dry-run`).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

import numpy as np

from bt_cable.backends import BackendOptions, create_backend
from bt_cable.errors import BackendError, BtCableError
from bt_cable.robots.collision import PredictedCollision
from bt_cable.robots.hardware.config import CellConfig, port_pose_world
from bt_cable.robots.hardware.safety import EnvelopeGuardedArm
from bt_cable.robots.interface import (
    Arm,
    Cell,
    ChopstickTool,
    ClearanceMeasurement,
    ClearanceProbe,
    Fault,
    FaultKind,
    Gripper,
    PortInfo,
)
from bt_cable.robots.pose import Pose

#: The backend the dry run builds its cell with (looked up in `bt_cable.backends.BACKENDS`).
SIM_BACKEND = "sim"

#: Yaw of both arm bases in the sim (their x axis points away from the switch) [rad].
SIM_BASE_YAW = np.pi


@dataclass(frozen=True)
class Violation:
    """One command the real cell would have refused.

    Attributes:
        time: Backend (sim) time [s].
        device: "chopstick arm", "gripper arm", "chopstick" or "gripper".
        check: What was checked ("workspace", "tcp_speed", "opening", ...).
        message: The full reason.
    """

    time: float
    device: str
    check: str
    message: str

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


class _Log:
    def __init__(self) -> None:
        self.items: list[Violation] = []


class GuardedChopstick(ChopstickTool):
    """The sim chopstick behind the hinge's configured angle and speed limits."""

    def __init__(self, tool: ChopstickTool, config: CellConfig, log: _Log, cell: Cell) -> None:
        self._tool = tool
        self._limits = config.hinge
        self._log = log
        self._cell = cell
        self.prong_length = tool.prong_length
        self._fault: Fault | None = None

    def set_opening(self, angle: float, *, speed: float) -> None:
        h = self._limits
        problem = ""
        if not h.min_angle <= angle <= h.max_angle:
            problem = (f"opening {angle:.4f} rad outside the servo's calibrated "
                       f"[{h.min_angle:.4f}, {h.max_angle:.4f}] rad")
        elif not 0.0 < speed <= h.max_speed:
            problem = f"opening speed {speed:.4f} rad/s outside (0, {h.max_speed:.4f}] rad/s"
        if problem:
            self._log.items.append(Violation(self._cell.clock.now(), "chopstick", "opening",
                                             f"chopstick: safety: {problem}"))
            self._fault = self._fault or Fault(FaultKind.SAFETY_ENVELOPE,
                                               f"chopstick: safety: {problem}",
                                               {"angle": angle, "speed": speed})
            return
        self._tool.set_opening(angle, speed=speed)

    def opening(self) -> float:
        return self._tool.opening()

    def target_opening(self) -> float:
        return self._tool.target_opening()

    def fault(self) -> Fault | None:
        return self._fault or self._tool.fault()


class GuardedGripper(Gripper):
    """The sim gripper behind the Robotiq's configured force range."""

    def __init__(self, gripper: Gripper, config: CellConfig, log: _Log, cell: Cell) -> None:
        self._gripper = gripper
        self._range = config.gripper.force_range
        self._log = log
        self._cell = cell

    def grip(self, *, force: float) -> None:
        lo, hi = self._range
        if not lo <= force <= hi:
            self._log.items.append(Violation(
                self._cell.clock.now(), "gripper", "force",
                f"gripper: safety: grip force {force:.1f} N outside the 2F-85's "
                f"[{lo:.0f}, {hi:.0f}] N (the real gripper would clamp it)"))
        self._gripper.grip(force=force)

    def release(self) -> None:
        self._gripper.release()

    def width(self) -> float:
        return self._gripper.width()

    def is_holding(self) -> bool:
        return self._gripper.is_holding()

    def fault(self) -> Fault | None:
        return self._gripper.fault()


class DryRunCell(Cell, ClearanceProbe):
    """A sim cell whose arms and tools are guarded by the hardware configuration.

    Args:
        sim: The sim cell (its physics, clock and camera are used as they are).
        config: The hardware cell configuration.
        notes: Differences between the configuration and what the sim could model.
    """

    def __init__(self, sim: Any, config: CellConfig, notes: list[str]) -> None:
        self.sim = sim
        self.config = config
        self.notes = list(notes)
        self._log = _Log()
        self._seen: dict[str, int] = {}
        self._last_refusal: tuple[str, tuple[float, ...]] | None = None
        self.chopstick_arm: EnvelopeGuardedArm
        self.gripper_arm: EnvelopeGuardedArm
        self.clock = sim.clock
        chop, grip = config.arms()
        self.chopstick_arm = EnvelopeGuardedArm(sim.chopstick_arm, chop.envelope())
        self.gripper_arm = EnvelopeGuardedArm(sim.gripper_arm, grip.envelope())
        self.chopstick = GuardedChopstick(sim.chopstick, config, self._log, self)
        self.gripper = GuardedGripper(sim.gripper, config, self._log, self)
        self.camera = sim.camera

    def _harvest(self) -> None:
        """Stamp the arm guards' new violations with the current time (that tick's)."""
        now = self.clock.now()
        for label, arm in (("chopstick arm", self.chopstick_arm),
                           ("gripper arm", self.gripper_arm)):
            seen = self._seen.get(label, 0)
            for v in arm.violations[seen:]:
                self._log.items.append(Violation(now, label, v.check, v.message))
            self._seen[label] = len(arm.violations)

    def violations(self) -> list[Violation]:
        """Every violation so far, in time order (arm checks and tool checks)."""
        self._harvest()
        return sorted(self._log.items, key=lambda v: v.time)

    def target_port(self) -> PortInfo:
        port: PortInfo = self.sim.target_port()
        return port

    def advance(self, dt: float) -> None:
        self._harvest()
        self.sim.advance(dt)

    def check_free_move(self, arm: Arm, target_world: Pose, *,
                        joint_space: bool) -> PredictedCollision | None:
        """The sim's check on the configured geometry; a refusal is also a violation."""
        collision: PredictedCollision | None = self.sim.check_free_move(
            arm, target_world, joint_space=joint_space)
        if collision is None:
            return None
        # A leaf takes a straight line where a joint-space path is refused: the real cell
        # would refuse the move only when neither is clear (logged once per target).
        if joint_space and self.sim.check_free_move(arm, target_world,
                                                    joint_space=False) is None:
            return collision
        label = "chopstick arm" if arm is self.chopstick_arm else "gripper arm"
        key = (label, tuple(float(v) for v in np.round(target_world.matrix().ravel(), 6)))
        if key != self._last_refusal:
            self._last_refusal = key
            self._log.items.append(Violation(self.clock.now(), label, "collision",
                                             collision.reason))
        return collision

    def health(self) -> Fault | None:
        fault: Fault | None = self.sim.health()
        return fault

    def safe_stop(self) -> None:
        self.sim.safe_stop()

    def close(self) -> None:
        self.sim.close()

    def measure_clearance(self, *, region_width: float,
                          region_height: float) -> ClearanceMeasurement:
        measurement: ClearanceMeasurement = self.sim.measure_clearance(
            region_width=region_width, region_height=region_height)
        return measurement

    def describe(self) -> dict[str, Any]:
        data: dict[str, Any] = dict(self.sim.describe())
        data["backend"] = "hardware dry run (sim)"
        data["cell"] = self.config.describe()
        data["dry_run"] = {"violations": [v.to_dict() for v in self.violations()],
                           "notes": list(self.notes)}
        return data


def _xyz(v: Any) -> tuple[float, float, float]:
    return float(v[0]), float(v[1]), float(v[2])


def create_dry_run_cell(config: CellConfig, options: BackendOptions) -> DryRunCell:
    """Build the guarded sim cell of a hardware configuration.

    Args:
        config: The hardware cell configuration.
        options: The run's options: seed, scene preset, cables... (the geometry that the
            configuration gives overrides the preset's).

    Raises:
        BackendError: The sim cannot model the configured geometry, or fails to build.
    """
    notes: list[str] = []
    task = config.task
    port_state = options.port_state or task.port_state
    chop, grip = config.arms()
    for setup in (chop, grip):
        base = setup.arm.base_pose_world
        yaw = float(np.arctan2(base.rotation[1, 0], base.rotation[0, 0]))
        tilt = float(np.degrees(np.arccos(np.clip(base.rotation[2, 2], -1.0, 1.0))))
        if abs(np.angle(np.exp(1j * (yaw - SIM_BASE_YAW)))) > 1e-3 or tilt > 0.1:
            notes.append(f"{setup.arm.name} arm: the sim mounts the base at yaw 180 deg, "
                         f"upright; the configured base has yaw {np.degrees(yaw):.1f} deg, "
                         f"tilt {tilt:.1f} deg (positions are taken from the configuration)")
    geometry = {"switch_face_center": task.switch_face_center,
                "target_port": task.target_port,
                "chopstick_base": _xyz(chop.arm.base_pose_world.translation),
                "gripper_base": _xyz(grip.arm.base_pose_world.translation)}
    try:  # through the backend table, as any other caller: robots/ never imports sim/
        sim: Any = create_backend(SIM_BACKEND, dataclasses.replace(
            options, port_state=port_state, extra=geometry))
    except BtCableError as exc:
        raise BackendError(f"dry run: the sim cannot build the configured cell: {exc}") \
            from exc
    configured = port_pose_world(task)
    dp, dr = configured.error_to(sim.spec.target_pose_world)
    if dp > 1e-6 or dr > 1e-6:
        notes.append(f"task.port_pose differs from the sim's port {task.target_port} by "
                     f"{dp * 1000:.1f} mm and {np.degrees(dr):.2f} deg (the sim uses its own)")
    return DryRunCell(sim, config, notes)
