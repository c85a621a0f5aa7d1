"""An X-series Dynamixel servo on a pseudo-terminal, speaking Protocol 2.0 (for tests).

`DynamixelEmulator` opens a pty pair (`os.openpty`) and answers PING, READ, WRITE and
REBOOT instruction packets on the master end, so that the real `dynamixel_sdk`
`PortHandler` / `PacketHandler` can open the slave end (`port_name`) as if it were a
U2D2 serial adapter. It keeps an X-series control table: torque enable, goal position,
profile velocity, present position moving toward the goal over wall-clock time, the
hardware error status (with the status packet's alert bit), a mode in which the
servo stops answering, and late answers (`answer_late`): a status packet held back
past the client's timeout and sent when the next instruction arrives, so that it
reaches the client after that instruction cleared the port, while it waits for its own
answer.
"""

from __future__ import annotations

import contextlib
import os
import select
import threading
import time
import tty
from types import TracebackType

from bt_cable.robots.hardware.dynamixel_hinge import (
    ADDR_HARDWARE_ERROR,
    ADDR_MODEL_NUMBER,
    ADDR_MOVING,
    ADDR_OPERATING_MODE,
    ADDR_PRESENT_POSITION,
    ADDR_PROFILE_VELOCITY,
    ADDR_TORQUE_ENABLE,
    GOAL_POSITION_ADDR,
    POSITION_CONTROL_MODE,
    VELOCITY_UNIT_RPM,
)

HEADER = b"\xff\xff\xfd\x00"
INST_PING, INST_READ, INST_WRITE, INST_REBOOT, INST_STATUS = 0x01, 0x02, 0x03, 0x08, 0x55
ERR_INSTRUCTION, ERR_CRC, ERR_DATA_RANGE, ERR_ACCESS = 0x02, 0x03, 0x04, 0x07
ERR_ALERT = 0x80
TABLE_SIZE = 256

#: Model number of an XM430-W350.
XM430_W350 = 1020

#: Control-table fields: address -> size [bytes] (the ones the emulator interprets).
_FIELDS = {ADDR_MODEL_NUMBER: 2, ADDR_OPERATING_MODE: 1, ADDR_TORQUE_ENABLE: 1,
           ADDR_HARDWARE_ERROR: 1, ADDR_PROFILE_VELOCITY: 4, GOAL_POSITION_ADDR: 4,
           ADDR_MOVING: 1, ADDR_PRESENT_POSITION: 4}

#: EEPROM area: writable only with torque off.
_EEPROM_END = 64


def crc16(data: bytes) -> int:
    """The Protocol 2.0 CRC-16 (polynomial 0x8005, initial value 0, not reflected)."""
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def add_stuffing(payload: bytes) -> bytes:
    """Insert 0xFD after every FF FF FD in a packet's instruction + parameters."""
    return payload.replace(b"\xff\xff\xfd", b"\xff\xff\xfd\xfd")


def remove_stuffing(payload: bytes) -> bytes:
    """Undo `add_stuffing`."""
    return payload.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


def status_packet(dxl_id: int, error: int, params: bytes = b"") -> bytes:
    """A complete status packet (header, length, 0x55, error, params, CRC)."""
    body = add_stuffing(bytes([INST_STATUS, error]) + params)
    length = len(body) + 2
    packet = HEADER + bytes([dxl_id, length & 0xFF, length >> 8]) + body
    crc = crc16(packet)
    return packet + bytes([crc & 0xFF, crc >> 8])


class DynamixelEmulator:
    """One emulated X-series servo on a pty.

    Args:
        dxl_id: The servo's ID (1..252).
        model_number: Reported by PING.
        initial_position: Present position at start [ticks].

    Attributes:
        port_name: The pty slave path to give `PortHandler`.
        silent: When True the servo receives but never answers (cable pulled).
        stall_position: If set, the present position cannot increase past this value
            [ticks] (an obstacle that the prongs push against).
        packets: Number of instruction packets addressed to this servo.
        late_sent: Number of late answers sent so far (see `answer_late`).
    """

    def __init__(self, dxl_id: int = 1, *, model_number: int = XM430_W350,
                 initial_position: int = 2048) -> None:
        self.dxl_id = dxl_id
        self.silent = False
        self.stall_position: int | None = None
        self.packets = 0
        self.late_sent = 0
        self._late_answers = 0
        self._held = b""
        self._table = bytearray(TABLE_SIZE)
        self._lock = threading.Lock()
        self._write(ADDR_MODEL_NUMBER, 2, model_number)
        self._write(ADDR_OPERATING_MODE, 1, POSITION_CONTROL_MODE)
        self._position = float(initial_position)
        self._write(GOAL_POSITION_ADDR, 4, initial_position)
        self._last = time.monotonic()
        self._master, self._slave = os.openpty()
        tty.setraw(self._slave)
        self.port_name = os.ttyname(self._slave)
        self._running = True
        self._thread = threading.Thread(target=self._serve, name="dxl-emulator", daemon=True)
        self._thread.start()

    # -- control of the emulation ---------------------------------------------------

    def set_hardware_error(self, bits: int) -> None:
        """Set the hardware error status (bit 0 voltage, 2 overheating, 5 overload...).

        As on the servo, a hardware error turns the torque off; only REBOOT clears it.
        """
        with self._lock:
            self._update()
            self._write(ADDR_HARDWARE_ERROR, 1, bits)
            if bits:
                self._write(ADDR_TORQUE_ENABLE, 1, 0)

    def answer_late(self, count: int = 1) -> None:
        """Hold back each of the next `count` answers until the next instruction arrives.

        A held status packet is sent just before the answer to the instruction after
        it: the client has timed out on the held one and has cleared its port to send
        the next, so the late packet is the first that it reads for that one. Answers
        stay in order, as on the bus; `count` > 1 makes a run of late answers (each
        released by the next instruction, itself answered late while the run lasts).
        """
        if count < 0:
            raise ValueError(f"count must be >= 0, got {count}")
        with self._lock:
            self._late_answers = count

    def read_field(self, address: int) -> int:
        """Current value of a control-table field the emulator knows."""
        with self._lock:
            self._update()
            return self._read(address, _FIELDS[address])

    def close(self) -> None:
        """Stop the emulator and close both ends of the pty."""
        self._running = False
        self._thread.join(timeout=2.0)
        for fd in (self._master, self._slave):
            with contextlib.suppress(OSError):
                os.close(fd)

    def __enter__(self) -> DynamixelEmulator:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- the control table ----------------------------------------------------------

    def _read(self, address: int, size: int) -> int:
        return int.from_bytes(self._table[address:address + size], "little", signed=size == 4)

    def _write(self, address: int, size: int, value: int) -> None:
        self._table[address:address + size] = int(value).to_bytes(size, "little",
                                                                   signed=size == 4)

    def _update(self) -> None:
        now = time.monotonic()
        dt, self._last = now - self._last, now
        moving = 0
        if self._read(ADDR_TORQUE_ENABLE, 1) == 1:
            goal = float(self._read(GOAL_POSITION_ADDR, 4))
            velocity = self._read(ADDR_PROFILE_VELOCITY, 4)
            if velocity == 0:  # 0: the fastest the servo can go
                new = goal
            else:
                step = velocity * VELOCITY_UNIT_RPM / 60.0 * 4096.0 * dt  # [ticks]
                new = self._position + max(-step, min(step, goal - self._position))
            stall = self.stall_position
            if stall is not None and self._position <= stall < new:
                new = float(stall)
            self._position = new
            moving = int(abs(self._position - goal) > 0.5)
        self._write(ADDR_PRESENT_POSITION, 4, round(self._position))
        self._write(ADDR_MOVING, 1, moving)

    def _execute(self, inst: int, params: bytes) -> bytes:
        """The status packet answering one instruction (empty: none)."""
        alert = ERR_ALERT if self._read(ADDR_HARDWARE_ERROR, 1) else 0
        if inst == INST_PING:
            model = self._read(ADDR_MODEL_NUMBER, 2)
            return status_packet(self.dxl_id, alert, bytes([model & 0xFF, model >> 8, 52]))
        if inst == INST_READ and len(params) == 4:
            address = params[0] | params[1] << 8
            length = params[2] | params[3] << 8
            if address + length > TABLE_SIZE:
                return status_packet(self.dxl_id, ERR_ACCESS | alert)
            return status_packet(self.dxl_id, alert,
                                 bytes(self._table[address:address + length]))
        if inst == INST_WRITE and len(params) >= 3:
            address = params[0] | params[1] << 8
            data = params[2:]
            if address + len(data) > TABLE_SIZE or address in (ADDR_MODEL_NUMBER,
                                                               ADDR_PRESENT_POSITION,
                                                               ADDR_HARDWARE_ERROR):
                return status_packet(self.dxl_id, ERR_ACCESS | alert)
            if address < _EEPROM_END and self._read(ADDR_TORQUE_ENABLE, 1):
                return status_packet(self.dxl_id, ERR_ACCESS | alert)
            if address == ADDR_TORQUE_ENABLE and data[0] == 1 and alert:
                return status_packet(self.dxl_id, ERR_ACCESS | alert)
            self._table[address:address + len(data)] = data
            return status_packet(self.dxl_id, alert)
        if inst == INST_REBOOT:
            self._write(ADDR_HARDWARE_ERROR, 1, 0)
            self._write(ADDR_TORQUE_ENABLE, 1, 0)
            return status_packet(self.dxl_id, 0)
        return status_packet(self.dxl_id, ERR_INSTRUCTION | alert)

    # -- the serial line ------------------------------------------------------------

    def _serve(self) -> None:
        buffer = b""
        while self._running:
            try:
                ready, _, _ = select.select([self._master], [], [], 0.05)
                if not ready:
                    continue
                buffer += os.read(self._master, 1024)
            except OSError:
                return
            buffer = self._consume(buffer)

    def _consume(self, buffer: bytes) -> bytes:
        while True:
            start = buffer.find(HEADER)
            if start < 0:
                return buffer[-3:]
            buffer = buffer[start:]
            if len(buffer) < 7:
                return buffer
            length = buffer[5] | buffer[6] << 8
            total = 7 + length
            if len(buffer) < total:
                return buffer
            packet, buffer = buffer[:total], buffer[total:]
            dxl_id = packet[4]
            if dxl_id != self.dxl_id:
                continue
            with self._lock:
                self.packets += 1
                self._update()
                crc = packet[-2] | packet[-1] << 8
                if crc != crc16(packet[:-2]):
                    reply = status_packet(self.dxl_id, ERR_CRC)
                else:
                    body = remove_stuffing(packet[7:-2])
                    reply = self._execute(body[0], body[1:])
                    self._update()
                late, self._held = self._held, b""
                if reply and self._late_answers > 0:
                    self._late_answers -= 1
                    self._held, reply = reply, b""
                out = b"" if self.silent else late + reply
                self.late_sent += bool(late) and not self.silent
            if out:
                os.write(self._master, out)
