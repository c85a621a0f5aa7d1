"""Fakes of ur_rtde's interfaces and clocks for the UrRtdeArm unit tests (H1)."""
# ruff: noqa: N802 - the fakes mirror ur_rtde's method names

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from bt_cable.robots.hardware.safety import SafetyLimits
from bt_cable.robots.hardware.ur_arm import UrArmConfig
from bt_cable.robots.interface import Clock
from bt_cable.robots.pose import Pose

Q_HOME = np.array([0.3, -1.9, 1.9, -1.6, -1.57, 0.2])
"""A configuration well inside the workspace below."""

LIMITS = SafetyLimits(workspace_min=(-0.9, -0.9, -0.1), workspace_max=(0.9, 0.9, 1.0))
"""A generous box around the base at the world origin."""


class MonotonicClock(Clock):
    """The hardware clock."""

    def now(self) -> float:
        return time.monotonic()


class ManualClock(Clock):
    """A clock the test advances."""

    def __init__(self, t: float = 0.0) -> None:
        self.t = t

    def now(self) -> float:
        return self.t


def arm_config(**overrides: object) -> UrArmConfig:
    """A config for the fakes / the emulator on 127.0.0.1 (overrides by keyword)."""
    values: dict[str, object] = {
        "name": "test_arm", "host": "127.0.0.1", "base_pose_world": Pose.identity(),
        "tcp_offset": Pose.from_translation([0.0, 0.0, 0.15]),
        "stale_timeout": 0.5, "watchdog_min_hz": 2.0, "command_timeout": 2.0,
    }
    values.update(overrides)
    return UrArmConfig(**values)  # type: ignore[arg-type]


@dataclass
class FakeReceive:
    """RTDEReceiveInterface: joints follow the fake control's last servoJ setpoint."""

    q: np.ndarray = field(default_factory=lambda: Q_HOME.copy())
    timestamp: float = 0.0
    advance: bool = True
    connected: bool = True
    protective: bool = False
    emergency: bool = False
    program_running: bool = True
    force_base: np.ndarray = field(default_factory=lambda: np.zeros(6))
    control: FakeControl | None = None
    reachable: bool = True  # whether reconnect() finds the controller
    reconnects: int = 0

    def isConnected(self) -> bool:
        return self.connected

    def reconnect(self) -> bool:
        if self.connected:  # ur_rtde 1.6.5 crashes the process here
            raise AssertionError("reconnect() over a live receive interface")
        if not self.reachable:
            raise RuntimeError("Error: Could not connect to: 127.0.0.1 at 30004")
        self.connected = True
        self.reconnects += 1
        return True

    def getTimestamp(self) -> float:
        if self.advance:
            self.timestamp += 0.002
        return self.timestamp

    def getActualQ(self) -> list[float]:
        if self.control is not None and self.control.servo_q:
            self.q = np.array(self.control.servo_q[-1])
        return [float(v) for v in self.q]

    def getActualTCPForce(self) -> list[float]:
        return [float(v) for v in self.force_base]

    def isProtectiveStopped(self) -> bool:
        return self.protective

    def isEmergencyStopped(self) -> bool:
        return self.emergency

    def getRobotStatus(self) -> int:
        return 3 if self.program_running else 1

    def getSafetyMode(self) -> int:
        return 3 if self.protective else 7 if self.emergency else 1

    def disconnect(self) -> None:
        self.connected = False


@dataclass
class FakeControl:
    """RTDEControlInterface that records what reaches it."""

    servo_q: list[list[float]] = field(default_factory=list)
    calls: list[str] = field(default_factory=list)
    accept: bool = True
    servo_delay: float = 0.0
    watchdog_hz: float | None = None
    kicks: int = 0
    receive: FakeReceive | None = None  # whose script runs again after reuploadScript
    connected: bool = True
    #: input_int_register_0, the control script's command register, as ur_rtde 1.6.5
    #: writes it: servoJ 11, kickWatchdog 0 ("no command").
    command_register: int = 0

    def isConnected(self) -> bool:
        return self.connected

    def reconnect(self) -> bool:
        """As ur_rtde's: connect again and upload the script when it does not run."""
        if self.receive is not None and not self.receive.reachable:
            raise RuntimeError("Timeout connecting to UR dashboard server.")
        self.calls.append("reconnect")
        self.connected = True
        if self.receive is not None:
            self.receive.program_running = True
        return True

    def setWatchdog(self, min_frequency: float) -> bool:
        self.watchdog_hz = min_frequency
        return True

    def kickWatchdog(self) -> bool:
        self.kicks += 1
        self.command_register = 0
        return True

    def servoJ(self, q: list[float], speed: float, acceleration: float, t: float,
               lookahead: float, gain: float) -> bool:
        if self.servo_delay:
            time.sleep(self.servo_delay)
        if self.accept:
            self.servo_q.append(list(q))
            self.command_register = 11
        return self.accept

    def servoStop(self, a: float = 10.0) -> bool:
        self.calls.append("servoStop")
        return True

    def stopJ(self, a: float = 2.0, asynchronous: bool = False) -> None:
        self.calls.append("stopJ")

    def stopScript(self) -> None:
        self.calls.append("stopScript")

    def reuploadScript(self) -> bool:
        self.calls.append("reuploadScript")
        if self.receive is not None:
            self.receive.program_running = True
        return True

    def disconnect(self) -> None:
        self.calls.append("disconnect")


@dataclass
class FakeDashboard:
    """DashboardClient: unlocking a protective stop stops the program, as on a UR."""

    receive: FakeReceive
    answers: list[str] = field(default_factory=list)
    refusals: int = 0  # refuse this many unlocks as too early, whatever the time
    refused: int = 0

    def unlockProtectiveStop(self) -> None:
        early = self.receive.protective and self.refused < self.refusals
        self.refused += early
        if early or not self.receive.protective:  # ur_rtde raises with the answer
            raise RuntimeError("Unlock protective stop failure: Cannot unlock protective "
                               "stop until 5s after occurrence")
        self.receive.protective = False
        self.receive.program_running = False
        self.answers.append("Protective stop releasing")

    def disconnect(self) -> None:
        self.answers.append("disconnect")


def fake_pair() -> tuple[FakeControl, FakeReceive]:
    """A control / receive pair wired so that the joints follow the setpoints."""
    control = FakeControl()
    receive = FakeReceive(control=control)
    control.receive = receive
    return control, receive
