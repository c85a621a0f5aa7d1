"""`UrControllerEmulator`: one emulated UR5e controller on a loopback address."""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from types import TracebackType

import numpy as np
import numpy.typing as npt

from bt_cable.errors import BackendError
from bt_cable.robots.hardware.emulator.robot import DT, ControllerModel, Event, Motion
from bt_cable.robots.hardware.emulator.servers import DashboardServer, RtdeServer, ScriptServer

Array = npt.NDArray[np.float64]

log = logging.getLogger(__name__)

#: What the emulator reports as the controller version (an e-Series, PolyScope 5.11).
CONTROLLER_VERSION = (5, 11, 1, 108318)
POLYSCOPE_VERSION = "5.11.1.108318"

#: Ports of a UR controller: RTDE, dashboard, primary, secondary, real-time.
DEFAULT_PORTS = {"rtde": 30004, "dashboard": 29999, "primary": 30001, "secondary": 30002,
                 "realtime": 30003}


class EmulatorError(BackendError):
    """The emulator could not start (address in use, not a loopback address)."""


class UrControllerEmulator:
    """A UR5e controller that the real ur_rtde client connects to, on 127.0.0.x.

    Serves RTDE (30004), the dashboard server (29999) and the script ports (30001,
    30002, 30003), and runs `ControllerModel` at 500 Hz in its own thread (see
    `robot.py` for what is emulated and how).

    Fault injection, for tests and dry runs:
        `drop_link()` / `restore_link()`: close every connection and stop listening (as
            a pulled cable looks to the client), then listen again. The emulated
            control script keeps running: a running speedL continues unless the RTDE
            watchdog is set.
        `drop_inputs(True)`: discard the clients' input data packages while the data
            packages still go out (a PC that stops talking, a one-way link): with the RTDE
            watchdog set, it stops the control script.
        `freeze_data(True)`: keep sending data packages, all with the same content (the
            timestamp stops advancing).
        `protective_stop()`, `emergency_stop()`: the safety system stops the arm.
        `hang_script(True)`: the control script stops answering (no register updates,
            new servo targets ignored): the client's commands time out.
        `set_external_wrench(w)`: what `actual_TCP_force` reports.

    Args:
        host: Loopback address to serve on (127.0.0.1, 127.0.0.2, ...).
        q_init: Initial joint positions [rad].
        ports: Port overrides by name ("rtde", "dashboard", "primary", "secondary",
            "realtime"); 0 picks a free port.
        serial_number: What "get serial number" answers.

    Raises:
        EmulatorError: If the host is not a loopback address or a port is taken.
    """

    def __init__(self, host: str = "127.0.0.1", *, q_init: Sequence[float] | Array | None = None,
                 ports: dict[str, int] | None = None,
                 serial_number: str = "20205500000") -> None:
        if not host.startswith("127."):
            raise EmulatorError(f"UrControllerEmulator: host must be a loopback address "
                                f"127.x.y.z, got {host!r}")
        unknown = set(ports or {}) - set(DEFAULT_PORTS)
        if unknown:
            raise EmulatorError(f"UrControllerEmulator: unknown port names {sorted(unknown)}; "
                                f"valid: {sorted(DEFAULT_PORTS)}")
        p = {**DEFAULT_PORTS, **(ports or {})}
        self.host = host
        self.model = ControllerModel(None if q_init is None else np.asarray(q_init, float))
        self.rtde = RtdeServer(host, self.model, CONTROLLER_VERSION, port=p["rtde"])
        self.dashboard = DashboardServer(host, self.model, polyscope=POLYSCOPE_VERSION,
                                         serial_number=serial_number, port=p["dashboard"])
        self.scripts = [ScriptServer(host, p[k], self.model)
                        for k in ("primary", "secondary", "realtime")]
        self._servers = [self.rtde, self.dashboard, *self.scripts]
        self._thread: threading.Thread | None = None
        self._running = False
        self._link_up = False
        self.cycles = 0
        self.late_cycles = 0

    # -- lifecycle ----------------------------------------------------------------------
    def start(self) -> UrControllerEmulator:
        """Start serving and the 500 Hz controller loop."""
        if self._running:
            return self
        self._listen()
        self._running = True
        self._thread = threading.Thread(target=self._loop, daemon=True,
                                        name=f"ur-emu-control-{self.host}")
        self._thread.start()
        return self

    def _listen(self) -> None:
        started = []
        try:
            for s in self._servers:
                s.start()
                started.append(s)
        except OSError as exc:
            for s in started:
                s.stop()
            raise EmulatorError(f"UrControllerEmulator on {self.host}: cannot listen on "
                                f"port {s.port}: {exc}") from exc
        self._link_up = True

    def close(self) -> None:
        """Stop the loop and every server (safe to call twice)."""
        self._running = False
        if self._thread is not None:
            self._thread.join(timeout=2.0)
            self._thread = None
        for s in self._servers:
            s.stop()
        self._link_up = False

    def __enter__(self) -> UrControllerEmulator:
        return self.start()

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()

    @property
    def ports(self) -> dict[str, int]:
        """The ports actually listened on."""
        return {"rtde": self.rtde.port, "dashboard": self.dashboard.port,
                "primary": self.scripts[0].port, "secondary": self.scripts[1].port,
                "realtime": self.scripts[2].port}

    def _loop(self) -> None:
        t_next = time.monotonic()
        while self._running:
            now = time.monotonic()
            if now < t_next:
                time.sleep(min(t_next - now, DT))
                continue
            steps = 0
            while t_next <= now and steps < 25:
                self.model.step()
                self.rtde.publish(self.model.outputs)
                self.cycles += 1
                t_next += DT
                steps += 1
            if t_next <= now:  # far behind (a loaded machine): do not try to catch up
                self.late_cycles += int((now - t_next) / DT)
                t_next = now + DT

    # -- state for tests ----------------------------------------------------------------
    def joint_positions(self) -> Array:
        """Actual joint positions [rad]."""
        with self.model.lock:
            return self.model.q.copy()

    def joint_velocities(self) -> Array:
        """Actual joint velocities [rad/s]."""
        with self.model.lock:
            return self.model.qd.copy()

    def controller_time(self) -> float:
        """Controller time [s] (what `timestamp` reports when not frozen)."""
        with self.model.lock:
            return self.model.time

    @property
    def motion(self) -> Motion:
        """What drives the joints now."""
        with self.model.lock:
            return self.model.motion

    @property
    def program_running(self) -> bool:
        with self.model.lock:
            return self.model.program_running

    def events(self, kind: str | None = None) -> list[Event]:
        """Events so far (of one kind if given)."""
        with self.model.lock:
            return [e for e in self.model.events if kind is None or e.kind == kind]

    def wait_for(self, predicate: str, timeout: float = 10.0) -> bool:
        """Wait until "program_running", "stopped" (no joint moves) or "moving" holds."""
        checks = {
            "program_running": lambda: self.program_running,
            "stopped": lambda: not np.any(self.joint_velocities()),
            "moving": lambda: bool(np.any(self.joint_velocities())),
        }
        if predicate not in checks:
            raise ValueError(f"wait_for: unknown predicate {predicate!r}; valid: "
                             f"{sorted(checks)}")
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if checks[predicate]():
                return True
            time.sleep(0.01)
        return bool(checks[predicate]())

    # -- fault injection ----------------------------------------------------------------
    def drop_link(self) -> None:
        """Close every connection and stop listening (the control script keeps running)."""
        with self.model.lock:
            self.model.log("link", "dropped")
        for s in self._servers:
            s.stop()
        self._link_up = False

    def restore_link(self) -> None:
        """Listen again after `drop_link`."""
        if not self._link_up:
            self._listen()
            with self.model.lock:
                self.model.log("link", "restored")

    def drop_inputs(self, dropped: bool = True) -> None:
        """Discard every input data package from the clients (or take them again)."""
        self.rtde.inputs_dropped = dropped
        with self.model.lock:
            self.model.log("link", "inputs dropped" if dropped else "inputs taken")

    def freeze_data(self, frozen: bool = True) -> None:
        """Repeat the last data package to every client (stale timestamps), or stop that."""
        self.rtde.frozen = {} if frozen else None
        with self.model.lock:
            self.model.log("link", "data frozen" if frozen else "data live")

    def protective_stop(self, why: str = "injected") -> None:
        """The safety system stops the arm (protective stop, program paused)."""
        self.model.protective_stop(why)

    def emergency_stop(self, why: str = "injected") -> None:
        """Emergency stop: the arm stops, the program ends, power goes off."""
        self.model.emergency_stop(why)

    def hang_script(self, hung: bool = True) -> None:
        """The control script stops answering commands (or answers again)."""
        with self.model.lock:
            self.model.script_hung = hung
            if hung:
                self.model.regs.out_int[self.model.reg_offset] = 0
            self.model.log("program", "script hung" if hung else "script answering")

    def set_external_wrench(self, wrench_base: Sequence[float] | Array) -> None:
        """External wrench at the TCP in base axes [N, N m] (what actual_TCP_force reads)."""
        w = np.asarray(wrench_base, dtype=float).reshape(6)
        with self.model.lock:
            self.model.wrench_base = w.copy()

    def set_joint_positions(self, q: Sequence[float] | Array) -> None:
        """Teleport the joints (only while nothing moves)."""
        with self.model.lock:
            self.model.q = np.asarray(q, dtype=float).reshape(6).copy()
            self.model.qd[:] = 0.0
            self.model.motion = Motion.HOLD
