"""The hardware cell's configuration file (YAML) and the dataclasses it becomes.

One file describes the whole cell: both arms (controller address, base calibration
T_world_base, TCP offset T_flange_tcp, safety limits), the Robotiq gripper's socket, the
chopstick servo (serial port, baud rate, ID, angle calibration), the wrist camera
(serial number, stream, depth on or off, hand-eye calibration T_tool_camera,
segmentation calibration file) and the task (switch pose, target port, port state).
`examples/cell.yaml` is a complete, commented example.

Quantities may carry units as in tree files (`5 cm`, `30 deg`, `10 cm/s`); a bare number
is SI. Poses are written `{xyz: [x, y, z], rpy: [roll, pitch, yaw]}`, rotations about the
fixed x, y and z axes in that order (R = Rz(yaw) Ry(pitch) Rx(roll)). Every problem in
the file is reported at once, each with file:line:column and, for a misspelt key or a
value out of a set, the valid choices.
"""

from __future__ import annotations

import difflib
import ipaddress
import re
from collections.abc import Callable
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Any, TypeVar

import numpy as np

from bt_cable.errors import (
    BtCableError,
    ConfigurationError,
    Diagnostic,
    InputFileError,
    Location,
)
from bt_cable.params import Dimension, parse_quantity
from bt_cable.robots.hardware.dynamixel_hinge import HingeConfig
from bt_cable.robots.hardware.realsense import RealSenseConfig
from bt_cable.robots.hardware.robotiq import RobotiqConfig
from bt_cable.robots.hardware.safety import SafetyEnvelope, SafetyLimits
from bt_cable.robots.hardware.ur_arm import UrArmConfig
from bt_cable.robots.pose import Pose, rotation_about
from bt_cable.task import N_PORTS, PORT_HEIGHT, PORT_STATES, PORT_WIDTH
from bt_cable.task import port_pose_world as panel_port_pose_world
from bt_cable.yaml_source import (
    YMapping,
    YNode,
    YScalar,
    YSequence,
    describe,
    describe_kind,
    parse_yaml,
    read_source,
)

T = TypeVar("T")

#: Value of the file's format key.
FORMAT_KEY, FORMAT_VERSION = "bt_cable_cell", 1

ARM_NAMES = ("chopstick", "gripper")


class CellConfigError(InputFileError, ConfigurationError):
    """The cell configuration file is invalid; carries every problem found, located."""

    def __init__(self, diagnostics: list[Diagnostic]) -> None:
        super().__init__(sorted(diagnostics, key=lambda d: (d.location.line,
                                                            d.location.column)))


@dataclass(frozen=True)
class ArmSetup:
    """One arm: how to drive it and its safety limits.

    Attributes:
        arm: Controller address and calibration (H1's `UrArmConfig`).
        limits: Its safety envelope's limits.
    """

    arm: UrArmConfig
    limits: SafetyLimits

    def envelope(self) -> SafetyEnvelope:
        """A Cartesian-only envelope of these limits (attach kinematics for joint checks)."""
        return SafetyEnvelope(self.limits, arm=self.arm.name)


@dataclass(frozen=True)
class CameraSetup:
    """The wrist camera and its segmentation.

    Attributes:
        camera: Device, stream and hand-eye calibration.
        segmentation: Segmentation calibration file (see perception.segmentation), or
            None when not calibrated yet (the hardware backend then refuses to start).
    """

    camera: RealSenseConfig
    segmentation: Path | None


@dataclass(frozen=True)
class TaskSetup:
    """Where the switch and the target port are.

    Attributes:
        switch_face_center: Centre of the switch's port face in the world frame [m].
        target_port: Switch port number of the target (1..32).
        port_state: "empty" or "occupied".
        port_pose: Measured T_world_port of the target, or None to derive it from the
            switch's face centre and the port layout.
    """

    switch_face_center: tuple[float, float, float]
    target_port: int
    port_state: str
    port_pose: Pose | None


@dataclass(frozen=True)
class CellConfig:
    """The whole hardware cell.

    Attributes:
        name: A name for run records.
        source: The file it was read from.
        chopstick_arm: The UR5e carrying the chopstick tool.
        gripper_arm: The UR5e carrying the gripper and the camera.
        gripper: The Robotiq 2F-85's URCap socket and calibration.
        hinge: The chopstick's Dynamixel servo.
        camera: The wrist camera.
        task: The switch and the target port.
    """

    name: str
    source: Path
    chopstick_arm: ArmSetup
    gripper_arm: ArmSetup
    gripper: RobotiqConfig
    hinge: HingeConfig
    camera: CameraSetup
    task: TaskSetup

    def arms(self) -> tuple[ArmSetup, ArmSetup]:
        """(chopstick arm, gripper arm)."""
        return self.chopstick_arm, self.gripper_arm

    def describe(self) -> dict[str, Any]:
        """JSON-ready summary for run records."""
        return {
            "name": self.name, "source": str(self.source),
            "arms": {a.arm.name: {"host": a.arm.host,
                                  "base_xyz": a.arm.base_pose_world.translation.tolist(),
                                  "tcp_xyz": a.arm.tcp_offset.translation.tolist(),
                                  "max_tcp_speed": a.limits.max_tcp_speed,
                                  "max_force": a.limits.max_force}
                     for a in self.arms()},
            "gripper": f"{self.gripper.host}:{self.gripper.port}",
            "hinge": f"{self.hinge.port}@{self.hinge.baudrate}#{self.hinge.dxl_id}",
            "camera": self.camera.camera.serial or "(any)",
            "camera_depth": self.camera.camera.depth,
            "segmentation": str(self.camera.segmentation) if self.camera.segmentation
            else None,
            "task": {"switch_face_center": list(self.task.switch_face_center),
                     "target_port": self.task.target_port,
                     "port_state": self.task.port_state},
        }


def rpy_rotation(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad] (fixed-axis x, y, z)."""
    return np.asarray(rotation_about([0, 0, 1], yaw) @ rotation_about([0, 1, 0], pitch)
                      @ rotation_about([1, 0, 0], roll), dtype=float)


_HOST_LABEL = re.compile(r"^(?!-)[A-Za-z0-9-]{1,63}(?<!-)$")


def host_problem(text: str) -> str | None:
    """Why `text` is neither an IP address nor a host name, or None when it is one."""
    try:
        ipaddress.ip_address(text)
        return None
    except ValueError:
        pass
    if not text or len(text) > 253:
        return "empty" if not text else "longer than 253 characters"
    labels = text[:-1].split(".") if text.endswith(".") else text.split(".")
    if all(label.isdigit() for label in labels):
        return "not a valid IPv4 address"
    for label in labels:
        if not _HOST_LABEL.match(label):
            return (f"label {label!r} is not letters, digits and inner '-'" if label
                    else "an empty label")
    return None


class _ValueMissingError(Exception):
    """A value could not be read (its diagnostic is already recorded)."""


class _Reader:
    """Reads located YAML nodes into values, recording every problem as a Diagnostic."""

    def __init__(self, file: str) -> None:
        self.file = file
        self.diagnostics: list[Diagnostic] = []

    def fail(self, loc: Location, message: str) -> _ValueMissingError:
        self.diagnostics.append(Diagnostic(loc, message))
        return _ValueMissingError(message)

    def mapping(self, node: YNode, where: str, required: tuple[str, ...],
                optional: tuple[str, ...] = ()) -> dict[str, YNode]:
        if not isinstance(node, YMapping):
            raise self.fail(node.loc, f"{where} must be a mapping, got {describe(node)}")
        known = required + optional
        out: dict[str, YNode] = {}
        for key, value in node.items:
            name = str(key.value)
            if name not in known:
                close = difflib.get_close_matches(name, known, n=1)
                hint = f"did you mean '{close[0]}'? " if close else ""
                self.fail(key.loc, f"unknown key '{name}' in {where}; {hint}"
                          f"(valid keys: {', '.join(known)})")
                continue
            out[name] = value
        for name in required:
            if name not in out:
                self.fail(node.loc, f"{where} is missing '{name}' (required keys: "
                          f"{', '.join(required)})")
        return out

    def scalar(self, node: YNode, where: str) -> YScalar:
        if not isinstance(node, YScalar) or node.value is None:
            raise self.fail(node.loc, f"{where} must be a value, got {describe(node)}")
        return node

    def quantity(self, node: YNode, where: str, dim: Dimension, *, positive: bool = False
                 ) -> float:
        s = self.scalar(node, where)
        try:
            value = parse_quantity(s.value, dim)
        except BtCableError as exc:
            raise self.fail(s.loc, f"{where}: {exc}") from exc
        if positive and not value > 0:
            raise self.fail(s.loc, f"{where} must be > 0 {dim.si_unit}, got {s.value!r}")
        return value

    def integer(self, node: YNode, where: str, lo: int, hi: int) -> int:
        s = self.scalar(node, where)
        if isinstance(s.value, bool) or not isinstance(s.value, int) or not lo <= s.value <= hi:
            raise self.fail(s.loc, f"{where} must be an integer in {lo}..{hi}, got "
                            f"{describe(s)}")
        return int(s.value)

    def text(self, node: YNode, where: str) -> str:
        s = self.scalar(node, where)
        if isinstance(s.value, bool) or not isinstance(s.value, str | int):
            raise self.fail(s.loc, f"{where} must be a string, got {describe(s)}")
        return str(s.value)

    def host(self, node: YNode, where: str) -> str:
        """An IPv4/IPv6 address or a DNS host name (RFC 1123), nothing else."""
        s = self.scalar(node, where)
        text = s.value if isinstance(s.value, str) else None
        problem = host_problem(text) if text is not None else "it is not a string"
        if problem is not None:
            raise self.fail(s.loc, f"{where} must be an IP address or a host name, got "
                            f"{describe(s)} ({problem})")
        return str(text)

    def choice(self, node: YNode, where: str, choices: tuple[str, ...]) -> str:
        s = self.scalar(node, where)
        if s.value not in choices:
            raise self.fail(s.loc, f"{where} must be one of {', '.join(choices)}; got "
                            f"{describe(s)}")
        return str(s.value)

    def vector(self, node: YNode, where: str, dim: Dimension, n: int = 3) -> tuple[float, ...]:
        if not isinstance(node, YSequence) or len(node.items) != n:
            raise self.fail(node.loc, f"{where} must be a list of {n} values "
                            f"({dim.noun} each, e.g. '5 {dim.units[-1]}'), got {describe(node)}"
                            + (f" of {len(node.items)}" if isinstance(node, YSequence) else ""))
        return tuple(self.quantity(item, f"{where}[{i}]", dim)
                     for i, item in enumerate(node.items))

    def pose(self, node: YNode, where: str) -> Pose:
        keys = self.mapping(node, where, ("xyz",), ("rpy",))
        xyz = self.vector(keys["xyz"], f"{where}.xyz", Dimension.LENGTH) if "xyz" in keys \
            else (0.0, 0.0, 0.0)
        rpy = self.vector(keys["rpy"], f"{where}.rpy", Dimension.ANGLE) if "rpy" in keys \
            else (0.0, 0.0, 0.0)
        if "xyz" not in keys:
            raise _ValueMissingError(where)
        return Pose(rpy_rotation(*rpy), np.array(xyz))

    def attempt(self, read: Callable[[], T]) -> T | None:
        try:
            return read()
        except _ValueMissingError:
            return None

    def build(self, loc: Location, where: str, make: Callable[[], T]) -> T | None:
        """Construct a config object; its own validation errors become located diagnostics."""
        try:
            return make()
        except _ValueMissingError:
            return None
        except BtCableError as exc:
            self.fail(loc, f"{where}: {exc}")
            return None


def _fields(r: _Reader, keys: dict[str, YNode], where: str,
            spec: dict[str, tuple[str, Any]]) -> dict[str, Any]:
    """Read optional keys by kind: ("quantity", Dimension), ("int", (lo, hi)), ("text", None),
    ("choice", choices), ("bool", None), ("positive", Dimension), ("host", None)."""
    out: dict[str, Any] = {}
    for key, (kind, arg) in spec.items():
        if key not in keys:
            continue
        node, path = keys[key], f"{where}.{key}"
        value: Any
        try:
            if kind == "quantity":
                value = r.quantity(node, path, arg)
            elif kind == "positive":
                value = r.quantity(node, path, arg, positive=True)
            elif kind == "number":
                s = r.scalar(node, path)
                if isinstance(s.value, bool) or not isinstance(s.value, int | float):
                    raise r.fail(s.loc, f"{path} must be a number, got {describe(s)}")
                value = float(s.value)
            elif kind == "int":
                value = r.integer(node, path, *arg)
            elif kind == "text":
                value = r.text(node, path)
            elif kind == "host":
                value = r.host(node, path)
            elif kind == "choice":
                value = r.choice(node, path, arg)
            elif kind == "bool":
                s = r.scalar(node, path)
                if not isinstance(s.value, bool):
                    raise r.fail(s.loc, f"{path} must be true or false, got {describe(s)}")
                value = s.value
            else:  # pragma: no cover - programming error in a spec table
                raise ValueError(kind)
        except _ValueMissingError:
            continue
        out[key] = value
    return out


_ARM_SPEC: dict[str, tuple[str, Any]] = {
    "frequency": ("positive", Dimension.FREQUENCY),
    "stale_timeout": ("positive", Dimension.TIME),
    "watchdog_min": ("positive", Dimension.FREQUENCY),
    "servo_lookahead": ("positive", Dimension.TIME),
    "servo_gain": ("number", None),
    "connect_timeout": ("positive", Dimension.TIME),
    "command_timeout": ("positive", Dimension.TIME),
    "reconnect_timeout": ("positive", Dimension.TIME),
    "stop_deceleration": ("number", None),  # [rad/s^2]
    "ik_solver": ("choice", ("daqp", "osqp")),
    "upload_script": ("bool", None),
}
_ARM_RENAME = {"frequency": "frequency_hz", "watchdog_min": "watchdog_min_hz"}

_SAFETY_SPEC: dict[str, tuple[str, Any]] = {
    "max_tcp_speed": ("positive", Dimension.SPEED),
    "max_tcp_angular_speed": ("positive", Dimension.ANGULAR_SPEED),
    "max_joint_speed": ("positive", Dimension.ANGULAR_SPEED),
    "max_force": ("positive", Dimension.FORCE),
    "max_torque": ("positive", Dimension.TORQUE),
}

_GRIPPER_SPEC: dict[str, tuple[str, Any]] = {
    "host": ("host", None), "port": ("int", (1, 65535)),
    "timeout": ("positive", Dimension.TIME), "activation_timeout": ("positive", Dimension.TIME),
    "open_position": ("int", (0, 255)), "closed_position": ("int", (0, 255)),
    "stroke": ("positive", Dimension.LENGTH), "speed": ("positive", Dimension.SPEED),
}

_HINGE_SPEC: dict[str, tuple[str, Any]] = {
    "port": ("text", None), "baudrate": ("int", (9600, 4_500_000)), "id": ("int", (0, 252)),
    "zero_position": ("int", (0, 4095)), "direction": ("int", (-1, 1)),
    "min_angle": ("quantity", Dimension.ANGLE), "max_angle": ("quantity", Dimension.ANGLE),
    "max_speed": ("positive", Dimension.ANGULAR_SPEED),
    "max_comm_failures": ("int", (1, 100)), "prong_length": ("positive", Dimension.LENGTH),
    "resync_timeout": ("positive", Dimension.TIME),
}

_CAMERA_SPEC: dict[str, tuple[str, Any]] = {
    "serial": ("text", None), "width": ("int", (1, 4096)), "height": ("int", (1, 4096)),
    "fps": ("int", (1, 300)), "timeout": ("positive", Dimension.TIME),
    "depth": ("bool", None), "segmentation": ("text", None),
}


def _arm(r: _Reader, name: str, node: YNode) -> ArmSetup | None:
    where = f"arms.{name}"
    keys = r.mapping(node, where, ("host", "base", "tcp", "safety"), tuple(_ARM_SPEC))
    host = r.attempt(lambda: r.host(keys["host"], f"{where}.host")) if "host" in keys else None
    base = r.attempt(lambda: r.pose(keys["base"], f"{where}.base")) if "base" in keys else None
    tcp = r.attempt(lambda: r.pose(keys["tcp"], f"{where}.tcp")) if "tcp" in keys else None
    options = {_ARM_RENAME.get(k, k): v for k, v in _fields(r, keys, where, _ARM_SPEC).items()}
    limits = _safety(r, f"{where}.safety", keys["safety"]) if "safety" in keys else None
    if host is None or base is None or tcp is None or limits is None:
        return None
    arm = r.build(node.loc, where, lambda: UrArmConfig(name=name, host=host,
                                                       base_pose_world=base, tcp_offset=tcp,
                                                       **options))
    return ArmSetup(arm=arm, limits=limits) if arm is not None else None


def _safety(r: _Reader, where: str, node: YNode) -> SafetyLimits | None:
    keys = r.mapping(node, where, ("workspace_min", "workspace_max"),
                     (*_SAFETY_SPEC, "joint_min", "joint_max"))
    values: dict[str, Any] = dict(_fields(r, keys, where, _SAFETY_SPEC))
    ok = True
    for key, dim, n in (("workspace_min", Dimension.LENGTH, 3),
                        ("workspace_max", Dimension.LENGTH, 3),
                        ("joint_min", Dimension.ANGLE, 6), ("joint_max", Dimension.ANGLE, 6)):
        if key in keys:
            try:
                vec: tuple[float, ...] | None = r.vector(keys[key], f"{where}.{key}", dim, n)
            except _ValueMissingError:
                vec = None
            if vec is None:
                ok = False
            else:
                values[key] = vec
    if not ok or "workspace_min" not in values or "workspace_max" not in values:
        return None
    return r.build(node.loc, where, lambda: SafetyLimits(**values))


def _gripper(r: _Reader, node: YNode, default_host: str | None) -> RobotiqConfig | None:
    keys = r.mapping(node, "gripper", (), tuple(_GRIPPER_SPEC))
    values = _fields(r, keys, "gripper", _GRIPPER_SPEC)
    if "host" not in values:
        if default_host is None:
            return None
        values["host"] = default_host  # the URCap runs on the gripper arm's controller
    return r.build(node.loc, "gripper", lambda: RobotiqConfig(**values))


def _hinge(r: _Reader, node: YNode) -> HingeConfig | None:
    keys = r.mapping(node, "chopstick", ("port",), tuple(k for k in _HINGE_SPEC if k != "port"))
    values = _fields(r, keys, "chopstick", _HINGE_SPEC)
    if "direction" in values and values["direction"] == 0:
        r.fail(keys["direction"].loc, "chopstick.direction must be one of 1, -1; got 0")
        return None
    if "id" in values:
        values["dxl_id"] = values.pop("id")
    if "port" not in values:
        return None
    return r.build(node.loc, "chopstick", lambda: HingeConfig(**values))


def packaged_models() -> list[str]:
    """The segmentation models shipped in bt_cable.perception.models (file names)."""
    folder = resources.files("bt_cable.perception.models")
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".yaml"))


def _segmentation_file(path: Path, base_dir: Path) -> Path | None:
    """`path` as written in the cell file: relative to the file, else a packaged model of
    that name (so a copied example keeps working); None when neither exists."""
    local = path if path.is_absolute() else base_dir / path
    if local.is_file() or path.is_absolute() or len(path.parts) != 1:
        return local if local.is_file() else None
    packaged = resources.files("bt_cable.perception.models").joinpath(path.name)
    return Path(str(packaged)) if packaged.is_file() else None


def _camera(r: _Reader, node: YNode, base_dir: Path) -> CameraSetup | None:
    keys = r.mapping(node, "camera", ("tool_camera",), tuple(_CAMERA_SPEC))
    values = _fields(r, keys, "camera", _CAMERA_SPEC)
    pose = r.attempt(lambda: r.pose(keys["tool_camera"], "camera.tool_camera")) \
        if "tool_camera" in keys else None
    seg_text = values.pop("segmentation", None)
    segmentation = None
    if seg_text is not None:
        segmentation = _segmentation_file(Path(seg_text), base_dir)
        if segmentation is None:
            r.fail(keys["segmentation"].loc, f"camera.segmentation: no such file "
                   f"{base_dir / seg_text} (paths are relative to the cell file) and no "
                   f"packaged model {seg_text!r} (packaged: {', '.join(packaged_models())})")
    if pose is None:
        return None
    camera = r.build(node.loc, "camera", lambda: RealSenseConfig(T_tool_camera=pose,
                                                                  **values))
    return CameraSetup(camera=camera, segmentation=segmentation) if camera else None


def _task(r: _Reader, node: YNode) -> TaskSetup | None:
    keys = r.mapping(node, "task", ("switch_face_center", "target_port"),
                     ("port_state", "port_pose"))
    center = r.attempt(lambda: r.vector(keys["switch_face_center"], "task.switch_face_center",
                                        Dimension.LENGTH)) \
        if "switch_face_center" in keys else None
    port = r.attempt(lambda: r.integer(keys["target_port"], "task.target_port", 1, N_PORTS)) \
        if "target_port" in keys else None
    state = r.attempt(lambda: r.choice(keys["port_state"], "task.port_state", PORT_STATES)) \
        if "port_state" in keys else "empty"
    pose = r.attempt(lambda: r.pose(keys["port_pose"], "task.port_pose")) \
        if "port_pose" in keys else None
    if center is None or port is None or state is None or ("port_pose" in keys and pose is None):
        return None
    return TaskSetup(switch_face_center=(center[0], center[1], center[2]), target_port=port,
                     port_state=state, port_pose=pose)


def parse_cell_config(text: str, file: str | Path) -> CellConfig:
    """Parse the text of a cell configuration file.

    Args:
        text: YAML text.
        file: Its path (for locations, and as the base of relative paths).

    Raises:
        CellConfigError: With every problem found, each at file:line:column.
    """
    path = Path(file)
    root, diagnostics = parse_yaml(text, str(file))
    r = _Reader(str(file))
    r.diagnostics.extend(diagnostics)
    if diagnostics:
        raise CellConfigError(r.diagnostics)
    if root is None:
        raise CellConfigError([Diagnostic(Location(str(file), 1, 1),
                                          "empty cell configuration file")])
    sections = ("name", "arms", "gripper", "chopstick", "camera", "task")
    if not isinstance(root, YMapping):  # perhaps not a cell file: say what, not its text
        raise CellConfigError([Diagnostic(root.loc, "the cell file must be a mapping of "
                                          f"sections, got {describe_kind(root)}")])
    try:
        top = r.mapping(root, "the cell file", (FORMAT_KEY, *sections))
    except _ValueMissingError:
        raise CellConfigError(r.diagnostics) from None
    if FORMAT_KEY in top:
        version = top[FORMAT_KEY]
        if not (isinstance(version, YScalar) and version.value == FORMAT_VERSION):
            r.fail(version.loc, f"{FORMAT_KEY} must be {FORMAT_VERSION}, got "
                   f"{describe(version)}")
    name = r.attempt(lambda: r.text(top["name"], "name")) if "name" in top else None
    arms: dict[str, ArmSetup | None] = {}
    if "arms" in top:
        arm_keys = r.attempt(lambda: r.mapping(top["arms"], "arms", ARM_NAMES)) or {}
        for arm_name in ARM_NAMES:
            if arm_name in arm_keys:
                try:
                    arms[arm_name] = _arm(r, arm_name, arm_keys[arm_name])
                except _ValueMissingError:
                    arms[arm_name] = None
    grip_arm = arms.get("gripper")
    gripper = r.attempt(lambda: _gripper(r, top["gripper"],
                                         grip_arm.arm.host if grip_arm else None)) \
        if "gripper" in top else None
    hinge = r.attempt(lambda: _hinge(r, top["chopstick"])) if "chopstick" in top else None
    camera = r.attempt(lambda: _camera(r, top["camera"], path.parent)) \
        if "camera" in top else None
    task = r.attempt(lambda: _task(r, top["task"])) if "task" in top else None
    chop = arms.get("chopstick")
    if (r.diagnostics or name is None or chop is None or grip_arm is None or gripper is None
            or hinge is None or camera is None or task is None):
        if not r.diagnostics:  # pragma: no cover - every None above records a diagnostic
            r.fail(root.loc, "incomplete cell configuration")
        raise CellConfigError(r.diagnostics)
    return CellConfig(name=name, source=path, chopstick_arm=chop, gripper_arm=grip_arm,
                      gripper=gripper, hinge=hinge, camera=camera, task=task)


def load_cell_config(path: str | Path) -> CellConfig:
    """Read and validate a cell configuration file.

    Raises:
        CellConfigError: Unreadable file, or every problem found in it (located).
    """
    p = Path(path)
    try:
        text, problem = read_source(p, str(p), "cell configuration")
    except OSError as exc:
        raise CellConfigError([Diagnostic(Location(str(p), 1, 1),
                                          "cannot read the cell configuration: "
                                          f"{exc.strerror or exc}")]) from exc
    if text is None:
        raise CellConfigError([problem] if problem is not None else [])
    return parse_cell_config(text, p)


def port_pose_world(task: TaskSetup) -> Pose:
    """T_world_port of the target: measured if given, else from the switch layout."""
    if task.port_pose is not None:
        return task.port_pose
    return panel_port_pose_world(task.switch_face_center, task.target_port)


def port_opening() -> tuple[float, float]:
    """Width and height of a QSFP port opening [m]."""
    return PORT_WIDTH, PORT_HEIGHT


__all__ = ["ArmSetup", "CameraSetup", "CellConfig", "CellConfigError", "TaskSetup",
           "load_cell_config", "parse_cell_config", "port_opening", "port_pose_world",
           "rpy_rotation"]

