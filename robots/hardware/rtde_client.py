"""Each ur_rtde interface in a child process of its own, so that a crash in ur_rtde is a lost link.

Why: ur_rtde 1.6.5 races with itself when the link drops. `RTDEControlInterface` runs
a receive thread of its own that loops `while connected: if rtde->isDataAvailable()
...`. When a command (a servoJ) finds the socket broken, `sendCommand` handles it in
the caller's thread: `RTDE::disconnect()` frees the socket (`socket_.reset()`), and only
then marks the connection closed, then `reconnect()`s. A receive thread that checked
"connected" before the free and reads the socket after it dereferences a null pointer
(`RTDE::isDataAvailable()`, SIGSEGV), in the middle of the library, with no lock that a
caller could take (measured in docs/hardware.md, "Lost links and ur_rtde crashes"). A
segmentation fault ends the whole process: in-process, that is `bt-run` without
`safe_stop` and without its run folder.

So every interface is built and called in a child process (multiprocessing, spawned):
`RtdeClient` sends each call over a pipe and returns the child's answer. A child that
dies (a crash in ur_rtde, a kill) makes every later call raise `RtdeClientEndedError`, a
`RuntimeError` like ur_rtde's own link errors, so that `UrRtdeArm` latches a lost link,
the other arm and the run carry on, and `RecoverArm` can bring the arm back.
`reconnect()` never calls ur_rtde's `reconnect()` on a live object (whose threads may be
in the middle of their own reconnect): it ends the child and builds a fresh interface in
a fresh one, which connects (and, for the control interface, uploads its script).

The child answers one call at a time; a call that gets no answer within
`call_timeout` (ur_rtde's own waits are at most a few seconds) ends the child. The
parent waits for answers without the GIL, so a blocked call does not stall the other
threads. Nothing of ur_rtde is imported in the parent.
"""

from __future__ import annotations

import contextlib
import importlib
import logging
import multiprocessing as mp
import multiprocessing.connection as mpc
import signal
import threading
from collections.abc import Callable, Sequence
from typing import Any

log = logging.getLogger(__name__)

Call = tuple[str, tuple[Any, ...]]
"""One method call: its name and its positional arguments."""

#: How long a child may take to start and build its interface [s]: a Python start on a
#: loaded machine, then ur_rtde's constructor (which waits up to 5 s for the script).
START_TIMEOUT = 60.0

#: How long a call may go unanswered before its child is ended [s] (ur_rtde blocks at
#: most 4 s in a servoJ, 5 s waiting for a script to start).
CALL_TIMEOUT = 30.0

#: How long `disconnect()` waits for ur_rtde's disconnect (it sleeps 0.5 s) [s].
_DISCONNECT_TIMEOUT = 10.0

#: How long an ended child gets to disconnect and exit before it is terminated [s].
_END_TIMEOUT = 2.0


#: Signals the child leaves to its parent (see `_serve`).
_PARENTS_SIGNALS = (signal.SIGINT, signal.SIGHUP)


class RtdeClientEndedError(RuntimeError):
    """The process that served a ur_rtde interface ended (a crash, a kill, no answer)."""


def _resolve(target: str) -> Callable[..., Any]:
    module, _, attr = target.partition(":")
    obj: Any = importlib.import_module(module)
    for part in attr.split("."):
        obj = getattr(obj, part)
    return obj


def control_interface(host: str, frequency: float, upload_script: bool) -> Any:
    """ur_rtde's `RTDEControlInterface` (in the child: uploads its script when asked)."""
    # here: the child's import; the parent never loads ur_rtde
    import rtde_control

    cls = rtde_control.RTDEControlInterface
    return cls(host, frequency, cls.FLAG_UPLOAD_SCRIPT if upload_script else 0)


def _error(exc: BaseException) -> str:
    if type(exc) is RuntimeError:
        return str(exc)  # what ur_rtde raises: its message is the reason
    return f"{type(exc).__name__}: {exc}"


def _serve(conn: mpc.Connection, target: str, args: tuple[Any, ...]) -> None:
    """The child: build the interface, then answer batches of calls until told to stop."""
    # Ctrl-C and a hang-up reach the terminal's whole process group: they are the
    # parent's to handle (its safe_stop still commands the arm through this child).
    for signum in _PARENTS_SIGNALS:
        signal.signal(signum, signal.SIG_IGN)
    try:
        obj = _resolve(target)(*args)
    except Exception as exc:  # the constructor's error (ur_rtde: RuntimeError) goes back
        conn.send(("error", _error(exc)))
        return
    conn.send(("ok", None))
    while True:
        try:
            request = conn.recv()
        except EOFError:  # the parent is gone
            return
        if request is None:
            return
        try:
            results = [getattr(obj, name)(*a) for name, a in request]
        except Exception as exc:  # returned to the caller, raised there
            conn.send(("error", _error(exc)))
        else:
            conn.send(("ok", results))


def _exit_reason(proc: mp.process.BaseProcess) -> str:
    code = proc.exitcode
    if code is None:
        return "still running"
    if code < 0:
        try:
            return f"killed by {signal.Signals(-code).name}"
        except ValueError:
            return f"killed by signal {-code}"
    return f"exit status {code}"


class RtdeClient:
    """One ur_rtde interface served by a child process; its methods are called by name.

    `client.servoJ(q, ...)`, `client.getActualQ()`, ... run the interface's method in
    the child and return its result (or raise `RuntimeError` with ur_rtde's message).
    `call_many` runs several calls in one exchange (one servo cycle's reads).

    Args:
        target: "module:callable" that builds the interface in the child (e.g.
            "rtde_receive:RTDEReceiveInterface").
        args: Its positional arguments (picklable).
        what: What it is, for messages ("chopstick receive interface (192.168.1.101)").
        start_timeout: See `START_TIMEOUT`.
        call_timeout: See `CALL_TIMEOUT`.

    Raises:
        RuntimeError: The interface could not be built (ur_rtde's message, e.g. the
            controller cannot be reached), or the child did not start.
    """

    def __init__(self, target: str, args: Sequence[Any], *, what: str,
                 start_timeout: float = START_TIMEOUT,
                 call_timeout: float = CALL_TIMEOUT) -> None:
        self._target = target
        self._args = tuple(args)
        self.what = what
        self._start_timeout = start_timeout
        self._call_timeout = call_timeout
        self._lock = threading.Lock()  # one exchange at a time on the pipe
        self._conn: mpc.Connection | None = None
        self._proc: mp.process.BaseProcess | None = None
        self.ended: str | None = None  # why the child ended, once it has ended by itself
        self.starts = 0  # children started (1 + reconnects)
        with self._lock:
            self._start()

    # -- the child --------------------------------------------------------------------
    def _start(self) -> None:
        ctx = mp.get_context("spawn")  # never fork a process that runs threads
        conn, child_end = ctx.Pipe()
        proc = ctx.Process(target=_serve, args=(child_end, self._target, self._args),
                           daemon=True, name=f"rtde-client {self.what}")
        proc.start()
        child_end.close()
        self.starts += 1
        try:
            if not conn.poll(self._start_timeout):
                raise RtdeClientEndedError(f"{self.what}: the ur_rtde client process did not "
                                     f"start within {self._start_timeout:g} s")
            try:
                status, value = conn.recv()
            except EOFError:
                proc.join(1.0)
                raise RtdeClientEndedError(f"{self.what}: the ur_rtde client process ended while "
                                     f"connecting ({_exit_reason(proc)})") from None
            if status != "ok":
                raise RuntimeError(value)
        except BaseException:
            self._stop(conn, proc)
            raise
        self._conn, self._proc = conn, proc
        self.ended = None

    @staticmethod
    def _stop(conn: mpc.Connection, proc: mp.process.BaseProcess) -> None:
        """Ask the child to exit, then make it (its interface disconnects as it exits)."""
        with contextlib.suppress(OSError, ValueError):  # already gone
            conn.send(None)
        proc.join(_END_TIMEOUT)
        if proc.is_alive():
            proc.terminate()
            proc.join(_END_TIMEOUT)
        if proc.is_alive():
            proc.kill()
            proc.join(_END_TIMEOUT)
        conn.close()

    def _end(self) -> None:
        if self._conn is not None and self._proc is not None:
            self._stop(self._conn, self._proc)
        self._conn = self._proc = None

    def _lost(self, why: str) -> RtdeClientEndedError:
        """The child ended or stopped answering: end it for good, say why."""
        proc = self._proc
        if proc is not None:
            proc.join(1.0)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)
            why = f"{why} ({_exit_reason(proc)})"
        if self._conn is not None:
            self._conn.close()
        self._conn = self._proc = None
        self.ended = why
        log.error("%s: the ur_rtde client process %s", self.what, why)
        return RtdeClientEndedError(f"{self.what}: the ur_rtde client process {why}")

    # -- calls ------------------------------------------------------------------------
    def call_many(self, calls: Sequence[Call]) -> list[Any]:
        """Run `calls` in the child, in order, and return their results.

        Raises:
            RtdeClientEndedError: The child has ended, ends during the calls or does not
                answer within `call_timeout`.
            RuntimeError: A call raised in the child (the calls after it did not run).
        """
        with self._lock:
            conn = self._conn
            if conn is None:
                raise RtdeClientEndedError(f"{self.what}: the ur_rtde client process "
                                     f"{self.ended or 'is closed'}")
            try:
                conn.send(list(calls))
                if not conn.poll(self._call_timeout):
                    raise self._lost(f"did not answer within {self._call_timeout:g} s and "
                                     f"was ended")
                status, value = conn.recv()
            except (EOFError, OSError):
                raise self._lost("ended") from None
        if status != "ok":
            raise RuntimeError(value)
        return value

    def call(self, name: str, *args: Any) -> Any:
        """Run one method of the interface in the child."""
        return self.call_many([(name, args)])[0]

    def __getattr__(self, name: str) -> Callable[..., Any]:
        if name.startswith("_"):
            raise AttributeError(name)
        return lambda *args: self.call(name, *args)

    @property
    def alive(self) -> bool:
        """Whether a child serves the interface."""
        return self._conn is not None

    # -- connection -------------------------------------------------------------------
    def isConnected(self) -> bool:  # noqa: N802 - ur_rtde's name
        """ur_rtde's isConnected; False once the child has ended."""
        try:
            return bool(self.call("isConnected"))
        except RtdeClientEndedError:
            return False

    def reconnect(self) -> bool:
        """A fresh interface in a fresh child (never ur_rtde's reconnect() on a live one).

        Raises:
            RuntimeError: The new interface could not connect (the old one is gone).
        """
        with self._lock:
            self._end()
            self._start()
        return True

    def disconnect(self) -> None:
        """Disconnect the interface and end its child (nothing left to do if it has ended)."""
        with self._lock:
            if self._conn is None:
                return
            try:
                self._conn.send([("disconnect", ())])
                if self._conn.poll(_DISCONNECT_TIMEOUT):
                    status, value = self._conn.recv()
                    if status != "ok":
                        log.debug("%s: disconnect: %s", self.what, value)
            except (EOFError, OSError) as exc:
                log.debug("%s: disconnect: %s", self.what, exc)
            self._end()
