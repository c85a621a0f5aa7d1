"""The emulated controller's TCP servers: RTDE (30004), dashboard (29999), script ports."""

from __future__ import annotations

import contextlib
import logging
import re
import socket
import struct
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from bt_cable.robots.hardware.emulator import protocol as rtde
from bt_cable.robots.hardware.emulator.robot import (
    RUNTIME_PAUSED,
    RUNTIME_PLAYING,
    SAFETY_MODE_NORMAL,
    ControllerModel,
)

log = logging.getLogger(__name__)

_LISTEN_BACKLOG = 8


class _Server:
    """A listening socket with one thread per accepted connection."""

    def __init__(self, host: str, port: int, name: str) -> None:
        self.host = host
        self.port = port
        self.name = name
        self._sock: socket.socket | None = None
        self._thread: threading.Thread | None = None
        self._clients: set[socket.socket] = set()
        self._lock = threading.RLock()
        self._closing = False

    def start(self) -> None:
        """Start listening (again)."""
        sock = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        sock.bind((self.host, self.port))
        sock.listen(_LISTEN_BACKLOG)
        self.port = sock.getsockname()[1]
        self._sock = sock
        self._closing = False
        self._thread = threading.Thread(target=self._accept_loop, daemon=True,
                                        name=f"ur-emu-{self.name}-{self.host}")
        self._thread.start()

    def stop(self) -> None:
        """Stop listening and close every connection (a pulled cable, as seen by clients)."""
        self._closing = True
        if self._sock is not None:
            with contextlib.suppress(OSError):
                self._sock.shutdown(socket.SHUT_RDWR)
            self._sock.close()
            self._sock = None
        with self._lock:
            clients = list(self._clients)
            self._clients.clear()
        for c in clients:
            with contextlib.suppress(OSError):
                c.shutdown(socket.SHUT_RDWR)
            c.close()
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None

    def _accept_loop(self) -> None:
        sock = self._sock
        while not self._closing and sock is not None:
            try:
                client, _ = sock.accept()
            except OSError:
                return
            client.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
            with self._lock:
                self._clients.add(client)
            threading.Thread(target=self._serve_guarded, args=(client,), daemon=True,
                             name=f"ur-emu-{self.name}-client").start()

    def _serve_guarded(self, client: socket.socket) -> None:
        try:
            self.serve(client)
        except (ConnectionError, OSError) as exc:
            log.debug("%s: client gone: %s", self.name, exc)
        finally:
            with self._lock:
                self._clients.discard(client)
            self.disconnected(client)
            with contextlib.suppress(OSError):
                client.close()

    def serve(self, client: socket.socket) -> None:
        raise NotImplementedError

    def disconnected(self, client: socket.socket) -> None:
        """Hook: a client went away."""


@dataclass
class _RtdeClient:
    sock: socket.socket
    output: rtde.Recipe | None = None
    period_steps: int = 1
    inputs: dict[int, rtde.Recipe] = field(default_factory=dict)
    started: bool = False
    next_output_id: int = 1
    next_input_id: int = 1
    latest: bytes | None = None
    cond: threading.Condition = field(default_factory=threading.Condition)
    write_lock: threading.Lock = field(default_factory=threading.Lock)
    alive: bool = True


class RtdeServer(_Server):
    """RTDE protocol version 2 on port 30004.

    Handles protocol negotiation, the controller version, output and input recipe
    setup (typed; unknown variables are NOT_FOUND, an input variable another client
    already writes is IN_USE), start and pause, input data packages (applied to the
    model), and output data packages at each client's frequency (`publish`).

    Args:
        host: Address to listen on.
        model: The controller model.
        version: Controller version (major, minor, bugfix, build).
        port: TCP port (0: any free port).
    """

    def __init__(self, host: str, model: ControllerModel,
                 version: tuple[int, int, int, int], port: int = 30004) -> None:
        super().__init__(host, port, "rtde")
        self.model = model
        self.version = version
        self._rtde_clients: dict[socket.socket, _RtdeClient] = {}
        self._owners: dict[str, socket.socket] = {}
        self._step = 0
        self.frozen: dict[socket.socket, bytes] | None = None
        self.silent = False
        self.inputs_dropped = False  # input data packages are discarded (outputs still flow)

    def serve(self, client: socket.socket) -> None:
        state = _RtdeClient(client)
        with self._lock:
            self._rtde_clients[client] = state
        sender = threading.Thread(target=self._send_loop, args=(state,), daemon=True,
                                  name="ur-emu-rtde-send")
        sender.start()
        try:
            while True:
                kind, payload = rtde.read_package(client)
                reply = self._handle(state, kind, payload)
                if reply is not None:
                    with state.write_lock:
                        client.sendall(reply)
        finally:
            with state.cond:
                state.alive = False
                state.cond.notify_all()

    def disconnected(self, client: socket.socket) -> None:
        with self._lock:
            self._rtde_clients.pop(client, None)
            for name in [n for n, owner in self._owners.items() if owner is client]:
                del self._owners[name]

    def _handle(self, state: _RtdeClient, kind: int, payload: bytes) -> bytes | None:
        if kind == rtde.REQUEST_PROTOCOL_VERSION:
            (version,) = struct.unpack(">H", payload[:2])
            return rtde.frame(kind, bytes([1 if version in (1, 2) else 0]))
        if kind == rtde.GET_URCONTROL_VERSION:
            return rtde.frame(kind, struct.pack(">IIII", *self.version))
        if kind == rtde.CONTROL_PACKAGE_SETUP_OUTPUTS:
            (frequency,) = struct.unpack(">d", payload[:8])
            names = tuple(n for n in payload[8:].decode("ascii").split(",") if n)
            types = tuple(rtde.output_type(n) for n in names)
            recipe = rtde.Recipe.build(state.next_output_id, names, types)
            state.next_output_id = state.next_output_id % 255 + 1
            if recipe.valid:
                state.output = recipe
                state.period_steps = max(1, round(500.0 / max(min(frequency, 500.0), 1.0)))
            return rtde.frame(kind, bytes([recipe.recipe_id]) + ",".join(types).encode())
        if kind == rtde.CONTROL_PACKAGE_SETUP_INPUTS:
            names = tuple(n for n in payload.decode("ascii").split(",") if n)
            types_list: list[str] = []
            with self._lock:
                for n in names:
                    t = rtde.input_type(n)
                    owner = self._owners.get(n)
                    if t != "NOT_FOUND" and owner is not None and owner is not state.sock:
                        t = "IN_USE"
                    types_list.append(t)
                types = tuple(types_list)
                recipe = rtde.Recipe.build(state.next_input_id, names, types)
                state.next_input_id = state.next_input_id % 255 + 1
                if recipe.valid:
                    for n in names:
                        self._owners[n] = state.sock
                    state.inputs[recipe.recipe_id] = recipe
            return rtde.frame(kind, bytes([recipe.recipe_id]) + ",".join(types).encode())
        if kind == rtde.CONTROL_PACKAGE_START:
            ok = state.output is not None or bool(state.inputs)
            state.started = ok
            return rtde.frame(kind, bytes([1 if ok else 0]))
        if kind == rtde.CONTROL_PACKAGE_PAUSE:
            state.started = False
            return rtde.frame(kind, bytes([1]))
        if kind == rtde.DATA_PACKAGE:
            if not payload:
                return None
            in_recipe = state.inputs.get(payload[0])
            if in_recipe is None or self.silent or self.inputs_dropped:
                return None
            if len(payload) - 1 != in_recipe.fmt.size:
                log.warning("rtde: input package for recipe %d has %d bytes, expected %d: "
                            "ignored", payload[0], len(payload) - 1, in_recipe.fmt.size)
                return None
            self.model.apply_inputs(in_recipe.unpack(payload[1:]))
            return None
        log.debug("rtde: ignoring package type %d", kind)
        return None

    def publish(self, values: Callable[[], dict[str, object]]) -> None:
        """Called every controller cycle: queue a data package for each due client."""
        self._step += 1
        with self._lock:
            clients = [c for c in self._rtde_clients.values()
                       if c.started and c.output is not None and
                       self._step % c.period_steps == 0]
        if not clients or self.silent:
            return
        snapshot = values() if self.frozen is None or any(
            c.sock not in self.frozen for c in clients) else None
        for c in clients:
            assert c.output is not None
            if self.frozen is not None:
                package = self.frozen.get(c.sock)
                if package is None and snapshot is not None:
                    package = rtde.frame(rtde.DATA_PACKAGE, c.output.pack(snapshot))
                    self.frozen[c.sock] = package
            else:
                assert snapshot is not None
                package = rtde.frame(rtde.DATA_PACKAGE, c.output.pack(snapshot))
            with c.cond:
                c.latest = package
                c.cond.notify()

    def _send_loop(self, state: _RtdeClient) -> None:
        while True:
            with state.cond:
                while state.alive and state.latest is None:
                    state.cond.wait(timeout=0.5)
                if not state.alive:
                    return
                package, state.latest = state.latest, None
            try:
                if package is not None:
                    with state.write_lock:
                        state.sock.sendall(package)
            except OSError:
                state.alive = False
                return


class DashboardServer(_Server):
    """The dashboard server on port 29999: one command per line, one answer line each."""

    def __init__(self, host: str, model: ControllerModel, *, polyscope: str,
                 serial_number: str, port: int = 29999) -> None:
        super().__init__(host, port, "dashboard")
        self.model = model
        self.polyscope = polyscope
        self.serial_number = serial_number
        self.received: list[str] = []
        self.loaded_program = "<unnamed>"

    def serve(self, client: socket.socket) -> None:
        client.sendall(b"Connected: Universal Robots Dashboard Server\n")
        buffer = b""
        while True:
            chunk = client.recv(4096)
            if not chunk:
                return
            buffer += chunk
            while b"\n" in buffer:
                line, buffer = buffer.split(b"\n", 1)
                command = line.decode("utf-8", "replace").strip()
                self.received.append(command)
                answer, close = self.answer(command)
                client.sendall(answer.encode() + b"\n")
                if close:
                    return

    def answer(self, command: str) -> tuple[str, bool]:
        """The controller's answer to one command, and whether it closes the connection."""
        m = self.model
        c = command.strip()
        low = c.lower()
        with m.lock:
            if low == "polyscopeversion":
                return f"URSoftware {self.polyscope} (Jan 01 2024)", False
            if low == "version":
                return self.polyscope, False
            if low == "get serial number":
                return self.serial_number, False
            if low == "get robot model":
                return "UR5", False
            if low == "is in remote control":
                return "true" if m.remote_control else "false", False
            if low == "running":
                running = m.program_running and m.runtime_state == RUNTIME_PLAYING
                return f"Program running: {'true' if running else 'false'}", False
            if low == "robotmode":
                names = {3: "POWER_OFF", 4: "POWER_ON", 5: "IDLE", 7: "RUNNING"}
                return f"Robotmode: {names.get(m.robot_mode, 'RUNNING')}", False
            if low == "safetymode" or low == "safetystatus":
                names = {1: "NORMAL", 3: "PROTECTIVE_STOP", 7: "ROBOT_EMERGENCY_STOP"}
                label = "Safetymode" if low == "safetymode" else "Safetystatus"
                return f"{label}: {names.get(m.safety_mode, 'FAULT')}", False
            if low == "programstate":
                state = "PLAYING" if m.program_running and m.runtime_state == RUNTIME_PLAYING \
                    else "PAUSED" if m.runtime_state == RUNTIME_PAUSED else "STOPPED"
                return f"{state} {m.program_name or self.loaded_program}", False
            if low == "play":
                if m.safety_mode != SAFETY_MODE_NORMAL or not m.powered:
                    return "Failed to execute: play", False
                m.start_program(m.program_name or self.loaded_program, m.reg_offset)
                return "Starting program", False
            if low == "stop":
                m.stop_program("dashboard stop")
                return "Stopped", False
            if low == "pause":
                if m.program_running:
                    m.runtime_state = RUNTIME_PAUSED
                return "Pausing program", False
            if low == "power on":
                m.powered = True
                return "Powering on", False
            if low == "power off":
                m.powered = False
                m.stop_program("power off")
                return "Powering off", False
            if low == "brake release":
                m.powered = True
                m.brakes_released = True
                return "Brake releasing", False
            if low == "unlock protective stop":
                if m.unlock_protective_stop():
                    return "Protective stop releasing", False
                return "Cannot unlock protective stop until 5s after occurrence. Always " \
                    "inspect cause of protective stop before unlocking", False
            if low == "close safety popup":
                return "closing safety popup", False
            if low == "close popup":
                return "closing popup", False
            if low.startswith("popup "):
                return "showing popup", False
            if low == "restart safety":
                m.safety_mode = SAFETY_MODE_NORMAL
                m.powered = False
                return "Restarting safety", False
            if low == "get loaded program":
                return f"Loaded program: {self.loaded_program}", False
            if low.startswith("load "):
                self.loaded_program = c[5:].strip()
                return f"Loading program: {self.loaded_program}", False
            if low == "isprogramsaved":
                return f"true {self.loaded_program}", False
            if low.startswith("addtolog "):
                return "Added log message", False
            if low.startswith("setuserrole "):
                return "Setting user role: " + c[12:].strip(), False
            if low == "shutdown":
                return "Shutting down", True
            if low == "quit":
                return "Disconnected", True
        return f"could not understand: '{c}'", False


_DEF_RE = re.compile(r"^(def|sec)\s+([A-Za-z_][A-Za-z0-9_]*)\s*\(\s*\)\s*:", re.MULTILINE)
_END_RE = re.compile(r"^end\s*$", re.MULTILINE)
_OFFSET_RE = re.compile(r"global\s+reg_offset_int\s*=\s*(\d+)")


class ScriptServer(_Server):
    """A primary / secondary / real-time interface port: receives URScript programs.

    A complete program (`def name():` ... a top-level `end`) replaces the running one.
    ur_rtde's control script ("rtde_control") starts the emulated control script (the
    register offset is read from the script's `reg_offset_int`); any other program is
    recorded and ends at once, as the emulator cannot run URScript. No robot state
    messages are streamed back.
    """

    def __init__(self, host: str, port: int, model: ControllerModel) -> None:
        super().__init__(host, port, f"script{port}")
        self.model = model
        self.programs: list[str] = []

    def serve(self, client: socket.socket) -> None:
        buffer = ""
        while True:
            chunk = client.recv(65536)
            if not chunk:
                return
            buffer += chunk.decode("utf-8", "replace")
            while True:
                program, buffer = self._take_program(buffer)
                if program is None:
                    break
                self._run(program)

    @staticmethod
    def _take_program(buffer: str) -> tuple[str | None, str]:
        start = _DEF_RE.search(buffer)
        if start is None:
            return None, buffer
        end = _END_RE.search(buffer, start.end())
        if end is None:
            return None, buffer
        return buffer[start.start():end.end()], buffer[end.end():]

    def _run(self, program: str) -> None:
        self.programs.append(program)
        head = _DEF_RE.search(program)
        name = head.group(2) if head else "?"
        kind = head.group(1) if head else "def"
        if "rtde_control" in name or ("read_input_integer_register" in program and
                                      "signal_ready" in program):
            match = _OFFSET_RE.search(program)
            offset = int(match.group(1)) if match else 0
            self.model.start_program(name, offset)
        elif kind == "def":
            with self.model.lock:
                self.model.log("program", f"{name}: received ({len(program)} chars); "
                               f"URScript is not executed by the emulator")
                if self.model.program_running:
                    self.model.stop_program(f"replaced by {name}")
