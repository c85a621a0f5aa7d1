"""Run a `UrControllerEmulator` in a child process and drive it from the parent.

ur_rtde's Python bindings hold the GIL while they block (connecting, waiting for the
controller's answer), so an emulator in the same process as the client deadlocks: it
must run in another process, like a real controller.
"""

from __future__ import annotations

import multiprocessing as mp
import multiprocessing.connection as mpc
import threading
import traceback
from collections.abc import Sequence
from types import TracebackType
from typing import Any

import numpy as np
import numpy.typing as npt

from bt_cable.robots.hardware.emulator.controller import EmulatorError, UrControllerEmulator
from bt_cable.robots.hardware.emulator.robot import Event

Array = npt.NDArray[np.float64]

_ALLOWED = frozenset({
    "joint_positions", "joint_velocities", "controller_time", "events", "wait_for",
    "drop_link", "restore_link", "drop_inputs", "freeze_data", "protective_stop", "emergency_stop",
    "hang_script", "set_external_wrench", "set_joint_positions", "motion_state",
    "program_running_now", "dashboard_commands", "programs_received", "unlock",
})


def _serve(conn: mpc.Connection, host: str, q_init: list[float] | None,
           ports: dict[str, int] | None) -> None:
    try:
        emu = UrControllerEmulator(host, q_init=q_init, ports=ports).start()
    except Exception as exc:  # reported to the parent, which raises EmulatorError
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ok", emu.ports))
    extra = {
        "motion_state": lambda: emu.motion.value,
        "program_running_now": lambda: emu.program_running,
        "dashboard_commands": lambda: list(emu.dashboard.received),
        "programs_received": lambda: [p for s in emu.scripts for p in s.programs],
        "unlock": emu.model.unlock_protective_stop,
    }
    try:
        while True:
            try:
                request = conn.recv()
            except EOFError:
                break
            if request is None:
                break
            name, args, kwargs = request
            try:
                if name not in _ALLOWED:
                    raise AttributeError(f"not an emulator operation: {name}")
                fn = extra.get(name) or getattr(emu, name)
                conn.send(("ok", fn(*args, **kwargs)))
            except Exception as exc:  # returned to the caller as EmulatorError
                conn.send(("error", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
    finally:
        emu.close()


class EmulatorProcess:
    """A UR controller emulator in a child process (spawned), with a remote handle.

    Args:
        host: Loopback address (127.0.0.x).
        q_init: Initial joint positions [rad].
        ports: Port overrides (see `UrControllerEmulator`).
        start_timeout: How long to wait for the child to listen [s].
    """

    def __init__(self, host: str = "127.0.0.1", *, q_init: Sequence[float] | Array | None = None,
                 ports: dict[str, int] | None = None, start_timeout: float = 60.0) -> None:
        self.host = host
        ctx = mp.get_context("spawn")
        self._conn, child = ctx.Pipe()
        q = None if q_init is None else [float(v) for v in q_init]
        self._proc = ctx.Process(target=_serve, args=(child, host, q, ports), daemon=True,
                                 name=f"ur-emulator-{host}")
        self._proc.start()
        child.close()
        self._lock = threading.Lock()
        if not self._conn.poll(start_timeout):
            self.close()
            raise EmulatorError(f"emulator on {host} did not start within {start_timeout} s")
        try:
            status, value = self._conn.recv()
        except EOFError:
            status, value = "error", "the child process exited"
        if status != "ok":
            self.close()
            raise EmulatorError(f"emulator on {host} failed to start: {value}")
        self.ports: dict[str, int] = value

    def call(self, name: str, *args: Any, **kwargs: Any) -> Any:
        """Call an emulator operation in the child and return its result."""
        with self._lock:
            if not self._proc.is_alive():
                raise EmulatorError(f"emulator on {self.host} is not running")
            self._conn.send((name, args, kwargs))
            status, value = self._conn.recv()
        if status != "ok":
            raise EmulatorError(f"emulator on {self.host}: {name}: {value}")
        return value

    # Typed shortcuts.
    def joint_positions(self) -> Array:
        return np.asarray(self.call("joint_positions"), dtype=float)

    def joint_velocities(self) -> Array:
        return np.asarray(self.call("joint_velocities"), dtype=float)

    def events(self, kind: str | None = None) -> list[Event]:
        return list(self.call("events", kind))

    def wait_for(self, predicate: str, timeout: float = 10.0) -> bool:
        return bool(self.call("wait_for", predicate, timeout))

    def close(self) -> None:
        """Stop the child (safe to call twice)."""
        if self._proc.is_alive():
            try:
                with self._lock:
                    self._conn.send(None)
            except (OSError, ValueError):
                pass
            self._proc.join(timeout=5.0)
            if self._proc.is_alive():
                self._proc.terminate()
                self._proc.join(timeout=5.0)
        self._conn.close()

    def __enter__(self) -> EmulatorProcess:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
