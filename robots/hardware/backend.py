"""The hardware backend: the real dual-UR5e cell behind the robot abstraction.

`create_backend(options)` reads the cell configuration named by
`options.extra["cell_config"]` (`bt-run --backend hardware --cell cell.yaml`), connects
both UR5e arms (ur_rtde, each behind its safety envelope), the Robotiq 2F-85 (URCap
socket), the chopstick's Dynamixel servo and the RealSense wrist camera, and returns a
`HardwareCell`. Its clock is the wall clock; `advance(dt)` sleeps to the next tick.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

from bt_cable.backends import BackendOptions
from bt_cable.errors import BackendError, BtCableError
from bt_cable.perception.segmentation import CableSegmenter, SegmentationCalibration
from bt_cable.robots.collision import PredictedCollision
from bt_cable.robots.hardware.config import (
    CellConfig,
    load_cell_config,
    port_opening,
    port_pose_world,
)
from bt_cable.robots.hardware.dry_run import create_dry_run_cell
from bt_cable.robots.hardware.dynamixel_hinge import DynamixelHinge
from bt_cable.robots.hardware.move_check import HardwareMoveChecker
from bt_cable.robots.hardware.realsense import RealSenseCamera
from bt_cable.robots.hardware.robotiq import RobotiqGripper
from bt_cable.robots.hardware.safety import SafetyEnvelope
from bt_cable.robots.hardware.ur_arm import UrArmConfig, UrRtdeArm
from bt_cable.robots.interface import Arm, Cell, Clock, Fault, FaultKind, PortInfo
from bt_cable.robots.pose import Pose
from bt_cable.task import check_port_state

log = logging.getLogger(__name__)

#: What the run record says about the occupied port's own cable on the real cell.
OWN_CABLE_COUNTED = ("counted as occlusion: the colour segmentation cannot tell the "
                     "port's own cable from the others (docs/results.md, 'Occupied ports "
                     "on the real cell')")

#: Keys of `BackendOptions.extra` the hardware backend accepts.
EXTRA_KEYS = ("cell_config", "dry_run")

#: Kinds of arm fault that end the run: an emergency stop (only a person can clear it)
#: and an error in the arm driver's own servo thread. The others, a lost link and an
#: RTDE watchdog stop included, are the running leaf's to report: a `RecoverArm` can
#: bring the arm back (`UrRtdeArm.recover` reconnects), and a tree without one fails.
CELL_FAULTS = frozenset({FaultKind.EMERGENCY_STOP, FaultKind.SERVO_THREAD})


class WallClock(Clock):
    """Monotonic wall time since the cell was created [s]."""

    def __init__(self) -> None:
        self._start = time.monotonic()

    def now(self) -> float:
        return time.monotonic() - self._start


class ArmFactory(Protocol):
    """Builds and connects one arm (default: H1's `UrRtdeArm`)."""

    def __call__(self, config: UrArmConfig, envelope: SafetyEnvelope, clock: Clock) -> Arm:
        ...


def _ur_arm(config: UrArmConfig, envelope: SafetyEnvelope, clock: Clock) -> Arm:
    return UrRtdeArm(config, envelope, clock)


@dataclass
class TickStats:
    """How well `advance` kept the tick rate.

    Attributes:
        ticks: Calls to advance.
        overruns: Ticks that started later than their deadline by more than one period.
        worst_lateness: Largest lateness at a deadline [s].
    """

    ticks: int = 0
    overruns: int = 0
    worst_lateness: float = 0.0


@dataclass
class Devices:
    """The connected devices of a cell (what `HardwareCell` owns and closes)."""

    chopstick_arm: Arm
    gripper_arm: Arm
    gripper: RobotiqGripper
    chopstick: DynamixelHinge
    camera: RealSenseCamera
    stop_errors: list[str] = field(default_factory=list)


class HardwareCell(Cell):
    """The real cell.

    Args:
        config: The cell configuration.
        devices: The connected devices.
        clock: The wall clock they share.
        port_state: "empty" or "occupied" (overrides the configuration's).
        sleep: Sleep function of `advance` (tests may pass their own).
        move_checker: The free-move check on the configured geometry (built at the first
            free move if None; `connect_cell` builds it while connecting).
    """

    gripper: RobotiqGripper
    chopstick: DynamixelHinge
    camera: RealSenseCamera

    def __init__(self, config: CellConfig, devices: Devices, clock: Clock, *,
                 port_state: str | None = None,
                 sleep: Callable[[float], None] = time.sleep,
                 move_checker: HardwareMoveChecker | None = None) -> None:
        self.config = config
        self.devices = devices
        self.clock = clock
        self.chopstick_arm = devices.chopstick_arm
        self.gripper_arm = devices.gripper_arm
        self.gripper = devices.gripper
        self.chopstick = devices.chopstick
        self.camera = devices.camera
        self._sleep = sleep
        self._deadline: float | None = None
        self.tick_stats = TickStats()
        width, height = port_opening()
        state = port_state or config.task.port_state
        self._port = PortInfo(pose_world=port_pose_world(config.task), width=width,
                              height=height, occupied=state == "occupied")
        if self._port.occupied:
            log.warning("occupied target port: its own cable is %s", OWN_CABLE_COUNTED)
        self._fault: Fault | None = None
        self._closed = False
        self._move_checker = move_checker

    def target_port(self) -> PortInfo:
        return self._port

    def check_free_move(self, arm: Arm, target_world: Pose, *,
                        joint_space: bool) -> PredictedCollision | None:
        """Check the move on the configured cell's geometry (`move_check`)."""
        if self._move_checker is None:
            self._move_checker = HardwareMoveChecker(self.config)
        return self._move_checker.check((self.chopstick_arm, self.gripper_arm), arm,
                                        target_world, joint_space=joint_space)

    def advance(self, dt: float) -> None:
        """Sleep until the next tick, `dt` [s] after the previous one's deadline.

        A tick that comes later than a whole period after its deadline is an overrun:
        the schedule restarts from now instead of trying to catch up.
        """
        if not dt > 0:
            raise BackendError(f"advance: dt must be > 0 s, got {dt}")
        now = self.clock.now()
        deadline = (self._deadline if self._deadline is not None else now) + dt
        lateness = now - deadline
        stats = self.tick_stats
        stats.ticks += 1
        stats.worst_lateness = max(stats.worst_lateness, lateness)
        if lateness > dt:
            stats.overruns += 1
            deadline = now
        elif deadline > now:
            self._sleep(deadline - now)
        self._deadline = deadline

    def health(self) -> Fault | None:
        """A lost link to the gripper or the servo, or an arm's e-stop, ends the run.

        An arm's other faults (a lost link, stale data, a command timeout, an RTDE
        watchdog stop, a protective stop, IK, safety envelope) are the running leaf's
        to report, and `RecoverArm` may clear them.
        """
        if self._fault is not None:
            return self._fault
        for arm in (self.chopstick_arm, self.gripper_arm):
            fault = arm.fault()
            if fault is not None and fault.kind in CELL_FAULTS:
                self._fault = Fault(fault.kind, f"{arm.name} arm: {fault.reason}",
                                    dict(fault.evidence))
                return self._fault
        for fault in (self.gripper.link_fault(), self.chopstick.link_fault()):
            if fault is not None:
                self._fault = fault
                return fault
        return None

    def safe_stop(self) -> None:
        """Stop both arms and hold the prongs; never raises (problems are recorded)."""
        actions: tuple[tuple[str, Callable[[], None]], ...] = (
            ("chopstick arm stop", self.chopstick_arm.stop),
            ("gripper arm stop", self.gripper_arm.stop),
            ("chopstick hold", self.chopstick.hold))
        for what, action in actions:
            try:
                action()
            except Exception as exc:  # a stop must reach every actuator
                self.devices.stop_errors.append(f"{what}: {type(exc).__name__}: {exc}")

    def close(self) -> None:
        """Stop, then disconnect every device (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        self.safe_stop()
        _close_all(self.devices)

    def describe(self) -> dict[str, Any]:
        own = {"own_cable": OWN_CABLE_COUNTED} if self._port.occupied else {}
        return {"backend": "hardware", "cell": self.config.describe(),
                "port_state": "occupied" if self._port.occupied else "empty", **own,
                "ticks": {"count": self.tick_stats.ticks, "overruns": self.tick_stats.overruns,
                          "worst_lateness_s": self.tick_stats.worst_lateness},
                "stop_errors": list(self.devices.stop_errors)}


def _close_all(devices: Devices | dict[str, Any]) -> None:
    items = (vars(devices) if isinstance(devices, Devices) else devices).items()
    for name, device in items:
        close = getattr(device, "close", None)
        if name == "stop_errors" or close is None:
            continue
        try:
            close()
        except Exception as exc:  # keep closing the others
            if isinstance(devices, Devices):
                devices.stop_errors.append(f"closing {name}: {type(exc).__name__}: {exc}")


def connect_cell(config: CellConfig, *, arm_factory: ArmFactory | None = None,
                 hinge_port_factory: Callable[[str], Any] | None = None,
                 realsense: Any = None, port_state: str | None = None,
                 clock: Clock | None = None) -> HardwareCell:
    """Connect every device of `config` and assemble the cell.

    Args:
        config: The cell configuration.
        arm_factory: Builds a connected arm (default `UrRtdeArm`).
        hinge_port_factory: The Dynamixel port handler factory (default the SDK's).
        realsense: The pyrealsense2 module (None: imported when the camera starts).
        port_state: Overrides the configuration's port state.
        clock: The cell clock (default a new `WallClock`).

    Raises:
        BackendError: A device cannot be reached or configured; the message names it,
            and the devices already connected are closed again.
    """
    if config.camera.segmentation is None:
        raise BackendError(f"{config.source}: camera.segmentation is not set: calibrate the "
                           f"cable segmentation first (see README, 'Bringing up the real "
                           f"cell')")
    clock = clock or WallClock()
    make_arm = arm_factory or _ur_arm
    opened: dict[str, Any] = {}
    step = ""
    try:
        step = "segmentation calibration"
        segmenter = CableSegmenter(SegmentationCalibration.load(config.camera.segmentation))
        for setup in config.arms():
            step = f"{setup.arm.name} arm ({setup.arm.host})"
            opened[f"{setup.arm.name}_arm"] = make_arm(setup.arm, setup.envelope(), clock)
        step = f"Robotiq gripper ({config.gripper.host}:{config.gripper.port})"
        gripper = RobotiqGripper(config.gripper)
        gripper.connect()
        opened["gripper"] = gripper
        step = f"chopstick servo ({config.hinge.port})"
        hinge = DynamixelHinge(config.hinge, hinge_port_factory)
        hinge.connect()
        opened["chopstick"] = hinge
        step = f"camera ({config.camera.camera.serial or 'any'})"
        gripper_arm = opened["gripper_arm"]
        camera = RealSenseCamera(config.camera.camera, segmenter, gripper_arm.tool_pose, clock,
                                 realsense=realsense)
        camera.start()
        opened["camera"] = camera
        step = "collision geometry"
        move_checker = HardwareMoveChecker(config)
    except BtCableError as exc:
        _close_all(opened)
        raise BackendError(f"hardware backend: {step}: {exc}") from exc
    except Exception as exc:
        _close_all(opened)
        raise BackendError(f"hardware backend: {step}: {type(exc).__name__}: {exc}") from exc
    devices = Devices(chopstick_arm=opened["chopstick_arm"], gripper_arm=opened["gripper_arm"],
                      gripper=gripper, chopstick=hinge, camera=camera)
    return HardwareCell(config, devices, clock, port_state=port_state,
                        move_checker=move_checker)


def cell_config_path(options: BackendOptions) -> str:
    """The cell configuration path of `options.extra`.

    Raises:
        BackendError: Unknown extra keys, or no cell configuration given.
    """
    unknown = sorted(set(options.extra) - set(EXTRA_KEYS))
    if unknown:
        raise BackendError(f"hardware backend: unknown option(s) {', '.join(unknown)}; "
                           f"known: {', '.join(EXTRA_KEYS)}")
    path = options.extra.get("cell_config")
    if not path:
        raise BackendError("the hardware backend needs a cell configuration: bt-run TREE "
                           "--backend hardware --cell cell.yaml (see examples/cell.yaml)")
    return str(path)


def check_options(options: BackendOptions) -> None:
    """Validate `options` without connecting to anything: a requested port state is one
    of the task's, no unknown option is given, and the cell configuration file is given
    and valid (the sim's scene options are ignored here).

    Raises:
        TaskError: A port state outside `bt_cable.task.PORT_STATES`.
        BackendError: As `cell_config_path`.
        CellConfigError: The configuration file is unreadable or has errors (each located).
    """
    check_port_state(options.port_state)
    load_cell_config(cell_config_path(options))


def create_backend(options: BackendOptions) -> Cell:
    """The backend factory registered as "hardware".

    With `options.extra["dry_run"]` true it returns the dry-run cell instead: the sim,
    shaped by the cell configuration, with every command checked against its safety
    envelope (see `dry_run`); nothing is connected.

    Raises:
        BackendError: No or an invalid cell configuration, or a device that cannot be
            reached.
        CellConfigError: The configuration file has errors (each located).
    """
    config = load_cell_config(cell_config_path(options))
    if options.extra.get("dry_run"):
        return create_dry_run_cell(config, options)
    return connect_cell(config, port_state=options.port_state)
