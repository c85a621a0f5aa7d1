"""Robotiq 2F-85 gripper over the URCap's ASCII socket protocol (TCP port 63352).

The Robotiq URCap on the UR controller forwards a line protocol to the gripper:
``SET ACT 1`` (activate), ``SET GTO 1`` (go to the requested position), ``SET POS p SPE s
FOR f`` (position, speed and force requests, each 0-255), each answered ``ack``; and
``GET STA|PRE|POS|OBJ|FLT``, answered ``<VAR> <n>`` (for example ``POS 128``). Position
0 is fully open (85 mm between the fingers) and 255 fully closed.

`RobotiqGripper` implements the `Gripper` of the robot abstraction. Every call is one
short request/response on an open socket (loopback or the cell's LAN: about a
millisecond); a socket error, a timeout or a malformed answer becomes a `Fault`
instead of an exception, and the driver then stays faulted until `connect` again.
"""

from __future__ import annotations

import socket
import time
from collections.abc import Callable
from dataclasses import dataclass

from bt_cable.errors import BackendError
from bt_cable.robots.interface import Fault, FaultKind, Gripper

#: The URCap's gripper socket port.
DEFAULT_PORT = 63352

#: Full stroke of the 2F-85 [m].
STROKE_2F85 = 0.085

#: Grip force range of the 2F-85 that FOR 0..255 spans [N].
FORCE_RANGE_2F85 = (20.0, 235.0)

#: Finger speed range that SPE 0..255 spans [m/s].
SPEED_RANGE_2F85 = (0.020, 0.150)

#: `GET STA` values (gripper status).
STA_RESET, STA_ACTIVATING, STA_ACTIVE = 0, 1, 3

#: `GET OBJ` values (object detection).
OBJ_MOVING, OBJ_CONTACT_OPENING, OBJ_CONTACT_CLOSING, OBJ_AT_POSITION = 0, 1, 2, 3

#: `GET FLT` fault codes of the 2F-85 (0: none), as documented by Robotiq.
FAULT_CODES: dict[int, str] = {
    0x05: "action delayed: activation must complete first",
    0x07: "activation bit not set",
    0x08: "maximum operating temperature exceeded",
    0x09: "no communication for at least 1 s",
    0x0A: "under minimum operating voltage",
    0x0B: "automatic release in progress",
    0x0C: "internal fault",
    0x0D: "activation fault",
    0x0E: "overcurrent",
    0x0F: "automatic release completed",
}

VARIABLES = ("ACT", "GTO", "STA", "PRE", "POS", "OBJ", "FLT", "SPE", "FOR")


class RobotiqError(BackendError):
    """The gripper cannot be reached, activated or commanded (carries host and port)."""


@dataclass(frozen=True)
class RobotiqConfig:
    """Where the gripper is and how its 0-255 registers map to SI units.

    Attributes:
        host: IP address or name of the UR controller running the URCap.
        port: TCP port of the URCap's gripper socket.
        timeout: Socket timeout of one request [s].
        activation_timeout: How long activation may take [s] (about 1-3 s on hardware).
        stroke: Finger separation at position 0 [m] (85 mm for the 2F-85).
        open_position: Register value of the fully open fingers (0 unless calibrated).
        closed_position: Register value of the closed fingers (255 unless calibrated).
        force_range: Force [N] at FOR 0 and FOR 255.
        speed_range: Finger speed [m/s] at SPE 0 and SPE 255.
        speed: Finger speed of grip and release [m/s].
    """

    host: str
    port: int = DEFAULT_PORT
    timeout: float = 1.0
    activation_timeout: float = 5.0
    stroke: float = STROKE_2F85
    open_position: int = 0
    closed_position: int = 255
    force_range: tuple[float, float] = FORCE_RANGE_2F85
    speed_range: tuple[float, float] = SPEED_RANGE_2F85
    speed: float = 0.05

    def __post_init__(self) -> None:
        if not self.host:
            raise RobotiqError("gripper host must be a non-empty address")
        if not 0 < self.port < 65536:
            raise RobotiqError(f"gripper port must be in 1..65535, got {self.port}")
        if not (self.timeout > 0 and self.activation_timeout > 0):
            raise RobotiqError("gripper timeout and activation_timeout must be > 0 s, got "
                               f"{self.timeout} and {self.activation_timeout}")
        if not self.stroke > 0:
            raise RobotiqError(f"gripper stroke must be > 0 m, got {self.stroke}")
        if not 0 <= self.open_position < self.closed_position <= 255:
            raise RobotiqError("gripper positions need 0 <= open_position < closed_position "
                               f"<= 255, got {self.open_position} and {self.closed_position}")
        for name in ("force_range", "speed_range"):
            lo, hi = getattr(self, name)
            if not 0 <= lo < hi:
                raise RobotiqError(f"gripper {name} must be (low, high) with 0 <= low < high, "
                                   f"got {(lo, hi)}")
        if not self.speed > 0:
            raise RobotiqError(f"gripper speed must be > 0 m/s, got {self.speed}")

    def width_to_position(self, width: float) -> int:
        """Register value (0-255) of a finger separation [m], clamped to the stroke."""
        frac = min(max(width / self.stroke, 0.0), 1.0)
        span = self.closed_position - self.open_position
        return round(self.closed_position - frac * span)

    def position_to_width(self, position: int) -> float:
        """Finger separation [m] of a register value (0-255)."""
        span = self.closed_position - self.open_position
        frac = (self.closed_position - position) / span
        return float(min(max(frac, 0.0), 1.0) * self.stroke)

    def force_to_register(self, force: float) -> int:
        """FOR register value (0-255) of a grip force [N], clamped to the range."""
        return _to_register(force, self.force_range)

    def speed_to_register(self, speed: float) -> int:
        """SPE register value (0-255) of a finger speed [m/s], clamped to the range."""
        return _to_register(speed, self.speed_range)


def _to_register(value: float, value_range: tuple[float, float]) -> int:
    lo, hi = value_range
    frac = min(max((value - lo) / (hi - lo), 0.0), 1.0)
    return round(255 * frac)


class RobotiqGripper(Gripper):
    """The 2F-85 behind the URCap socket.

    Args:
        config: Address, timeouts and calibration.
        sleep: Sleep function used while waiting for activation (tests pass a fast one).

    Call `connect()` (activates the gripper) before anything else; `close()` at the end.
    """

    def __init__(self, config: RobotiqConfig,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.config = config
        self._sleep = sleep
        self._sock: socket.socket | None = None
        self._buffer = b""
        self._fault: Fault | None = None
        self._last_position = config.open_position
        self._last_obj = OBJ_AT_POSITION

    @property
    def address(self) -> str:
        """host:port of the gripper socket."""
        return f"{self.config.host}:{self.config.port}"

    def connect(self) -> None:
        """Open the socket, activate the gripper and enable motion (GTO 1).

        Blocks until the gripper reports STA 3 (active) or `activation_timeout` passes.

        Raises:
            RobotiqError: The socket cannot be opened, the gripper does not answer, does
                not activate in time, or reports a fault.
        """
        self.close()
        cfg = self.config
        try:
            self._sock = socket.create_connection((cfg.host, cfg.port), timeout=cfg.timeout)
            self._sock.settimeout(cfg.timeout)
        except OSError as exc:
            raise RobotiqError(f"cannot connect to the Robotiq URCap at {self.address}: "
                               f"{exc} (is the UR controller on, the URCap installed and "
                               f"its port {cfg.port} reachable?)") from exc
        self._fault = None
        try:
            if self.get("STA") != STA_ACTIVE:
                self.set_vars(ACT=1)
                deadline = time.monotonic() + cfg.activation_timeout
                while (status := self.get("STA")) != STA_ACTIVE:
                    if time.monotonic() > deadline:
                        raise RobotiqError(
                            f"Robotiq gripper at {self.address} did not activate within "
                            f"{cfg.activation_timeout:g} s (STA {status}, FLT "
                            f"{self.get('FLT')})")
                    self._sleep(0.02)
            self.set_vars(GTO=1)
            code = self.get("FLT")
            if code:
                raise RobotiqError(f"Robotiq gripper at {self.address} reports fault "
                                   f"{code:#04x}: {FAULT_CODES.get(code, 'unknown fault')}")
            self._last_position = self.get("POS")
        except RobotiqError:
            self.close()
            raise

    def close(self) -> None:
        """Close the socket (safe to call twice)."""
        if self._sock is not None:
            try:
                self._sock.close()
            finally:
                self._sock = None
                self._buffer = b""

    # -- protocol -----------------------------------------------------------------

    def _request(self, line: str) -> str:
        if self._sock is None:
            raise RobotiqError(f"Robotiq gripper at {self.address} is not connected")
        try:
            self._sock.sendall((line + "\n").encode("ascii"))
            while b"\n" not in self._buffer:
                chunk = self._sock.recv(256)
                if not chunk:
                    raise RobotiqError(f"Robotiq gripper at {self.address} closed the "
                                       f"connection (after {line!r})")
                self._buffer += chunk
        except TimeoutError as exc:
            raise RobotiqError(f"Robotiq gripper at {self.address} did not answer {line!r} "
                               f"within {self.config.timeout:g} s") from exc
        except OSError as exc:
            raise RobotiqError(f"Robotiq gripper at {self.address}: socket error on "
                               f"{line!r}: {exc}") from exc
        reply, _, self._buffer = self._buffer.partition(b"\n")
        return reply.decode("ascii", errors="replace").strip()

    def set_vars(self, **values: int) -> None:
        """Send one ``SET NAME v ...`` request and check its ``ack``.

        Raises:
            RobotiqError: Unknown variable, value out of 0-255, no ack, socket error.
        """
        parts = []
        for name, value in values.items():
            if name not in VARIABLES:
                raise RobotiqError(f"unknown Robotiq variable {name!r}; known: "
                                   f"{', '.join(VARIABLES)}")
            if not 0 <= int(value) <= 255:
                raise RobotiqError(f"Robotiq {name} must be in 0..255, got {value}")
            parts.append(f"{name} {int(value)}")
        line = "SET " + " ".join(parts)
        reply = self._request(line)
        if reply != "ack":
            raise RobotiqError(f"Robotiq gripper at {self.address} answered {reply!r} to "
                               f"{line!r}, expected 'ack'")

    def get(self, name: str) -> int:
        """Send ``GET NAME`` and return its integer value.

        Raises:
            RobotiqError: Unknown variable, malformed answer, socket error or timeout.
        """
        if name not in VARIABLES:
            raise RobotiqError(f"unknown Robotiq variable {name!r}; known: "
                               f"{', '.join(VARIABLES)}")
        reply = self._request(f"GET {name}")
        var, _, value = reply.partition(" ")
        if var != name or not value.strip().isdigit():
            raise RobotiqError(f"Robotiq gripper at {self.address} answered {reply!r} to "
                               f"'GET {name}', expected '{name} <0-255>'")
        return int(value)

    def _guarded(self, action: Callable[[], None]) -> None:
        if self._fault is not None:
            return
        try:
            action()
        except RobotiqError as exc:
            self._fault = Fault(FaultKind.LOST_LINK, f"gripper link: {exc}")

    def _move(self, position: int, force: float) -> None:
        cfg = self.config
        self.set_vars(POS=position, SPE=cfg.speed_to_register(cfg.speed),
                      FOR=cfg.force_to_register(force))
        self.set_vars(GTO=1)

    # -- Gripper ------------------------------------------------------------------

    def grip(self, *, force: float) -> None:
        if not force > 0:
            raise RobotiqError(f"grip force must be > 0 N, got {force}")
        self._guarded(lambda: self._move(self.config.closed_position, force))

    def release(self) -> None:
        self._guarded(lambda: self._move(self.config.open_position, self.config.force_range[0]))

    def move_to_width(self, width: float, *, force: float) -> None:
        """Open or close to a finger separation `width` [m] with at most `force` [N]."""
        self._guarded(lambda: self._move(self.config.width_to_position(width), force))

    def _poll(self) -> None:
        def read() -> None:
            self._last_position = self.get("POS")
            self._last_obj = self.get("OBJ")
        self._guarded(read)

    def width(self) -> float:
        self._poll()
        return self.config.position_to_width(self._last_position)

    def is_holding(self) -> bool:
        self._poll()
        return self._last_obj in (OBJ_CONTACT_OPENING, OBJ_CONTACT_CLOSING)

    def link_fault(self) -> Fault | None:
        """The latched socket fault (lost connection, timeout), or None; no I/O."""
        return self._fault

    def fault(self) -> Fault | None:
        if self._fault is not None:
            return self._fault
        try:
            code = self.get("FLT")
        except RobotiqError as exc:
            self._fault = Fault(FaultKind.LOST_LINK, f"gripper link: {exc}")
            return self._fault
        if code:
            # A gripper fault clears when the cause is gone and the gripper is reactivated;
            # it is reported each time it is read, not latched.
            return Fault(FaultKind.DEVICE_ERROR,
                         f"gripper fault {code:#04x}: {FAULT_CODES.get(code, 'unknown fault')}",
                         {"flt": float(code)})
        return None
