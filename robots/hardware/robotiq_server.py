"""A loopback server speaking the Robotiq URCap socket protocol, for tests and dry runs.

It emulates a 2F-85 behind the URCap: activation that takes a while (STA 0 -> 1 -> 3),
finger motion over wall-clock time at the requested speed, an object that stops the
fingers when they close onto it (OBJ 2) at a configurable width, and injected faults
(a FLT code, a dropped connection, or a server that stops answering).

Example:
    >>> with RobotiqServer(object_width=0.0184) as server:  # doctest: +SKIP
    ...     gripper = RobotiqGripper(RobotiqConfig("127.0.0.1", server.port))
"""

from __future__ import annotations

import contextlib
import socket
import threading
import time
from types import TracebackType

from bt_cable.robots.hardware.robotiq import (
    OBJ_AT_POSITION,
    OBJ_CONTACT_CLOSING,
    OBJ_CONTACT_OPENING,
    OBJ_MOVING,
    SPEED_RANGE_2F85,
    STA_ACTIVATING,
    STA_ACTIVE,
    STA_RESET,
    STROKE_2F85,
    VARIABLES,
)


class RobotiqServer:
    """An emulated 2F-85 on 127.0.0.1 (an ephemeral port unless one is given).

    Args:
        port: TCP port to listen on; 0 picks a free one (read `port` afterwards).
        activation_time: Time from ``SET ACT 1`` to STA 3 [s].
        object_width: Finger separation at which a closing motion meets an object [m],
            or None for no object.
        stroke: Finger separation at position 0 [m].
        speed_range: Finger speed at SPE 0 and 255 [m/s].
    """

    def __init__(self, port: int = 0, *, activation_time: float = 0.05,
                 object_width: float | None = None, stroke: float = STROKE_2F85,
                 speed_range: tuple[float, float] = SPEED_RANGE_2F85) -> None:
        self.activation_time = activation_time
        self.object_width = object_width
        self.stroke = stroke
        self.speed_range = speed_range
        self.commands: list[str] = []
        self.fault_code = 0
        self.silent = False
        self._lock = threading.Lock()
        self._regs = {name: 0 for name in VARIABLES}
        self._activated_at: float | None = None
        self._position = 0.0  # continuous register position
        self._last_update = time.monotonic()
        self._obj = OBJ_AT_POSITION
        self._listener = socket.create_server(("127.0.0.1", port))
        self._listener.settimeout(0.1)
        self.port = int(self._listener.getsockname()[1])
        self._clients: list[socket.socket] = []
        self._running = True
        self._thread = threading.Thread(target=self._serve, name="robotiq-server", daemon=True)
        self._thread.start()

    # -- control of the emulation ---------------------------------------------------

    def inject_fault(self, code: int) -> None:
        """Report FLT `code` from now on (0 clears); a fault also stops the fingers."""
        with self._lock:
            self._update()
            self.fault_code = code

    def drop_connections(self) -> None:
        """Close every client connection (as a controller reboot would)."""
        with self._lock:
            for client in self._clients:
                with contextlib.suppress(OSError):
                    client.shutdown(socket.SHUT_RDWR)
                client.close()
            self._clients.clear()

    def position(self) -> float:
        """The emulated finger position (register units, 0 open .. 255 closed)."""
        with self._lock:
            self._update()
            return self._position

    def close(self) -> None:
        """Stop serving and close every socket."""
        self._running = False
        self._thread.join(timeout=2.0)
        self.drop_connections()
        self._listener.close()

    def __enter__(self) -> RobotiqServer:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    # -- emulation ------------------------------------------------------------------

    def _status(self) -> int:
        if self._regs["ACT"] != 1 or self._activated_at is None:
            return STA_RESET
        if time.monotonic() - self._activated_at < self.activation_time:
            return STA_ACTIVATING
        return STA_ACTIVE

    def _update(self) -> None:
        """Advance the fingers to now."""
        now = time.monotonic()
        dt, self._last_update = now - self._last_update, now
        if self._status() != STA_ACTIVE or self._regs["GTO"] != 1 or self.fault_code:
            return
        target = float(self._regs["PRE"])
        lo, hi = self.speed_range
        speed = lo + (hi - lo) * self._regs["SPE"] / 255.0  # [m/s]
        step = speed / self.stroke * 255.0 * dt  # [register units]
        contact = None
        if self.object_width is not None:
            contact = 255.0 * (1.0 - self.object_width / self.stroke)
        pos = self._position
        if target > pos:
            new = min(target, pos + step)
            if contact is not None and pos <= contact < new:
                self._position, self._obj = contact, OBJ_CONTACT_CLOSING
                return
        else:
            new = max(target, pos - step)
        self._position = new
        if abs(new - target) < 1e-9:
            self._obj = OBJ_AT_POSITION
        elif self._obj != OBJ_CONTACT_OPENING:
            self._obj = OBJ_MOVING

    def _handle(self, line: str) -> str:
        words = line.split()
        with self._lock:
            self._update()
            self.commands.append(line)
            if len(words) >= 3 and words[0] == "SET" and len(words) % 2 == 1:
                pairs = list(zip(words[1::2], words[2::2], strict=True))
                for name, value in pairs:
                    if name not in VARIABLES or not value.isdigit() or int(value) > 255:
                        return "err"
                for name, value in pairs:
                    self._set(name, int(value))
                return "ack"
            if len(words) == 2 and words[0] == "GET" and words[1] in VARIABLES:
                return f"{words[1]} {self._get(words[1])}"
            return "err"

    def _set(self, name: str, value: int) -> None:
        if name == "POS":
            self._regs["PRE"] = value
            if self._obj in (OBJ_AT_POSITION, OBJ_CONTACT_CLOSING, OBJ_CONTACT_OPENING):
                self._obj = OBJ_MOVING
            return
        if name == "ACT":
            if value == 1 and self._regs["ACT"] != 1:
                self._activated_at = time.monotonic()
            elif value == 0:
                self._activated_at = None
                self.fault_code = 0
        self._regs[name] = value

    def _get(self, name: str) -> int:
        if name == "STA":
            return self._status()
        if name == "POS":
            return round(self._position)
        if name == "OBJ":
            return self._obj
        if name == "FLT":
            return self.fault_code
        return self._regs[name]

    def _serve(self) -> None:
        while self._running:
            try:
                client, _ = self._listener.accept()
            except TimeoutError:
                continue
            except OSError:
                return
            with self._lock:
                self._clients.append(client)
            threading.Thread(target=self._client, args=(client,), daemon=True).start()

    def _client(self, client: socket.socket) -> None:
        buffer = b""
        client.settimeout(0.2)
        while self._running:
            try:
                chunk = client.recv(256)
            except TimeoutError:
                continue
            except OSError:
                return
            if not chunk:
                return
            buffer += chunk
            while b"\n" in buffer:
                raw, _, buffer = buffer.partition(b"\n")
                reply = self._handle(raw.decode("ascii", errors="replace").strip())
                if self.silent:
                    continue
                try:
                    client.sendall((reply + "\n").encode("ascii"))
                except OSError:
                    return
