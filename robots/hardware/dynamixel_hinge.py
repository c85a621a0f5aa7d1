"""The chopstick hinge on an X-series Dynamixel servo, over `dynamixel_sdk` (Protocol 2.0).

The servo runs in position control mode; an opening angle [rad] maps to a goal position
[ticks] through a calibration (the position at which the prongs are closed, the
direction in which they open, and the allowed angle range). `set_opening` writes the
profile velocity and the goal position; `opening` reads the present position. Every
call is one short serial transaction, tried up to `max_comm_failures` times (a single
lost packet is retried at once); a transaction that fails every try latches a `Fault`
(until `connect` again), and the servo's hardware error status (address 70) is reported
as a fault.

Late answers. A Protocol 2.0 status packet does not say which instruction it answers,
and `dynamixel_sdk` takes the first packet with the servo's ID that it reads after
sending (its `txPacket` clears the port first, `txRxPacket` checks only the ID). A
status packet that comes after its instruction's timeout, once the next instruction
has cleared the port, would be taken as that one's answer: a 4-byte position as a
1-byte hardware error status, an empty write acknowledgement as a position. So the
hinge sends its own packets through `txRxPacket` and checks each answer's length (a
read of n bytes is answered by n parameter bytes, a write by none, a ping by 3): an
answer of the wrong length is discarded and the try fails. After any failed try
(timeout, corrupt or wrong-length answer) the line is out of step, and before the next
instruction the hinge resynchronises it: it reads a marker length from address 0 (a
length that no other instruction uses, a new one on each attempt) and discards every
packet until the marker's answer comes, waiting at most `resync_timeout` per attempt.
The servo answers in order, so once the marker is answered nothing older is on the
way: the stale answer can no longer be taken for another. A resynchronisation that
fails `max_comm_failures` times is a communication fault that says so, never a value.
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

#: Protocol 2.0 instructions and packet layout (as in the e-manual and dynamixel_sdk).
INST_PING, INST_READ, INST_WRITE = 0x01, 0x02, 0x03
_PKT_ID, _PKT_LENGTH_L, _PKT_LENGTH_H, _PKT_INSTRUCTION, _PKT_ERROR = 4, 5, 6, 7, 8
_PKT_PARAMETERS = 9  # first parameter byte of a status packet (after the error)
_PING_ANSWER_SIZE = 3  # model number (2 bytes) and firmware version

#: Lengths [bytes] of the resynchronising reads from address 0: MARKER_BASE +
#: (attempt % MARKER_SPAN), none of them a length that the hinge otherwise expects.
MARKER_BASE = 8
MARKER_SPAN = 32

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


class _ExchangeError(DynamixelError):
    """No fitting answer to an instruction; `cause` says why (timeout, out of step)."""

    def __init__(self, message: str, cause: str) -> None:
        super().__init__(message)
        self.cause = cause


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
        max_comm_failures: Tries of one transaction before it becomes a fault, and
            attempts of one resynchronisation after a failed try.
        prong_length: Prong length from the hinge [m].
        resync_timeout: Longest wait for the answer to one resynchronising read [s]
            (late answers to earlier instructions are read and discarded meanwhile).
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
    resync_timeout: float = 0.1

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
        if (not self.max_speed > 0 or self.max_comm_failures < 1 or not self.prong_length > 0
                or not self.resync_timeout > 0):
            raise DynamixelError("hinge max_speed, prong_length and resync_timeout must be "
                                 "> 0 and max_comm_failures >= 1")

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


def _instruction(dxl_id: int, instruction: int, params: list[int]) -> list[int]:
    """An instruction packet for `txPacket` (which writes the header, stuffing and CRC)."""
    length = len(params) + 3  # instruction, parameters, CRC
    packet = [0] * (length + 7)
    packet[_PKT_ID] = dxl_id
    packet[_PKT_LENGTH_L], packet[_PKT_LENGTH_H] = length & 0xFF, length >> 8
    packet[_PKT_INSTRUCTION] = instruction
    packet[_PKT_INSTRUCTION + 1:_PKT_INSTRUCTION + 1 + len(params)] = params
    return packet


def _answer_size(status: list[int]) -> int:
    """Number of parameter bytes of a (destuffed) status packet."""
    return (status[_PKT_LENGTH_L] | status[_PKT_LENGTH_H] << 8) - 4  # inst, error, CRC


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
        self._out_of_step = False
        self.model_number = 0
        #: Status packets discarded as late answers to earlier instructions.
        self.discarded_answers = 0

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
        self._out_of_step = False
        try:
            try:
                answer = self._exchange(INST_PING, [], _PING_ANSWER_SIZE, "ping")
            except _ExchangeError as exc:
                raise DynamixelError(
                    f"no Dynamixel answers as ID {cfg.dxl_id} on {cfg.port} at {cfg.baudrate} "
                    f"baud ({exc.cause}); check ID, baud rate, power and cable") from None
            model = answer[0] | answer[1] << 8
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
        self.model_number = model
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

    def _exchange(self, instruction: int, params: list[int], answer_size: int,
                  what: str) -> list[int]:
        """Send one instruction and return the parameter bytes of its answer.

        Up to `max_comm_failures` tries; before each try on a line out of step, a
        resynchronisation (see the module docstring).

        Raises:
            _ExchangeError: Every try failed, or the line could not be resynchronised.
            DynamixelError: The servo refused the instruction (its error byte).
        """
        sdk = self._sdk
        cfg = self.config
        cause = ""
        for _ in range(cfg.max_comm_failures):
            if self._out_of_step:
                self._resync(what)
            status, result, error = self._packet.txRxPacket(
                self._port, _instruction(cfg.dxl_id, instruction, params))
            if result != sdk.COMM_SUCCESS:
                self._out_of_step = True
                cause = ("timeout: no status packet" if result == sdk.COMM_RX_TIMEOUT
                         else f"{self._packet.getTxRxResult(result)}, result {result}")
                continue
            size = _answer_size(status)
            if size != answer_size:
                self._out_of_step = True
                self.discarded_answers += 1
                cause = (f"a status packet with {size} parameter bytes, expected "
                         f"{answer_size}: a late answer to an earlier instruction, discarded")
                continue
            self._check_error(error, what)
            return list(status[_PKT_PARAMETERS:_PKT_PARAMETERS + size])
        raise _ExchangeError(f"hinge servo {self.address}: {what} failed "
                              f"{cfg.max_comm_failures} times ({cause})", cause)

    def _resync(self, what: str) -> None:
        """Read and discard status packets until a marker read is answered.

        Raises:
            _ExchangeError: No marker was answered in `max_comm_failures` attempts.
        """
        sdk = self._sdk
        cfg = self.config
        port = self._port
        discarded = 0
        for attempt in range(cfg.max_comm_failures):
            marker = MARKER_BASE + attempt % MARKER_SPAN
            result = self._packet.txPacket(
                port, _instruction(cfg.dxl_id, INST_READ, [0, 0, marker, 0]))
            if result != sdk.COMM_SUCCESS:
                port.is_using = False
                continue
            port.setPacketTimeoutMillis(cfg.resync_timeout * 1000.0)
            while True:
                status, result = self._packet.rxPacket(port, False)
                if result != sdk.COMM_SUCCESS:
                    break
                if status[_PKT_ID] == cfg.dxl_id and _answer_size(status) == marker:
                    port.is_using = False
                    self._out_of_step = False
                    self.discarded_answers += discarded
                    return
                discarded += 1
            port.is_using = False
        self.discarded_answers += discarded
        if discarded:
            cause = (f"answers out of step: {discarded} late status packet(s) discarded, "
                     f"none answered any of {cfg.max_comm_failures} resynchronising reads")
        else:
            cause = (f"timeout: no status packet to {cfg.max_comm_failures} "
                     f"resynchronising reads")
        raise _ExchangeError(f"hinge servo {self.address}: {what} not sent: {cause}", cause)

    def _read(self, address: int, size: int) -> int:
        """Read a register, unsigned (raises DynamixelError after max_comm_failures tries)."""
        if self._port is None:
            raise DynamixelError(f"hinge servo {self.address} is not connected")
        data = self._exchange(INST_READ, [address & 0xFF, address >> 8, size, 0], size,
                              f"read of address {address}")
        return int.from_bytes(bytes(data), "little")

    def _write(self, address: int, size: int, value: int) -> None:
        """Write a register (raises DynamixelError after max_comm_failures tries)."""
        if self._port is None:
            raise DynamixelError(f"hinge servo {self.address} is not connected")
        data = list((value & ((1 << 8 * size) - 1)).to_bytes(size, "little"))
        self._exchange(INST_WRITE, [address & 0xFF, address >> 8, *data], 0,
                       f"write of {value} to address {address}")

    def _check_error(self, error: int, what: str) -> None:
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
