"""The chopstick hinge on an X-series Dynamixel servo, over `dynamixel_sdk` (Protocol 2.0).

The servo runs in position control mode; an opening angle [rad] maps to a goal position
[ticks] through a calibration (the position at which the prongs are closed, the
direction in which they open, and the allowed angle range). `set_opening` writes the
profile velocity and the goal position; `opening` reads the present position. Every
call is one short serial transaction, tried up to `max_comm_failures` times (a single
lost packet is retried at once); a transaction that fails every try latches a `Fault`
(until `connect` again), and the servo's hardware error status (address 70) is reported
as a fault.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from bt_cable.errors import BackendError
from bt_cable.robots.interface import ChopstickTool, Fault, FaultKind

#: X-series control table (Protocol 2.0) addresses used here.
ADDR_MODEL_NUMBER = 0
ADDR_OPERATING_MODE = 11
ADDR_TORQUE_ENABLE = 64
ADDR_HARDWARE_ERROR = 70
ADDR_PROFILE_VELOCITY = 112
GOAL_POSITION_ADDR = 116
ADDR_MOVING = 122
ADDR_PRESENT_POSITION = 132

#: Operating mode 3: position control (one turn, 0..4095).
POSITION_CONTROL_MODE = 3

#: Position resolution of the X series [ticks per turn].
TICKS_PER_TURN = 4096

#: Unit of the profile velocity register [rev/min].
VELOCITY_UNIT_RPM = 0.229

PROTOCOL_VERSION = 2.0

#: Hardware error status bits (address 70).
HARDWARE_ERROR_BITS: dict[int, str] = {
    0: "input voltage error",
    2: "overheating",
    3: "motor encoder error",
    4: "electrical shock",
    5: "overload",
}


class DynamixelError(BackendError):
    """The hinge servo cannot be opened, found or configured (carries port and ID)."""


@dataclass(frozen=True)
class HingeConfig:
    """Serial link and angle calibration of the chopstick servo.

    Attributes:
        port: Serial device of the U2D2 adapter (e.g. /dev/ttyUSB0).
        baudrate: Serial baud rate [bit/s] (the servo's EEPROM setting).
        dxl_id: Servo ID (1..252).
        zero_position: Goal position at which the prongs are closed (opening 0) [ticks].
        direction: +1 if increasing ticks open the prongs, -1 otherwise.
        min_angle: Smallest allowed opening [rad].
        max_angle: Largest allowed opening [rad].
        max_speed: Largest allowed opening speed [rad/s].
        max_comm_failures: Tries of one transaction before it becomes a fault.
        prong_length: Prong length from the hinge [m].
    """

    port: str
    baudrate: int = 1_000_000
    dxl_id: int = 1
    zero_position: int = 2048
    direction: int = 1
    min_angle: float = 0.0
    max_angle: float = math.pi / 2
    max_speed: float = 3.0
    max_comm_failures: int = 3
    prong_length: float = 0.12

    def __post_init__(self) -> None:
        if not self.port:
            raise DynamixelError("hinge port must name a serial device, e.g. /dev/ttyUSB0")
        if not 0 <= self.dxl_id <= 252:
            raise DynamixelError(f"hinge dxl_id must be in 0..252, got {self.dxl_id}")
        if self.direction not in (1, -1):
            raise DynamixelError(f"hinge direction must be 1 or -1, got {self.direction}")
        if not 0 <= self.zero_position < TICKS_PER_TURN:
            raise DynamixelError(f"hinge zero_position must be in 0..{TICKS_PER_TURN - 1} "
                                 f"ticks, got {self.zero_position}")
        if not self.min_angle < self.max_angle:
            raise DynamixelError(f"hinge min_angle {self.min_angle} must be below max_angle "
                                 f"{self.max_angle} [rad]")
        for angle in (self.min_angle, self.max_angle):
            ticks = self.angle_to_ticks(angle)
            if not 0 <= ticks < TICKS_PER_TURN:
                raise DynamixelError(
                    f"hinge angle {angle:.4f} rad maps to {ticks} ticks, outside the servo's "
                    f"0..{TICKS_PER_TURN - 1} (check zero_position and direction)")
        if not self.max_speed > 0 or self.max_comm_failures < 1 or not self.prong_length > 0:
            raise DynamixelError("hinge max_speed and prong_length must be > 0 and "
                                 "max_comm_failures >= 1")

    def angle_to_ticks(self, angle: float) -> int:
        """Goal position [ticks] of an opening angle [rad]."""
        return self.zero_position + self.direction * round(angle / (2 * math.pi)
                                                           * TICKS_PER_TURN)

    def ticks_to_angle(self, ticks: int) -> float:
        """Opening angle [rad] of a present position [ticks]."""
        return self.direction * (ticks - self.zero_position) * 2 * math.pi / TICKS_PER_TURN


def speed_to_profile(speed: float) -> int:
    """Profile velocity register value of an angular speed [rad/s] (at least 1)."""
    rpm = speed * 60.0 / (2 * math.pi)
    return max(1, round(rpm / VELOCITY_UNIT_RPM))


def _signed32(value: int) -> int:
    return value - (1 << 32) if value >= 1 << 31 else value


def describe_hardware_error(bits: int) -> str:
    """The names of the bits set in a hardware error status."""
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if bits & (1 << bit)]
    return ", ".join(names) or f"unknown bits {bits:#04x}"


def _sdk() -> Any:
    try:
        # here: optional extra [hardware]: only a real servo needs it
        import dynamixel_sdk
    except ImportError as exc:  # pragma: no cover - installed with the hardware extra
        raise DynamixelError("the chopstick hinge needs dynamixel-sdk: pip install "
                             "'bt-cable[hardware]'") from exc
    return dynamixel_sdk


class DynamixelHinge(ChopstickTool):
    """The chopstick tool's hinge servo.

    Args:
        config: Serial link and calibration.
        port_factory: Builds the SDK port handler from a port name (tests may wrap it);
            defaults to `dynamixel_sdk.PortHandler`.

    Call `connect()` before use and `close()` at the end.
    """

    def __init__(self, config: HingeConfig,
                 port_factory: Callable[[str], Any] | None = None) -> None:
        self.config = config
        self.prong_length = config.prong_length
        self._sdk = _sdk()
        self._port_factory = port_factory or self._sdk.PortHandler
        self._port: Any = None
        self._packet: Any = None
        self._target = 0.0
        self._last_opening = 0.0
        self._comm_fault: Fault | None = None
        self.model_number = 0

    @property
    def address(self) -> str:
        """port@baud#id of the servo, for messages."""
        c = self.config
        return f"{c.port}@{c.baudrate}#{c.dxl_id}"

    # -- connection -----------------------------------------------------------------

    def connect(self) -> None:
        """Open the port, find the servo, set position mode and enable the torque.

        Raises:
            DynamixelError: The port cannot be opened, the servo does not answer, or it
                refuses the configuration.
        """
        cfg = self.config
        sdk = self._sdk
        self.close()
        port = self._port_factory(cfg.port)
        try:
            opened = port.openPort() and port.setBaudRate(cfg.baudrate)
        except Exception as exc:  # pyserial raises SerialException / OSError
            raise DynamixelError(f"cannot open the hinge servo port {cfg.port}: {exc}") from exc
        if not opened:
            raise DynamixelError(f"cannot open the hinge servo port {cfg.port} at "
                                 f"{cfg.baudrate} baud")
        self._port = port
        self._packet = sdk.PacketHandler(PROTOCOL_VERSION)
        try:
            model, result, _ = self._retry(lambda: self._packet.ping(port, cfg.dxl_id))
            if result != sdk.COMM_SUCCESS:
                raise DynamixelError(
                    f"no Dynamixel answers as ID {cfg.dxl_id} on {cfg.port} at {cfg.baudrate} "
                    f"baud ({self._packet.getTxRxResult(result)}); check ID, baud rate, "
                    f"power and cable")
            mode = self._read(ADDR_OPERATING_MODE, 1)
            if mode != POSITION_CONTROL_MODE:
                self._write(ADDR_TORQUE_ENABLE, 1, 0)
                self._write(ADDR_OPERATING_MODE, 1, POSITION_CONTROL_MODE)
            bits = self._read(ADDR_HARDWARE_ERROR, 1)
            if bits:
                raise DynamixelError(
                    f"hinge servo {self.address} reports a hardware error "
                    f"({describe_hardware_error(bits)}); power-cycle or reboot it")
            self._write(ADDR_TORQUE_ENABLE, 1, 1)
            self._last_opening = cfg.ticks_to_angle(
                _signed32(self._read(ADDR_PRESENT_POSITION, 4)))
            self._target = self._last_opening
        except DynamixelError:
            self.close()
            raise
        self.model_number = int(model)
        self._comm_fault = None

    def close(self) -> None:
        """Disable the torque (best effort) and close the port (safe to call twice)."""
        if self._port is None:
            return
        try:
            if self._packet is not None:
                self._packet.write1ByteTxRx(self._port, self.config.dxl_id,
                                            ADDR_TORQUE_ENABLE, 0)
        finally:
            self._port.closePort()
            self._port = None

    # -- transactions ---------------------------------------------------------------

    def _retry(self, call: Callable[[], tuple[Any, ...]]) -> tuple[Any, ...]:
        result: tuple[Any, ...] = ()
        for _ in range(self.config.max_comm_failures):
            result = call()
            if result[-2] == self._sdk.COMM_SUCCESS:
                return result
        return result

    def _read(self, address: int, size: int) -> int:
        """Read a register (raises DynamixelError after max_comm_failures tries)."""
        if self._port is None:
            raise DynamixelError(f"hinge servo {self.address} is not connected")
        fn = {1: self._packet.read1ByteTxRx, 2: self._packet.read2ByteTxRx,
              4: self._packet.read4ByteTxRx}[size]
        value, result, error = self._retry(lambda: fn(self._port, self.config.dxl_id,
                                                       address))
        self._check(result, error, f"read of address {address}")
        return int(value)

    def _write(self, address: int, size: int, value: int) -> None:
        """Write a register (raises DynamixelError after max_comm_failures tries)."""
        if self._port is None:
            raise DynamixelError(f"hinge servo {self.address} is not connected")
        fn = {1: self._packet.write1ByteTxRx, 2: self._packet.write2ByteTxRx,
              4: self._packet.write4ByteTxRx}[size]
        data = value & 0xFFFFFFFF if size == 4 else value
        result, error = self._retry(lambda: fn(self._port, self.config.dxl_id, address,
                                               data))
        self._check(result, error, f"write of {value} to address {address}")

    def _check(self, result: int, error: int, what: str) -> None:
        if result != self._sdk.COMM_SUCCESS:
            cause = ("timeout: no status packet" if result == self._sdk.COMM_RX_TIMEOUT
                     else self._packet.getTxRxResult(result))
            raise DynamixelError(f"hinge servo {self.address}: {what} failed "
                                 f"{self.config.max_comm_failures} times ({cause}, "
                                 f"result {result})")
        # Bit 7 (alert) only says that the hardware error status is set: fault() reads it.
        if error & 0x7F:
            raise DynamixelError(f"hinge servo {self.address}: {what} refused: "
                                 f"{self._packet.getRxPacketError(error)}")

    def _guarded(self, action: Callable[[], None]) -> None:
        if self._comm_fault is not None:
            return
        try:
            action()
        except DynamixelError as exc:
            self._comm_fault = Fault(FaultKind.LOST_LINK, f"chopstick servo: {exc}")

    # -- ChopstickTool --------------------------------------------------------------

    def set_opening(self, angle: float, *, speed: float) -> None:
        cfg = self.config
        if not cfg.min_angle <= angle <= cfg.max_angle:
            raise DynamixelError(f"opening must be in [{cfg.min_angle:.3f}, "
                                 f"{cfg.max_angle:.3f}] rad, got {angle}")
        if not 0.0 < speed <= cfg.max_speed:
            raise DynamixelError(f"opening speed must be in (0, {cfg.max_speed:g}] rad/s, "
                                 f"got {speed}")

        def command() -> None:
            self._write(ADDR_PROFILE_VELOCITY, 4, speed_to_profile(speed))
            self._write(GOAL_POSITION_ADDR, 4, cfg.angle_to_ticks(angle))
        self._target = float(angle)
        self._guarded(command)

    def opening(self) -> float:
        def read() -> None:
            ticks = _signed32(self._read(ADDR_PRESENT_POSITION, 4))
            self._last_opening = self.config.ticks_to_angle(ticks)
        self._guarded(read)
        return self._last_opening

    def target_opening(self) -> float:
        return self._target

    def is_moving(self) -> bool:
        """The servo's Moving flag (False when unreadable)."""
        moving = False

        def read() -> None:
            nonlocal moving
            moving = self._read(ADDR_MOVING, 1) == 1
        self._guarded(read)
        return moving

    def hold(self) -> None:
        """Stop where the prongs are now (goal := present position)."""
        def command() -> None:
            ticks = _signed32(self._read(ADDR_PRESENT_POSITION, 4))
            self._write(GOAL_POSITION_ADDR, 4, ticks)
            self._last_opening = self.config.ticks_to_angle(ticks)
            self._target = self._last_opening
        self._guarded(command)

    def link_fault(self) -> Fault | None:
        """The latched communication fault, or None; no I/O."""
        return self._comm_fault

    def fault(self) -> Fault | None:
        if self._comm_fault is not None:
            return self._comm_fault
        bits = 0

        def read() -> None:
            nonlocal bits
            bits = self._read(ADDR_HARDWARE_ERROR, 1)
        self._guarded(read)
        if self._comm_fault is not None:
            return self._comm_fault
        if bits:
            return Fault(FaultKind.DEVICE_ERROR,
                         f"chopstick servo hardware error: {describe_hardware_error(bits)} "
                         f"(torque off until reboot)", {"hardware_error": float(bits)})
        return None
