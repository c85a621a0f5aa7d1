"""A UR5e over ur_rtde: the `Arm` interface streamed as servoJ setpoints from a real-time thread.

Why servoJ (joint position setpoints at 500 Hz) rather than speedL / speedJ:

* The same differential IK (`DiffIK` over the Pinocchio UR5e model) that drives the sim
  arm turns the Cartesian reference into joint setpoints here, so sim and hardware share
  their kinematics, joint limits and IK behaviour.
* Every setpoint is a position, so the safety envelope checks exactly what the robot is
  told to reach: the TCP of each setpoint inside the workspace box, joint limits, and
  the joint and TCP speeds between consecutive setpoints.
* On a lost link a streamed servoJ holds its last target, while a speedL keeps moving
  until the RTDE watchdog fires (DESIGN.md). The watchdog is set anyway; each cycle's
  servoJ feeds it (see `_cycle`).

Threads: the tree calls `move_tool`, `servo_twist`, `stop`, `motion_state`, ... which only
swap the command under a lock and read the latest snapshot; a servo thread reads the
controller state, detects faults (protective / emergency stop, stale data, lost link,
program stopped, rejected or slow commands, force limit), computes the next setpoint and
sends it. A controller that stops answering blocks the servo thread inside ur_rtde
until ur_rtde's own timeout (4 s for servoJ); the call in flight is watched, and once it
has taken longer than `command_timeout` the tree sees the fault (`fault()`,
`motion_state()`) while the call is still blocked. The servo thread waits for the
answer without the GIL: with two arms on two emulators, the other arm kept streaming
while one arm's servoJ blocked for 4 s (tests/robots/hardware/test_hw_ur_emulator.py).

Processes: the real receive and control interfaces each run in a child process of their
own (`rtde_client.RtdeClient`). ur_rtde 1.6.5 crashes its process now and then when the
link drops (a failing servoJ frees the socket under the control interface's own receive
thread, docs/hardware.md "Lost links and ur_rtde crashes"); in a child, that crash is a
lost link of this arm, which `recover()` repairs with fresh interfaces in fresh
processes, and the other arm and the run go on. A servo cycle is two exchanges with the
children: its reads in one, its servoJ in the other.

ur_rtde does not say its interfaces are thread-safe, so calls into the control interface
are serialized by a lock (`recover()` uploads the script again while the servo thread
may still be sending its stop commands), and `close()` never disconnects while the servo
thread is inside a ur_rtde call.
"""

from __future__ import annotations

import itertools
import logging
import math
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from bt_cable.errors import BackendError, ConfigurationError, RecoveryError
from bt_cable.robots.arm_motion import ArmMode, ArmMotion, joint_move_duration, within
from bt_cable.robots.hardware.rtde_client import Call, RtdeClient
from bt_cable.robots.hardware.safety import SafetyEnvelope, SafetyViolation
from bt_cable.robots.ik.diff_ik import DiffIK, IKInfeasibleError
from bt_cable.robots.interface import Arm, Clock, Fault, FaultKind, MotionState
from bt_cable.robots.pose import Pose
from bt_cable.robots.trajectory import JointPath, ToolPath
from bt_cable.robots.ur5e import dh
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

Array = npt.NDArray[np.float64]

log = logging.getLogger(__name__)

#: RTDE outputs the arm reads (the receive interface's recipe).
RECEIVE_VARIABLES = ["timestamp", "actual_q", "actual_qd", "target_q", "actual_TCP_force",
                     "robot_mode", "safety_mode", "safety_status_bits", "runtime_state",
                     "robot_status_bits"]

#: What a servo cycle reads from the receive interface, in this order (one exchange with
#: its client process).
_STATE_CALLS: tuple[Call, ...] = (
    ("isConnected", ()), ("getTimestamp", ()), ("getActualQ", ()),
    ("isProtectiveStopped", ()), ("isEmergencyStopped", ()), ("getRobotStatus", ()),
    ("getSafetyMode", ()), ("getActualTCPForce", ()))

#: Bit of robot_status_bits that says the program (the control script) runs.
_PROGRAM_RUNNING_BIT = 1 << 1



#: Faults after which the controller cannot be commanded until `recover()` reconnects.
_UNREACHABLE_FAULTS = frozenset({FaultKind.LOST_LINK, FaultKind.STALE_DATA,
                                 FaultKind.COMMAND_TIMEOUT})

#: How long after a failed reconnect attempt `recover()` starts the next one [s].
_RECONNECT_RETRY_S = 0.5

#: How long past `protective_unlock_delay` a refused unlock is asked again before
#: `recover()` gives up [s]: the controller counts its own 5 s from the stop's occurrence,
#: which the RTDE timestamp the arm keeps may trail by a few data packages.
_UNLOCK_RETRY_S = 1.0

#: Streamed setpoints keep their TCP speed below this fraction of the envelope's limit.
SPEED_MARGIN = 0.95


#: How many times `recover()` asks a re-uploaded script to set its watchdog.
_WATCHDOG_ATTEMPTS = 3

_REFUSAL_GRACE = 0.1
"""How long a refused servoJ waits for the controller state to explain the refusal [s]."""

_CLOSE_JOIN_TIMEOUT = 10.0
"""How long `close()` waits for the servo thread [s]: longer than ur_rtde blocks in a call
(4 s for servoJ) plus the two stop commands after a fault."""


class ArmConnectionError(BackendError):
    """The arm's controller could not be reached, or refused the control script.

    Attributes:
        arm: Name of the arm.
        host: Controller address.
        step: What was being done ("connect receive", "connect control", "watchdog", ...).
    """

    def __init__(self, message: str, *, arm: str, host: str, step: str) -> None:
        super().__init__(f"{arm} ({host}): {step}: {message}")
        self.arm = arm
        self.host = host
        self.step = step


@dataclass(frozen=True)
class UrArmConfig:
    """How to reach and drive one UR5e.

    Attributes:
        name: Arm name ("chopstick", "gripper").
        host: Controller IP address (127.0.0.x for the emulator).
        base_pose_world: T_world_base: the arm's base (the controller's base frame) in
            the world frame, from calibration.
        tcp_offset: T_flange_tcp: the tool centre point in the flange frame.
        frequency_hz: Servo stream and RTDE data rate [Hz] (500 on e-Series).
        stale_timeout: The controller's data counts as stale when its timestamp has not
            advanced for this long [s].
        watchdog_min_hz: The controller's RTDE watchdog stops the control script when
            no input arrives for 1 / this [Hz].
        servo_lookahead: servoJ lookahead time [s], in [0.03, 0.2].
        servo_gain: servoJ proportional gain, in [100, 2000].
        stop_deceleration: Joint deceleration of stops [rad/s^2].
        reach_tolerance: A pose target counts as reached within (distance [m], angle [rad]).
        ik_gain: Fraction of the setpoint-to-reference error the IK corrects per cycle,
            in (0, 1].
        ik_solver: QP solver of the differential IK.
        upload_script: Let ur_rtde upload its control script (True for the robot and the
            emulator; False when the script is started some other way).
        connect_timeout: How long to wait for the first fresh data package [s].
        command_timeout: A controller call taking longer than this is a fault [s].
        protective_unlock_delay: `recover()` unlocks a protective stop this long after
            the arm saw it, on the controller's clock [s] (UR controllers refuse before
            5 s).
        reconnect_timeout: After a lost link, `recover()` tries to reconnect for this
            long before it gives up [s]; a re-uploaded control script has as long to
            start.
    """

    name: str
    host: str
    base_pose_world: Pose
    tcp_offset: Pose
    frequency_hz: float = 500.0
    stale_timeout: float = 0.1
    watchdog_min_hz: float = 20.0
    servo_lookahead: float = 0.1
    servo_gain: float = 300.0
    stop_deceleration: float = 2.0
    reach_tolerance: tuple[float, float] = (1.0e-3, math.radians(0.5))
    ik_gain: float = 0.05
    ik_solver: str = "daqp"
    upload_script: bool = True
    connect_timeout: float = 10.0
    command_timeout: float = 0.5
    protective_unlock_delay: float = 5.0
    reconnect_timeout: float = 10.0

    def __post_init__(self) -> None:
        if not self.name:
            raise ConfigurationError("UrArmConfig: name must not be empty")
        if not isinstance(self.host, str) or not self.host:
            raise ConfigurationError(f"UrArmConfig {self.name}: host must be an address, "
                                     f"got {self.host!r}")
        for what in ("base_pose_world", "tcp_offset"):
            if not isinstance(getattr(self, what), Pose):
                raise ConfigurationError(f"UrArmConfig {self.name}: {what} must be a Pose, got "
                                         f"{type(getattr(self, what)).__name__}")
        positive = ("frequency_hz", "stale_timeout", "watchdog_min_hz", "stop_deceleration",
                    "connect_timeout", "command_timeout", "protective_unlock_delay",
                    "reconnect_timeout")
        for what in positive:
            value = getattr(self, what)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0.0):
                raise ConfigurationError(f"UrArmConfig {self.name}: {what} must be > 0, got "
                                         f"{value!r}")
        if not 0.03 <= self.servo_lookahead <= 0.2:
            raise ConfigurationError(f"UrArmConfig {self.name}: servo_lookahead must be in "
                                     f"[0.03, 0.2] [s], got {self.servo_lookahead}")
        if not 100.0 <= self.servo_gain <= 2000.0:
            raise ConfigurationError(f"UrArmConfig {self.name}: servo_gain must be in "
                                     f"[100, 2000], got {self.servo_gain}")
        if not 0.0 < self.ik_gain <= 1.0:
            raise ConfigurationError(f"UrArmConfig {self.name}: ik_gain must be in (0, 1], "
                                     f"got {self.ik_gain}")
        if self.watchdog_min_hz >= self.frequency_hz:
            raise ConfigurationError(
                f"UrArmConfig {self.name}: watchdog_min_hz {self.watchdog_min_hz} must be "
                f"below frequency_hz {self.frequency_hz}")
        if self.stale_timeout < 2.0 / self.frequency_hz:
            raise ConfigurationError(
                f"UrArmConfig {self.name}: stale_timeout {self.stale_timeout} s is shorter "
                f"than two data periods at {self.frequency_hz} Hz")
        tol = self.reach_tolerance
        if len(tol) != 2 or not all(isinstance(v, int | float) and v > 0.0 for v in tol):
            raise ConfigurationError(f"UrArmConfig {self.name}: reach_tolerance must be "
                                     f"(distance [m], angle [rad]) > 0, got {tol!r}")


ControlFactory = Callable[[UrArmConfig], Any]
"""Makes the control interface (default: `rtde_control.RTDEControlInterface`)."""

ReceiveFactory = Callable[[UrArmConfig], Any]
"""Makes the receive interface (default: `rtde_receive.RTDEReceiveInterface`)."""


def default_receive_factory(config: UrArmConfig) -> Any:
    """The real `RTDEReceiveInterface` with the arm's recipe, in a child process."""
    return RtdeClient("rtde_receive:RTDEReceiveInterface",
                      (config.host, config.frequency_hz, RECEIVE_VARIABLES),
                      what=f"{config.name} receive interface ({config.host})")


def default_control_factory(config: UrArmConfig) -> Any:
    """The real `RTDEControlInterface` (uploads ur_rtde's control script), in a child
    process."""
    return RtdeClient("bt_cable.robots.hardware.rtde_client:control_interface",
                      (config.host, config.frequency_hz, config.upload_script),
                      what=f"{config.name} control interface ({config.host})")


DashboardFactory = Callable[[UrArmConfig], Any]
"""Makes a connected dashboard client (default: `dashboard_client.DashboardClient`)."""


def default_dashboard_factory(config: UrArmConfig) -> Any:
    """The real `DashboardClient` (port 29999), connected."""
    # here: optional extra [hardware]: only a real controller needs ur_rtde
    import dashboard_client

    client = dashboard_client.DashboardClient(config.host)
    client.connect()
    return client


@dataclass
class _ReconnectJob:
    """One reconnect attempt of `recover()`, in its own thread."""

    thread: threading.Thread | None = None
    error: Exception | None = None


@dataclass(frozen=True)
class _Snapshot:
    """What the servo thread last measured."""

    time: float
    q: Array
    tool_pose: Pose
    wrench_tool: Array
    controller_time: float


class UrRtdeArm(Arm):
    """One UR5e driven over ur_rtde: servoJ setpoints from differential IK at 500 Hz.

    Connects on construction (receive interface first, then the control interface,
    which uploads ur_rtde's control script), sets the controller's RTDE watchdog, and
    starts the servo thread. Every setpoint is checked by the envelope before it is
    sent; a violation, a protective or emergency stop, stale data, a lost link, a
    stopped program, a rejected or slow command, or a wrench above the envelope's limit
    stops the arm and latches a `Fault` with the reason and the data (`fault()`,
    `motion_state()` FAULT). Commands given while faulted are ignored.

    Args:
        config: Connection and control settings.
        envelope: The arm's safety limits; its checks run over this arm's kinematics
            (base calibration and TCP offset of `config`).
        clock: The backend's clock (monotonic on hardware): times paths and faults.
        control_factory: Makes the control interface from the config (tests inject a
            fake); default the real `RTDEControlInterface`.
        receive_factory: Likewise for the receive interface.
        dashboard_factory: Makes the dashboard client `recover()` unlocks protective
            stops with (connected on first use); default the real `DashboardClient`.
        autostart: Start the servo thread (False: the caller runs `servo_cycle()`, for
            deterministic tests and offline checks).

    Raises:
        ArmConnectionError: If the controller cannot be reached or sends no fresh data.
    """

    def __init__(self, config: UrArmConfig, envelope: SafetyEnvelope, clock: Clock, *,
                 control_factory: ControlFactory | None = None,
                 receive_factory: ReceiveFactory | None = None,
                 dashboard_factory: DashboardFactory | None = None,
                 autostart: bool = True) -> None:
        if not isinstance(config, UrArmConfig):
            raise ConfigurationError(f"UrRtdeArm: config must be UrArmConfig, got "
                                     f"{type(config).__name__}")
        self.name = config.name
        self.config = config
        self.clock = clock
        self._dt = 1.0 / config.frequency_hz
        pin_model = build_pinocchio_model(pose_world_base=config.base_pose_world,
                                          pose_tool0_tcp=config.tcp_offset)
        limits = envelope.limits
        vmax = np.minimum(dh.V_MAX, limits.max_joint_speed)
        self._ik = DiffIK(pin_model, frame="tcp", solver=config.ik_solver, dt=self._dt,
                          gain=config.ik_gain, velocity_limit=vmax)
        self._ik_offline = DiffIK(pin_model, frame="tcp", solver=config.ik_solver, dt=0.01,
                                  gain=1.0)
        self._fk_lock = threading.Lock()
        # One caller at a time in the control interface (ur_rtde does not say it is
        # thread-safe): the servo thread streams through it, recover() uploads through it.
        self._control_lock = threading.Lock()
        self.envelope = SafetyEnvelope(limits, _LockedFk(self._ik_offline, self._fk_lock),
                                       arm=config.name)
        self._servo_envelope = SafetyEnvelope(limits, self._ik, arm=config.name)
        self._R_base_world = np.asarray(config.base_pose_world.rotation).T
        self._lock = threading.Lock()
        # Mode, path, twist, reached and the latched fault: the state both arms share.
        self._motion = ArmMotion()
        self._target: Pose | None = None
        self._faulted_handled = False
        self._stop_requested = False
        self._running = False
        self._thread: threading.Thread | None = None
        self._closed = False
        self.violations: list[SafetyViolation] = []
        self._in_flight: tuple[str, float] | None = None  # controller call, monotonic start
        self._fault_controller_time = 0.0  # controller timestamp when the fault latched
        self._watchdog_pending = False  # a re-uploaded script still needs its watchdog
        self._watchdog_refusals = 0
        self._script_uploaded_at: float | None = None  # monotonic time of recover()'s upload
        self._reconnect_job: _ReconnectJob | None = None  # a reconnect thread and its result
        self._reconnect_since: float | None = None  # monotonic start of the reconnect attempts
        self._reconnect_next = 0.0  # monotonic time of the next attempt
        self._dashboard_factory = dashboard_factory or default_dashboard_factory
        self._dashboard: Any = None
        self.commands_sent = 0
        self.max_cycle_time = 0.0

        receive_factory = receive_factory or default_receive_factory
        control_factory = control_factory or default_control_factory
        self._receive: Any = None
        self._control: Any = None
        try:
            self._receive = receive_factory(config)
        except Exception as exc:  # ur_rtde raises RuntimeError on any connection failure
            raise ArmConnectionError(str(exc), arm=config.name, host=config.host,
                                     step="connect receive interface") from exc
        try:
            self._control = control_factory(config)
        except Exception as exc:
            self._disconnect_receive()
            raise ArmConnectionError(str(exc), arm=config.name, host=config.host,
                                     step="connect control interface") from exc
        try:
            if not self._control.setWatchdog(config.watchdog_min_hz):
                raise ArmConnectionError("the controller refused setWatchdog",
                                         arm=config.name, host=config.host, step="watchdog")
            snapshot = self._wait_first_data()
        except Exception:
            self._disconnect_all()
            raise
        self._snapshot = snapshot
        self._q_cmd = snapshot.q.copy()
        self._q_prev_cmd = snapshot.q.copy()
        self._last_ts = snapshot.controller_time
        self._last_ts_change = time.monotonic()
        if autostart:
            self._running = True
            self._thread = threading.Thread(target=self._servo_loop, daemon=True,
                                            name=f"ur-servo-{config.name}")
            self._thread.start()

    # -- connection -------------------------------------------------------------------
    def _wait_first_data(self) -> _Snapshot:
        deadline = time.monotonic() + self.config.connect_timeout
        first = float(self._receive.getTimestamp())
        while True:
            ts = float(self._receive.getTimestamp())
            q = np.asarray(self._receive.getActualQ(), dtype=float)
            if ts != first and q.shape == (6,):
                return self._measure(ts, q)
            if time.monotonic() > deadline:
                raise ArmConnectionError(
                    f"no fresh data within {self.config.connect_timeout} s (timestamp stuck "
                    f"at {ts})", arm=self.name, host=self.config.host, step="first data")
            time.sleep(0.005)

    def _measure(self, ts: float, q: Array, pose: Pose | None = None,
                 force_base: Any = None) -> _Snapshot:
        if pose is None:
            pose = self._ik.fk(q)  # the servo thread's own model (the constructor's before it)
        if force_base is None:
            force_base = self._receive.getActualTCPForce()
        force = np.asarray(force_base, dtype=float)
        # actual_TCP_force is in the base axes at the TCP: rotate into the tool axes.
        R_base_tool = self._R_base_world @ pose.rotation
        wrench = np.concatenate([R_base_tool.T @ force[:3], R_base_tool.T @ force[3:]])
        return _Snapshot(self.clock.now(), q, pose, wrench, ts)

    def _disconnect_receive(self) -> None:
        if self._receive is not None:
            try:
                self._receive.disconnect()
            except Exception as exc:  # already gone: nothing left to release
                log.debug("%s: receive disconnect: %s", self.name, exc)

    def _disconnect_all(self, stop_script: bool = True) -> None:
        if self._control is not None:
            if stop_script:
                # Only over a live link: on a dead one ur_rtde waits for the program to end.
                try:
                    self._control.stopScript()
                except Exception as exc:
                    log.debug("%s: stopScript: %s", self.name, exc)
            try:
                self._control.disconnect()
            except Exception as exc:
                log.debug("%s: control disconnect: %s", self.name, exc)
        self._disconnect_receive()

    def close(self) -> None:
        """Stop the arm, end the servo thread and disconnect (safe to call twice)."""
        if self._closed:
            return
        self._closed = True
        if self._thread is not None:
            with self._lock:
                if self._motion.fault is None:
                    self._stop_requested = True
                    self._motion.mode = ArmMode.STOPPING
            deadline = time.monotonic() + 2.0
            while time.monotonic() < deadline:
                with self._lock:
                    if self._motion.mode is ArmMode.HOLD or self._motion.fault is not None:
                        break
                time.sleep(0.01)
            self._running = False
            self._thread.join(timeout=_CLOSE_JOIN_TIMEOUT)
            if self._thread.is_alive():
                # Still inside a ur_rtde call: disconnecting under it is a use after free
                # in the library. Leave the interfaces to the daemon thread instead.
                call = self._in_flight
                log.error("%s: servo thread still blocked%s after %.0f s; leaving the "
                          "connection open (close() again once it returns)", self.name,
                          f" in {call[0]}" if call is not None else "", _CLOSE_JOIN_TIMEOUT)
                self._closed = False
                return
            self._thread = None
        job = self._reconnect_job
        if job is not None and job.thread is not None:
            job.thread.join(timeout=_CLOSE_JOIN_TIMEOUT)
            if job.thread.is_alive():  # inside ur_rtde's reconnect: the same use after free
                log.error("%s: reconnect still blocked after %.0f s; leaving the connection "
                          "open (close() again once it returns)", self.name, _CLOSE_JOIN_TIMEOUT)
                self._closed = False
                return
            self._reconnect_job = None
        healthy = self._motion.fault is None
        if healthy and self._control is not None:
            try:
                self._control.servoStop()
            except Exception as exc:
                log.debug("%s: servoStop: %s", self.name, exc)
        self._disconnect_all(stop_script=healthy)
        if self._dashboard is not None:
            try:
                self._dashboard.disconnect()
            except Exception as exc:
                log.debug("%s: dashboard disconnect: %s", self.name, exc)
            self._dashboard = None
        # Drop the interfaces here, not whenever the last reference to this arm goes:
        # an in-process ur_rtde interface's destructor sleeps 0.5 s holding the GIL
        # (ur_rtde 1.6.5), which stalls every Python thread, the other arm's servo
        # thread included. Run by the cyclic garbage collector at a random moment, that
        # stall is long enough for a running arm's RTDE watchdog to stop its control
        # script. (The default interfaces run in child processes: disconnect() ended them.)
        self._control = None
        self._receive = None

    # -- Arm interface ------------------------------------------------------------------
    def tool_pose(self) -> Pose:
        return self._snapshot.tool_pose

    def joint_positions(self) -> Array:
        """Measured joint positions [rad]."""
        return self._snapshot.q.copy()

    def controller_timestamp(self) -> float:
        """The controller's timestamp of the last data package [s]."""
        return self._snapshot.controller_time

    def _reject(self, violation: SafetyViolation) -> None:
        """A command outside the envelope: nothing is sent, the arm stops with the fault."""
        self.violations.append(violation)
        with self._lock:
            self._motion.latch(violation.to_fault())
            self._motion.mode = ArmMode.STOPPING

    def _check_speeds(self, linear_speed: float, angular_speed: float) -> bool:
        try:
            self.envelope.check_speeds(linear_speed, angular_speed)
        except SafetyViolation as v:
            self._reject(v)
            return False
        return True

    def _accept_move(self, target_world: Pose, linear_speed: float,
                     angular_speed: float) -> bool:
        """Whether a move may start: no fault, speeds and target inside the envelope."""
        if self._motion.fault is not None or not self._check_speeds(linear_speed, angular_speed):
            return False
        try:
            self.envelope.check_tool_target(target_world)
        except SafetyViolation as v:
            self._reject(v)
            return False
        return True

    def move_tool(self, target_world: Pose, *, linear_speed: float,
                  angular_speed: float) -> None:
        if not self._accept_move(target_world, linear_speed, angular_speed):
            return
        with self._lock:
            start = self._reference_now_locked()
            self._motion.follow_path(ToolPath.plan(start, target_world, self.clock.now(),
                                                   linear_speed, angular_speed))
            self._target = target_world
            self._stop_requested = False

    def move_tool_joint_space(self, target_world: Pose, *, linear_speed: float,
                              angular_speed: float) -> None:
        if not self._accept_move(target_world, linear_speed, angular_speed):
            return
        with self._lock:
            q_start = self._q_cmd.copy()
        q_goal = self._solve_ik(q_start, target_world)
        if q_goal is None:
            with self._lock:
                p = target_world.translation
                self._motion.latch(Fault(FaultKind.IK_INFEASIBLE,
                                         "IK: joint-space target unreachable",
                                         {"x": float(p[0]), "y": float(p[1]), "z": float(p[2]),
                                          "time": self.clock.now()}))
                self._motion.mode = ArmMode.STOPPING
            return
        try:
            self.envelope.check_joint_path(q_start, q_goal)
        except SafetyViolation as v:
            self._reject(v)
            return
        distance, angle = self.tool_pose().error_to(target_world)
        lim = self.envelope.limits
        # A cubic time law peaks at 1.5x the mean rate: size the duration so that the
        # joints and the TCP (sampled along the joint path) stay below the limits.
        vmax = SPEED_MARGIN * lim.max_joint_speed / 1.5
        tcp_rate, ang_rate = self._tcp_path_rates(q_start, q_goal)
        duration = joint_move_duration(
            distance, angle, q_start, q_goal, linear_speed=linear_speed,
            angular_speed=angular_speed, joint_speed=vmax,
            other=(1.5 * tcp_rate / (SPEED_MARGIN * lim.max_tcp_speed),
                   1.5 * ang_rate / (SPEED_MARGIN * lim.max_tcp_angular_speed)))
        with self._lock:
            self._motion.follow_joint_path(JointPath(q_start, q_goal, target_world,
                                                     self.clock.now(), duration))
            self._target = target_world
            self._stop_requested = False

    def _tcp_path_rates(self, q_start: Array, q_goal: Array, samples: int = 64
                        ) -> tuple[float, float]:
        """Largest TCP distance [m] and angle [rad] per unit of the joint path parameter."""
        ds = 1.0 / samples
        with self._fk_lock:
            poses = [self._ik_offline.fk(q_start + s * (q_goal - q_start))
                     for s in np.linspace(0.0, 1.0, samples + 1)]
        rates = [a.error_to(b) for a, b in itertools.pairwise(poses)]
        return (max(r[0] for r in rates) / ds * 1.1, max(r[1] for r in rates) / ds * 1.1)

    def _solve_ik(self, q0: Array, target: Pose) -> Array | None:
        with self._fk_lock:
            return self._ik_offline.solve(q0, target)

    def servo_twist(self, twist_tool: Array) -> None:
        if self._motion.fault is not None:
            return
        tw = np.asarray(twist_tool, dtype=float)
        try:
            self.envelope.check_twist(tw, self.tool_pose())
        except SafetyViolation as v:
            self._reject(v)
            return
        with self._lock:
            self._motion.follow_twist(tw, self._reference_now_locked)
            self._stop_requested = False

    def motion_state(self) -> MotionState:
        self._check_in_flight()
        with self._lock:
            return self._motion.state()

    def wrench_tool(self) -> Array:
        return self._snapshot.wrench_tool.copy()

    def stop(self) -> None:
        with self._lock:
            if self._motion.mode is not ArmMode.HOLD:
                self._motion.mode = ArmMode.STOPPING
            self._stop_requested = True

    def fault(self) -> Fault | None:
        self._check_in_flight()
        return self._motion.fault

    def _check_in_flight(self) -> None:
        """Latch a command timeout for a controller call still blocked past the limit.

        Runs in the caller's thread (the tree's), so a controller that stops answering
        is reported after `command_timeout`, not when ur_rtde gives up on the call.
        """
        call = self._in_flight
        if call is None or self._motion.fault is not None:
            return
        what, t0 = call
        elapsed = time.monotonic() - t0
        if elapsed > self.config.command_timeout:
            self._latch(FaultKind.COMMAND_TIMEOUT,
                        f"command timeout: {what} has not returned after {elapsed:.2f} s "
                        f"(controller not answering)",
                        {"elapsed": elapsed, "limit": self.config.command_timeout})

    def clear_fault(self) -> None:
        """Forget the latched fault and hold where the arm is (an operator decision).

        The next servo cycle checks the controller again: a fault that persists (a
        protective stop not yet unlocked, a dead link) latches again.
        """
        with self._lock:
            self._motion.clear_fault()
            self._faulted_handled = False
            self._motion.hold()
            self._q_cmd = self._snapshot.q.copy()
            self._q_prev_cmd = self._q_cmd.copy()
            self._last_ts_change = time.monotonic()
            self._script_uploaded_at = None

    def recover(self) -> bool:
        """Bring the arm back after a fault, one step per call (see `Arm.recover`).

        A protective stop is unlocked over the dashboard once `protective_unlock_delay`
        has passed since it happened; a stopped control script (after the unlock, or
        after the RTDE watchdog fired) is uploaded again and the watchdog set again.
        After a lost link, stale data or a command timeout, a reconnect runs in a
        thread of its own (the tick never waits on the network): it waits for the servo
        thread's blocked call to return, reconnects the receive interface and a control
        interface that lost its connection (`RtdeClient.reconnect`: a fresh ur_rtde
        interface in a fresh process, never ur_rtde's `reconnect()` on the old one; the
        control interface uploads its script), uploads the script again if it still does
        not run, sets the watchdog and waits for fresh data; a failed attempt is
        repeated every 0.5 s for up to `reconnect_timeout`. Then the fault is cleared
        and the arm holds where it is measured to be: the next command starts from the
        measured pose, not from the last setpoint before the fault. Each call does at
        most one step and returns False until the arm is ready.

        Raises:
            RecoveryError: An emergency stop (a person must release it and power the arm
                on at the pendant), a controller that could not be reached again within
                `reconnect_timeout`, or a step the controller refused.
        """
        fault = self._motion.fault
        if fault is None:
            return True
        where = f"{self.name} ({self.config.host})"
        if fault.kind is FaultKind.EMERGENCY_STOP:
            raise RecoveryError(f"{where}: emergency stop: release the e-stop, power the arm "
                                f"on and release the brakes at the pendant, then restart the "
                                f"run")
        if fault.kind in _UNREACHABLE_FAULTS:
            return self._recover_link(where, fault)
        rc = self._receive
        try:
            if rc.isEmergencyStopped():
                raise RecoveryError(f"{where}: emergency stop pressed: release it at the "
                                    f"pendant, then restart the run")
            if rc.isProtectiveStopped():
                # On the controller's clock: the rule is the controller's.
                stopped_for = float(rc.getTimestamp()) - self._fault_controller_time
                if stopped_for < self.config.protective_unlock_delay:
                    return False
                if self._dashboard is None:
                    self._dashboard = self._dashboard_factory(self.config)
                try:
                    self._dashboard.unlockProtectiveStop()
                except RuntimeError as exc:  # ur_rtde raises with the controller's answer
                    if stopped_for < self.config.protective_unlock_delay + _UNLOCK_RETRY_S:
                        return False  # the controller's 5 s may not have passed: ask again
                    raise RecoveryError(f"{where}: the controller refused to unlock the "
                                        f"protective stop: {exc}") from exc
                log.info("%s: protective stop unlocked", self.name)
                return False  # the unlock shows in the next data packages
            if not int(rc.getRobotStatus()) & _PROGRAM_RUNNING_BIT:
                uploaded_at = self._script_uploaded_at
                if uploaded_at is not None:
                    # Uploaded on an earlier call: give it time to start, never upload twice.
                    if time.monotonic() - uploaded_at < self.config.reconnect_timeout:
                        return False
                    raise RecoveryError(f"{where}: the control script did not start within "
                                        f"{self.config.reconnect_timeout:g} s of its upload")
                with self._control_lock:  # the servo thread may still send its stops
                    uploaded = self._control.reuploadScript()
                if not uploaded:
                    raise RecoveryError(f"{where}: the control script did not start again")
                self._script_uploaded_at = time.monotonic()
                self._watchdog_pending = True
                self._watchdog_refusals = 0
                return False
            self._script_uploaded_at = None
            if self._watchdog_pending:  # a new script: its RTDE watchdog is set again
                with self._control_lock:
                    watchdog_set = self._control.setWatchdog(self.config.watchdog_min_hz)
                if not watchdog_set:
                    # The new script may not take commands yet: ask again a few times.
                    self._watchdog_refusals += 1
                    if self._watchdog_refusals >= _WATCHDOG_ATTEMPTS:
                        raise RecoveryError(f"{where}: the controller refused setWatchdog "
                                            f"{self._watchdog_refusals} times after the "
                                            f"control script was uploaded again")
                    return False
                self._watchdog_pending = False
        except RecoveryError:
            raise
        except Exception as exc:  # ur_rtde / dashboard errors: the link or the controller
            raise RecoveryError(f"{where}: recovery failed: {type(exc).__name__}: {exc}") \
                from exc
        log.info("%s: recovered from: %s", self.name, fault.reason)
        self.clear_fault()
        return True

    def _recover_link(self, where: str, fault: Fault) -> bool:
        """One step of recovering from a lost link: start, poll or conclude a reconnect."""
        if self._thread is not None and not self._faulted_handled:
            return False  # the servo thread has not seen the fault yet: it may still read
        now = time.monotonic()
        if self._reconnect_since is None:
            self._reconnect_since = now
        waited = now - self._reconnect_since
        job = self._reconnect_job
        if job is None:
            if now < self._reconnect_next:
                return False
            job = _ReconnectJob()
            job.thread = threading.Thread(target=self._reconnect_worker, args=(job,),
                                          daemon=True, name=f"ur-reconnect-{self.name}")
            self._reconnect_job = job
            job.thread.start()
            return False
        if job.thread is not None and job.thread.is_alive():
            if waited > self.config.reconnect_timeout + _CLOSE_JOIN_TIMEOUT:
                raise RecoveryError(f"{where}: {fault.reason}: reconnecting has been blocked "
                                    f"in ur_rtde for {waited:.0f} s; check the cable and the "
                                    f"controller, then restart the run")
            return False
        self._reconnect_job = None
        if isinstance(job.error, RecoveryError):
            self._reconnect_since = None
            raise job.error
        if job.error is not None:
            if waited < self.config.reconnect_timeout:
                self._reconnect_next = now + _RECONNECT_RETRY_S
                log.info("%s: reconnect failed, trying again: %s", self.name, job.error)
                return False
            self._reconnect_since = None
            raise RecoveryError(f"{where}: {fault.reason}: could not reconnect within "
                                f"{self.config.reconnect_timeout:g} s ({job.error}); check "
                                f"the cable and the controller, then recover again or "
                                f"restart the run")
        self._reconnect_since = None
        if self._motion.fault is not None:  # a protective stop met on reconnecting
            return False
        log.info("%s: reconnected after: %s", self.name, fault.reason)
        return True

    def _reconnect_worker(self, job: _ReconnectJob) -> None:
        """The reconnect thread: reconnects, then clears the fault (or keeps the error).

        The fault is cleared here, right after the watchdog is set, so that the servo
        thread feeds the new watchdog at once rather than at the tree's next tick.
        """
        try:
            snapshot, protective_stopped = self._reconnect()
        except Exception as exc:  # ur_rtde raises RuntimeError while the link is down
            # Without its traceback: that holds this frame, whose `job` holds the error, a
            # reference cycle that would keep the arm (and its ur_rtde interfaces) alive
            # until the cyclic garbage collector runs (see close()).
            job.error = exc.with_traceback(None)
            return
        self._snapshot = snapshot  # the servo thread does not measure while link-faulted
        self._last_ts = snapshot.controller_time
        if protective_stopped:
            # The controller stopped for safety meanwhile: that fault is now the one to
            # clear (its unlock waits the controller's 5 s).
            with self._lock:
                self._motion.clear_fault()
                self._motion.latch(Fault(FaultKind.PROTECTIVE_STOP, "protective stop",
                                         {"time": self.clock.now()}))
                self._fault_controller_time = snapshot.controller_time
            log.warning("%s: reconnected to a protective stop", self.name)
            return
        self.clear_fault()

    def _reconnect(self) -> tuple[_Snapshot, bool]:
        """Reconnect both interfaces, restart the script and its watchdog, read fresh data.

        Runs with the control interface to itself: the lock waits out a call of the
        servo thread that is still blocked, and the servo thread sends nothing while the
        fault is latched (nor reads the receive interface). Returns the fresh
        measurement and whether the controller is in a protective stop.
        """
        rc, ctl, cfg = self._receive, self._control, self.config
        where = f"{self.name} ({cfg.host})"
        with self._control_lock:
            if rc.isConnected():
                # Connected but stale: a fresh session. (ur_rtde 1.6.5's reconnect() over a
                # live receive interface crashes the process.)
                rc.disconnect()
            if not rc.reconnect():
                raise ArmConnectionError("the receive interface did not reconnect", arm=self.name,
                                         host=cfg.host, step="reconnect receive interface")
            if not ctl.isConnected() and not ctl.reconnect():
                raise ArmConnectionError("the control interface did not reconnect", arm=self.name,
                                         host=cfg.host, step="reconnect control interface")
            deadline = time.monotonic() + cfg.reconnect_timeout
            uploaded = False
            while True:
                if rc.isEmergencyStopped():
                    raise RecoveryError(f"{where}: emergency stop pressed while the link was "
                                        f"down: release it at the pendant, then restart the run")
                if rc.isProtectiveStopped():
                    return self._fresh_snapshot(deadline), True
                if int(rc.getRobotStatus()) & _PROGRAM_RUNNING_BIT:
                    break
                if not uploaded:  # ur_rtde's reconnect found the script running, then it stopped
                    if not ctl.reuploadScript():
                        raise ArmConnectionError("the control script did not start again",
                                                 arm=self.name, host=cfg.host, step="upload")
                    uploaded = True
                if time.monotonic() > deadline:
                    raise ArmConnectionError(f"the control script did not start within "
                                             f"{cfg.reconnect_timeout:g} s", arm=self.name,
                                             host=cfg.host, step="script")
                time.sleep(0.01)
            snapshot = self._fresh_snapshot(deadline)
            for attempt in range(1, _WATCHDOG_ATTEMPTS + 1):
                if ctl.setWatchdog(cfg.watchdog_min_hz):
                    break
                if attempt == _WATCHDOG_ATTEMPTS:
                    raise ArmConnectionError(f"the controller refused setWatchdog {attempt} "
                                             f"times after reconnecting", arm=self.name,
                                             host=cfg.host, step="watchdog")
                time.sleep(0.05)
        return snapshot, False

    def _fresh_snapshot(self, deadline: float) -> _Snapshot:
        """The first data package newer than the one read now (by `deadline`)."""
        rc = self._receive
        first = float(rc.getTimestamp())
        while True:
            ts = float(rc.getTimestamp())
            q = np.asarray(rc.getActualQ(), dtype=float)
            if ts != first and q.shape == (6,) and np.all(np.isfinite(q)):
                with self._fk_lock:  # the servo thread's own model is not this thread's
                    pose = self._ik_offline.fk(q)
                return self._measure(ts, q, pose)
            if time.monotonic() > deadline:
                raise ArmConnectionError(f"no fresh data after reconnecting (timestamp stuck "
                                         f"at {ts})", arm=self.name, host=self.config.host,
                                         step="fresh data")
            time.sleep(0.005)

    def servo_cycle(self) -> None:
        """Run one servo cycle now (what the servo thread does every period)."""
        if self._thread is not None:
            raise BackendError(f"{self.name}: servo_cycle() is for arms built with "
                               f"autostart=False; the servo thread runs this one")
        self._cycle()

    # -- servo thread -------------------------------------------------------------------
    def _reference_now_locked(self) -> Pose:
        """Where the current command wants the tool now (the setpoint when holding)."""
        return self._motion.reference(self.clock.now(), self._setpoint_pose)

    def _setpoint_pose(self) -> Pose:
        """T_world_tool of the current joint setpoint."""
        with self._fk_lock:
            return self._ik_offline.fk(self._q_cmd)

    def _latch(self, kind: FaultKind, reason: str, evidence: dict[str, float]) -> None:
        with self._lock:
            if self._motion.fault is None:
                evidence = {**evidence, "time": self.clock.now()}
                self._motion.latch(Fault(kind, reason, evidence))
                self._fault_controller_time = self._last_ts
                log.warning("%s: fault: %s %s", self.name, reason, evidence)
            self._motion.mode = ArmMode.STOPPING

    def _call(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        """Call the controller; an exception or a slow answer is a fault (returns None)."""
        t0 = time.monotonic()
        self._in_flight = (what, t0)
        try:
            with self._control_lock:
                result = fn(*args)
        except Exception as exc:  # ur_rtde raises RuntimeError when the link is gone
            self._latch(FaultKind.LOST_LINK, f"lost link: {what} failed: {exc}",
                        {"elapsed": time.monotonic() - t0})
            return None
        finally:
            self._in_flight = None
        elapsed = time.monotonic() - t0
        if elapsed > self.config.command_timeout:
            self._latch(FaultKind.COMMAND_TIMEOUT,
                        f"command timeout: {what} took {elapsed:.2f} s (controller not "
                        f"answering)", {"elapsed": elapsed,
                                        "limit": self.config.command_timeout})
            return None
        return result

    def _servo_loop(self) -> None:
        period = self._dt
        t_next = time.monotonic()
        while self._running:
            t0 = time.monotonic()
            try:
                self._cycle()
            except Exception as exc:  # never let the servo thread die silently
                self._latch(FaultKind.SERVO_THREAD,
                            f"servo thread error: {type(exc).__name__}: {exc}", {})
            elapsed = time.monotonic() - t0
            self.max_cycle_time = max(self.max_cycle_time, elapsed)
            t_next += period
            delay = t_next - time.monotonic()
            if delay > 0.0:
                time.sleep(delay)
            else:
                t_next = time.monotonic()

    def _read_state(self) -> bool:
        """Read the controller; latch a fault when it says the arm cannot move."""
        rc = self._receive
        if self._faulted_handled and self._motion.fault is not None and \
                self._motion.fault.kind in _UNREACHABLE_FAULTS:
            return False  # nothing fresh will come
        try:
            if isinstance(rc, RtdeClient):  # one exchange with its process, not eight
                values = rc.call_many(_STATE_CALLS)
            else:
                values = [getattr(rc, name)(*args) for name, args in _STATE_CALLS]
            connected_v, ts_v, q_v, protective_v, emergency_v, status_v, mode_v, force = values
            connected = bool(connected_v)
            ts = float(ts_v)
            q = np.asarray(q_v, dtype=float)
            protective = bool(protective_v)
            emergency = bool(emergency_v)
            status = int(status_v)
            safety_mode = int(mode_v)
        except Exception as exc:  # ur_rtde's RuntimeError, or its client process ended
            self._latch(FaultKind.LOST_LINK, f"lost link: reading the controller failed: {exc}", {})
            return False
        now = time.monotonic()
        if ts != self._last_ts:
            self._last_ts = ts
            self._last_ts_change = now
        if q.shape == (6,) and np.all(np.isfinite(q)):
            self._snapshot = self._measure(ts, q, force_base=force)
        if not connected:
            self._latch(FaultKind.LOST_LINK, "lost link: RTDE receive interface disconnected",
                        {"controller_time": ts})
            return False
        if now - self._last_ts_change > self.config.stale_timeout:
            self._latch(FaultKind.STALE_DATA, "stale data: controller timestamp not advancing",
                        {"controller_time": ts, "stale_for": now - self._last_ts_change,
                         "limit": self.config.stale_timeout})
            return False
        if emergency:
            self._latch(FaultKind.EMERGENCY_STOP, "emergency stop",
                        {"safety_mode": float(safety_mode)})
            return False
        if protective:
            self._latch(FaultKind.PROTECTIVE_STOP, "protective stop",
                        {"safety_mode": float(safety_mode)})
            return False
        if not status & _PROGRAM_RUNNING_BIT:
            self._latch(FaultKind.WATCHDOG,
                        "control script not running (RTDE watchdog fired or program stopped)",
                        {"robot_status_bits": float(status), "controller_time": ts})
            return False
        try:
            self._servo_envelope.check_wrench(self._snapshot.wrench_tool)
        except SafetyViolation as v:
            self.violations.append(v)
            fault = v.to_fault()
            self._latch(fault.kind, fault.reason, fault.evidence)
            return False
        return True

    def _cycle(self) -> None:
        self._read_state()  # keeps measuring after a fault (tool_pose, wrench stay live)
        if self._motion.fault is not None:
            if not self._faulted_handled:
                self._faulted_handled = True
                self._stop_controller()
            return
        with self._lock:
            mode = self._motion.mode
            q_cmd = self._q_cmd
        now = self.clock.now()
        q_next: Array | None
        if mode is ArmMode.HOLD:
            q_next = q_cmd
        elif mode is ArmMode.STOPPING:
            q_next = self._decelerate(q_cmd)
        elif mode is ArmMode.JOINT:
            q_next = self._joint_setpoint(now)
        else:
            q_next = self._cartesian_setpoint(mode, q_cmd, now)
        if q_next is None:
            # Nothing to stream this cycle: keep the controller's RTDE watchdog fed.
            self._call("kickWatchdog", self._control.kickWatchdog)
            return
        try:
            self._servo_envelope.check_joint_step(q_cmd, q_next, self._dt)
        except SafetyViolation as v:
            self.violations.append(v)
            fault = v.to_fault()
            self._latch(fault.kind, fault.reason, fault.evidence)
            self._faulted_handled = True
            self._stop_controller()
            return
        ok = self._call("servoJ", self._control.servoJ, [float(v) for v in q_next], 0.0, 0.0,
                        self._dt, self.config.servo_lookahead, self.config.servo_gain)
        if ok is None:
            return
        if not ok:
            # Attribute the refusal: a safety stop usually explains it, but its state
            # arrives with the next data packages, after the refusal. Send nothing more
            # and give the state a few cycles to say why before blaming the script.
            deadline = time.monotonic() + _REFUSAL_GRACE
            while self._motion.fault is None and time.monotonic() < deadline:
                if not self._read_state():
                    break
                time.sleep(self._dt)
            self._latch(FaultKind.COMMAND_REFUSED,
                        "servoJ rejected by the controller (control script not ready)", {})
            return
        self.commands_sent += 1
        # No kickWatchdog after the servoJ: the servoJ's input package writes the command
        # register input_int_register_0, which is the variable the watchdog watches, so it
        # feeds the watchdog itself. A kickWatchdog package right behind it writes "no
        # command" (0) into that register (ur_rtde 1.6.5), and the control script reads
        # the register once per 2 ms cycle: whenever both packages reach the controller
        # within one cycle the script sees the kick, not the servoJ, and the servo target
        # is not updated. On a loaded machine (the emulator starved of CPU) that happened
        # to every servoJ for a second or more: the arm stood still while the setpoints
        # ran away, and the leaf failed as stalled.
        with self._lock:
            self._q_prev_cmd = q_cmd
            self._q_cmd = np.asarray(q_next, dtype=float)

    def _stop_controller(self) -> None:
        """After a fault: stop whatever the controller still does (errors are expected).

        Not after a lost link, stale data or a command timeout: ur_rtde's stop commands
        wait for the control script's answer in data that no longer comes (blocking the
        servo thread for seconds); the controller's RTDE watchdog stops the arm instead, and a
        streamed servoJ holds its last target until then.
        """
        fault = self._motion.fault
        if fault is not None and fault.kind in _UNREACHABLE_FAULTS:
            return
        ctl = self._control
        with self._control_lock:  # both stops before recover() may upload anything
            for what, fn, args in (("servoStop", ctl.servoStop, (10.0,)),
                                   ("stopJ", ctl.stopJ, (self.config.stop_deceleration,
                                                          True))):
                t0 = time.monotonic()
                try:
                    fn(*args)
                except Exception as exc:
                    log.debug("%s: %s after fault: %s", self.name, what, exc)
                if time.monotonic() - t0 > self.config.command_timeout:
                    break

    def _decelerate(self, q_cmd: Array) -> Array:
        """The next setpoint of a stop: the setpoint speed ramps down at stop_deceleration."""
        with self._lock:
            v = (q_cmd - self._q_prev_cmd) / self._dt
        dv = self.config.stop_deceleration * self._dt
        speed = float(np.max(np.abs(v)))
        if speed <= dv:
            with self._lock:
                self._motion.hold()
            return q_cmd
        v = v * (speed - dv) / speed
        return np.asarray(q_cmd + v * self._dt)

    def _joint_setpoint(self, now: float) -> Array | None:
        with self._lock:
            path = self._motion.joint_path
        if path is None:
            return None
        q_ref, _ = path.reference(now)
        if now >= path.t0 + path.duration and \
                within(self._snapshot.tool_pose, path.target, self.config.reach_tolerance):
            with self._lock:
                self._motion.reached = True
        return q_ref

    def _cartesian_setpoint(self, mode: ArmMode, q_cmd: Array, now: float) -> Array | None:
        with self._lock:
            path, ref = self._motion.path, self._motion.twist_ref
        if mode is ArmMode.PATH and path is not None:
            target, feedforward = path.reference(now + self._dt)
            if now >= path.t0 + path.duration and \
                    within(self._snapshot.tool_pose, path.target, self.config.reach_tolerance):
                with self._lock:
                    self._motion.reached = True
        elif mode is ArmMode.TWIST and ref is not None:
            with self._lock:
                target = self._motion.advance_twist(self._dt)
                feedforward = self._motion.twist_tool.copy()
        else:
            return None
        try:
            dq = self._ik.step(q_cmd, target_pose_world=target, twist_frame=feedforward)
        except IKInfeasibleError as exc:
            self._latch(FaultKind.IK_INFEASIBLE, f"IK infeasible: {exc}", {})
            self._faulted_handled = True
            self._stop_controller()
            return None
        return self._limit_tcp_speed(q_cmd, dq)

    def _limit_tcp_speed(self, q_cmd: Array, dq: Array) -> Array:
        """Scale a joint step so that the TCP moves below the envelope's speed limits."""
        lim = self.envelope.limits
        p0 = self._ik.fk(q_cmd)
        p1 = self._ik.fk(q_cmd + dq)
        dp, dr = p0.error_to(p1)
        scale = 1.0
        if dp > 0.0:
            scale = min(scale, SPEED_MARGIN * lim.max_tcp_speed * self._dt / dp)
        if dr > 0.0:
            scale = min(scale, SPEED_MARGIN * lim.max_tcp_angular_speed * self._dt / dr)
        return np.asarray(q_cmd + dq * scale)


class _LockedFk:
    """FK of a DiffIK behind a lock (the offline IK is shared by two threads)."""

    def __init__(self, ik: DiffIK, lock: threading.Lock) -> None:
        self._ik = ik
        self._lock = lock

    def fk(self, q: Array) -> Pose:
        with self._lock:
            return self._ik.fk(q)
