"""Stand-ins for ur_rtde interfaces that an `RtdeClient` builds in its child process.

Standard library only: the child imports this module by name (the parent's sys.path
holds this folder), and nothing heavy should slow its start.
"""
# ruff: noqa: N802 - the fakes mirror ur_rtde's method names

from __future__ import annotations

import ctypes
import os
import threading


def segfault() -> None:
    """Crash this process the way ur_rtde 1.6.5 does: a read through a null pointer."""
    ctypes.string_at(0)


class Echo:
    """Answers, raises like ur_rtde, crashes or blocks on request."""

    def __init__(self, host: str) -> None:
        if host == "unreachable":
            raise RuntimeError("Error: Could not connect to: unreachable at 30004")
        self.host = host

    def isConnected(self) -> bool:
        return True

    def where(self) -> tuple[str, int]:
        return self.host, os.getpid()

    def add(self, a: float, b: float) -> float:
        return a + b

    def refuse(self) -> None:
        raise RuntimeError("RTDEControlInterface: RTDE control script is not running!")

    def crash(self) -> None:
        segfault()

    def block(self) -> None:
        threading.Event().wait()

    def disconnect(self) -> None:
        pass


class CrashingControl:
    """RTDEControlInterface whose servoJ number `crash_at` crashes the process (in ur_rtde
    1.6.5 a servoJ on a dropped link frees the socket under the interface's own receive
    thread); every fresh interface counts from 1 again."""

    def __init__(self, crash_at: int) -> None:
        self.crash_at = crash_at
        self.servos = 0
        self.watchdog_hz: float | None = None

    def isConnected(self) -> bool:
        return True

    def setWatchdog(self, min_frequency: float) -> bool:
        self.watchdog_hz = min_frequency
        return True

    def kickWatchdog(self) -> bool:
        return True

    def servoJ(self, q: list[float], speed: float, acceleration: float, t: float,
               lookahead: float, gain: float) -> bool:
        self.servos += 1
        if self.servos == self.crash_at:
            segfault()
        return True

    def counts(self) -> tuple[int, float | None, int]:
        return self.servos, self.watchdog_hz, os.getpid()

    def servoStop(self, a: float = 10.0) -> bool:
        return True

    def stopJ(self, a: float = 2.0, asynchronous: bool = False) -> None:
        pass

    def stopScript(self) -> None:
        pass

    def reuploadScript(self) -> bool:
        return True

    def disconnect(self) -> None:
        pass
