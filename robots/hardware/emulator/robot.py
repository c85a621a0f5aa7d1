"""The emulated UR5e controller state: joints, safety, registers, and ur_rtde's control script.

The real controller runs the URScript that ur_rtde uploads (its "rtde_control" script).
The emulator cannot run URScript; `ControllerModel.step` does what that script does with
the RTDE registers, once per 2 ms controller cycle:

* the command number is read from `input_int_register_0` (+ the register offset 24 when
  the client uses the upper register range), its arguments from the input double (and
  int) registers;
* `output_int_register_0` reports the script state: 1 = ready for a command, 2 = done
  with the last command. Real-time commands (servoJ 11, servoL 24, speedJ 9, speedL 10,
  force mode 6, ...) are processed every cycle and answered 1; any other command is
  executed once and answered 2, until the client writes NO_CMD (0), which answers 1.
  (Facts from the control script text embedded in librtde 1.6.5 and the client's
  `sendCommand`.)

Motion: the joints integrate the commanded servo / speed / move targets with joint speed
and acceleration limits; the actual joints equal the target joints (an ideal servo).
Stops (stopJ/stopL, watchdog, protective and emergency stop, program stop) decelerate
the joints to rest.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass, field
from enum import Enum

import numpy as np
import numpy.typing as npt
import pinocchio as pin

from bt_cable.robots.pose import Pose, rotation_about, rotation_log
from bt_cable.robots.ur5e import dh
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

Array = npt.NDArray[np.float64]

DT = 0.002
"""Controller cycle [s] (e-Series: 500 Hz)."""

#: Acceleration of servo and speed commands and of safety stops [rad/s^2].
SERVO_ACCELERATION = 20.0
SAFETY_STOP_DECELERATION = 10.0
#: A protective stop can be unlocked this long after it happened [s] (UR rule).
PROTECTIVE_UNLOCK_DELAY = 5.0

# Script state values in output_int_register_0.
SCRIPT_READY = 1
SCRIPT_DONE = 2

# Command numbers of ur_rtde 1.6.5 (RTDE::RobotCommand::Type).
CMD_NO_CMD = 0
CMD_MOVEJ = 1
CMD_MOVEJ_IK = 2
CMD_MOVEL = 3
CMD_FORCE_MODE = 6
CMD_FORCE_MODE_STOP = 7
CMD_ZERO_FT_SENSOR = 8
CMD_SPEEDJ = 9
CMD_SPEEDL = 10
CMD_SERVOJ = 11
CMD_SPEED_STOP = 15
CMD_SERVO_STOP = 16
CMD_SET_PAYLOAD = 17
CMD_SERVOL = 24
CMD_SET_TCP = 29
CMD_PROTECTIVE_STOP = 31
CMD_STOPL = 33
CMD_STOPJ = 34
CMD_SET_WATCHDOG = 35
CMD_GET_TCP_OFFSET = 40
CMD_GET_FK_DEFAULT = 43
CMD_GET_FK_ARGS = 44
CMD_IS_STEADY = 47
CMD_STOP_SCRIPT = 255

#: Commands the script processes every cycle and answers "ready" (from the script).
REALTIME_COMMANDS = frozenset({24, 11, 9, 10, 6, 25, 26, 27, 38, 58, 66, 67, 68, 69, 70, 71})

# RTDE enumerations (RTDE guide).
ROBOT_MODE_POWER_OFF = 3
ROBOT_MODE_IDLE = 5
ROBOT_MODE_RUNNING = 7
SAFETY_MODE_NORMAL = 1
SAFETY_MODE_PROTECTIVE_STOP = 3
SAFETY_MODE_ROBOT_EMERGENCY_STOP = 7
RUNTIME_STOPPED = 1
RUNTIME_PLAYING = 2
RUNTIME_PAUSED = 4

# Bits of robot_status_bits and safety_status_bits.
STATUS_POWER_ON = 1 << 0
STATUS_PROGRAM_RUNNING = 1 << 1
SAFETY_BIT_NORMAL = 1 << 0
SAFETY_BIT_PROTECTIVE_STOPPED = 1 << 2
SAFETY_BIT_ROBOT_EMERGENCY_STOPPED = 1 << 6
SAFETY_BIT_EMERGENCY_STOPPED = 1 << 7


class Motion(Enum):
    """What drives the joints."""

    HOLD = "hold"
    SERVOJ = "servoj"
    SERVOL = "servol"
    SPEEDJ = "speedj"
    SPEEDL = "speedl"
    MOVEJ = "movej"
    STOP = "stop"


def pose_to_vector(pose: Pose) -> tuple[float, ...]:
    """A pose as UR's [x, y, z, rx, ry, rz] (rotation vector) [m, rad]."""
    return (*(float(v) for v in pose.translation),
            *(float(v) for v in rotation_log(pose.rotation)))


def vector_to_pose(v: Array | tuple[float, ...]) -> Pose:
    """UR's [x, y, z, rx, ry, rz] as a Pose."""
    a = np.asarray(v, dtype=float)
    angle = float(np.linalg.norm(a[3:]))
    rot = rotation_about(a[3:] / angle, angle) if angle > 1e-12 else np.eye(3)
    return Pose(rot, a[:3])


@dataclass
class Event:
    """Something the emulated controller did, for tests and the log.

    Attributes:
        time: Controller time [s].
        kind: "program", "command", "watchdog", "protective_stop", "link", ...
        detail: Human-readable detail.
    """

    time: float
    kind: str
    detail: str


@dataclass
class _Registers:
    in_int: list[int] = field(default_factory=lambda: [0] * 48)
    in_double: list[float] = field(default_factory=lambda: [0.0] * 48)
    out_int: list[int] = field(default_factory=lambda: [0] * 48)
    out_double: list[float] = field(default_factory=lambda: [0.0] * 48)


class ControllerModel:
    """Joint state, safety state, registers and the emulated control script of one UR5e.

    Thread-safe: every public method takes the model's lock.

    Args:
        q_init: Initial joint positions [rad].
    """

    def __init__(self, q_init: Array | None = None) -> None:
        self.lock = threading.RLock()
        self._model = build_pinocchio_model()
        self._data = self._model.createData()
        self._tool0 = self._model.getFrameId("tool0")
        q0 = np.array([0.0, -1.57, 1.57, -1.57, -1.57, 0.0]) if q_init is None else \
            np.asarray(q_init, dtype=float).copy()
        self.q = q0
        self.qd = np.zeros(dh.NJ)
        self.qdd = np.zeros(dh.NJ)
        self.time = 0.0
        self.motion = Motion.HOLD
        self.regs = _Registers()
        self.reg_offset = 0
        self.tcp_offset = Pose.identity()
        self.payload = 0.0
        self.wrench_base = np.zeros(6)  # external wrench at the TCP, base axes [N, N m]
        self.ft_offset = np.zeros(6)
        self.program_running = False
        self.program_name = ""
        self.runtime_state = RUNTIME_STOPPED
        self.powered = True
        self.brakes_released = True
        self.safety_mode = SAFETY_MODE_NORMAL
        self.protective_stop_time = -math.inf  # controller time of the last protective stop
        self.script_hung = False
        self.events: list[Event] = []
        self.remote_control = True
        # Targets of the current motion.
        self._servo_target = q0.copy()
        self._servo_lookahead = 0.1
        self._servo_pose: Pose | None = None
        self._speed_target = np.zeros(dh.NJ)  # joint [rad/s] or tool (base axes) [m/s, rad/s]
        self._acceleration = SERVO_ACCELERATION
        self._move_target = q0.copy()
        self._move_speed = 1.0
        self._stop_deceleration = SAFETY_STOP_DECELERATION
        self._pending_done: str | None = None  # a blocking command waiting for the motion
        self._executing = False
        # Watchdog on one input variable.
        self.watchdog_variable: str | None = None
        self.watchdog_min_frequency = 0.0
        self.last_input_time: dict[str, float] = {}

    # -- kinematics ---------------------------------------------------------------------
    def flange_pose(self, q: Array | None = None) -> Pose:
        """T_base_flange at q (default: the actual joints)."""
        pin.forwardKinematics(self._model, self._data, self.q if q is None else q)
        m = pin.updateFramePlacement(self._model, self._data, self._tool0)
        return Pose(m.rotation, m.translation)

    def tcp_pose(self, q: Array | None = None) -> Pose:
        """T_base_tcp at q with the controller's TCP offset."""
        return self.flange_pose(q) @ self.tcp_offset

    def _jacobian_tcp(self, q: Array) -> Array:
        """Jacobian of the TCP twist [v; w] in base axes (6x6)."""
        J = pin.computeFrameJacobian(self._model, self._data, q, self._tool0,
                                     pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        r = self.flange_pose(q).rotation @ self.tcp_offset.translation
        Jt = np.array(J)
        # v_tcp = v_flange + w x r, column by column.
        Jt[:3] = J[:3] + np.cross(J[3:].T, r).T
        return Jt

    def tcp_speed(self) -> Array:
        """Actual TCP twist [v; w] in base axes [m/s, rad/s]."""
        return self._jacobian_tcp(self.q) @ self.qd

    # -- events -------------------------------------------------------------------------
    def log(self, kind: str, detail: str) -> None:
        self.events.append(Event(self.time, kind, detail))
        if len(self.events) > 10000:
            del self.events[:5000]

    # -- program ------------------------------------------------------------------------
    def start_program(self, name: str, reg_offset: int) -> None:
        """A control script was uploaded: it starts running (a new one replaces the old)."""
        with self.lock:
            if self.safety_mode != SAFETY_MODE_NORMAL or not self.powered:
                self.log("program", f"{name} refused: safety mode {self.safety_mode}, "
                         f"powered {self.powered}")
                return
            self.program_running = True
            self.program_name = name
            self.runtime_state = RUNTIME_PLAYING
            self.reg_offset = reg_offset
            self.motion = Motion.HOLD
            self._executing = False
            self._pending_done = None
            self.watchdog_variable = None
            self.regs.out_int[reg_offset] = SCRIPT_READY
            self.log("program", f"{name} started (register offset {reg_offset})")

    def stop_program(self, why: str) -> None:
        """The program stops (dashboard stop, watchdog, stop script): the arm decelerates."""
        with self.lock:
            if self.program_running:
                self.log("program", f"{self.program_name} stopped: {why}")
            self.program_running = False
            self.runtime_state = RUNTIME_STOPPED
            self.watchdog_variable = None
            self._begin_stop(SAFETY_STOP_DECELERATION)

    def _begin_stop(self, deceleration: float) -> None:
        self.motion = Motion.STOP
        self._stop_deceleration = max(float(deceleration), 0.1)

    # -- safety -------------------------------------------------------------------------
    def protective_stop(self, why: str) -> None:
        with self.lock:
            self.safety_mode = SAFETY_MODE_PROTECTIVE_STOP
            self.protective_stop_time = self.time
            if self.program_running:
                self.runtime_state = RUNTIME_PAUSED
            self._begin_stop(SAFETY_STOP_DECELERATION)
            self.log("protective_stop", why)

    def emergency_stop(self, why: str) -> None:
        with self.lock:
            self.safety_mode = SAFETY_MODE_ROBOT_EMERGENCY_STOP
            self.program_running = False
            self.runtime_state = RUNTIME_STOPPED
            self.powered = False
            self._begin_stop(SAFETY_STOP_DECELERATION)
            self.log("emergency_stop", why)

    def unlock_protective_stop(self) -> bool:
        """Unlock as the dashboard's "unlock protective stop" does: refused unless in a
        protective stop for at least PROTECTIVE_UNLOCK_DELAY (controller time)."""
        with self.lock:
            if self.safety_mode != SAFETY_MODE_PROTECTIVE_STOP or \
                    self.time - self.protective_stop_time < PROTECTIVE_UNLOCK_DELAY:
                return False
            self.safety_mode = SAFETY_MODE_NORMAL
            self.program_running = False
            self.runtime_state = RUNTIME_STOPPED
            self.log("protective_stop", "unlocked")
            return True

    @property
    def robot_mode(self) -> int:
        if not self.powered:
            return ROBOT_MODE_POWER_OFF
        return ROBOT_MODE_RUNNING if self.brakes_released else ROBOT_MODE_IDLE

    @property
    def robot_status_bits(self) -> int:
        bits = STATUS_POWER_ON if self.powered else 0
        if self.program_running and self.runtime_state == RUNTIME_PLAYING:
            bits |= STATUS_PROGRAM_RUNNING
        return bits

    @property
    def safety_status_bits(self) -> int:
        if self.safety_mode == SAFETY_MODE_NORMAL:
            return SAFETY_BIT_NORMAL
        if self.safety_mode == SAFETY_MODE_PROTECTIVE_STOP:
            return SAFETY_BIT_PROTECTIVE_STOPPED
        return SAFETY_BIT_ROBOT_EMERGENCY_STOPPED | SAFETY_BIT_EMERGENCY_STOPPED

    # -- inputs -------------------------------------------------------------------------
    def apply_inputs(self, values: dict[str, object]) -> None:
        """Values of one input data package from a client."""
        with self.lock:
            for name, value in values.items():
                self.last_input_time[name] = self.time
                if name.startswith("input_int_register_"):
                    self.regs.in_int[int(name[19:])] = int(value)  # type: ignore[call-overload]
                elif name.startswith("input_double_register_"):
                    self.regs.in_double[int(name[22:])] = float(value)  # type: ignore[arg-type]

    # -- the control cycle --------------------------------------------------------------
    def step(self) -> None:
        """One 2 ms controller cycle: watchdog, control script, joint integration."""
        with self.lock:
            self.time += DT
            self._check_watchdog()
            if self.program_running and self.runtime_state == RUNTIME_PLAYING and \
                    not self.script_hung:
                self._script_cycle()
            self._integrate()

    def _check_watchdog(self) -> None:
        var = self.watchdog_variable
        if var is None or not self.program_running or self.watchdog_min_frequency <= 0.0:
            return
        last = self.last_input_time.get(var, -math.inf)
        if self.time - last > 1.0 / self.watchdog_min_frequency:
            self.log("watchdog", f"no update of {var} for {self.time - last:.3f} s (minimum "
                     f"{self.watchdog_min_frequency:g} Hz): stopping the program")
            self.stop_program("RTDE watchdog")

    def _reg_i(self, i: int) -> int:
        return self.regs.in_int[i + self.reg_offset]

    def _reg_d(self, i: int) -> float:
        return self.regs.in_double[i + self.reg_offset]

    def _out_i(self, i: int, value: int) -> None:
        self.regs.out_int[i + self.reg_offset] = int(value)

    def _out_d(self, i: int, value: float) -> None:
        self.regs.out_double[i + self.reg_offset] = float(value)

    def _q_from_regs(self, start: int) -> Array:
        return np.array([self._reg_d(start + k) for k in range(6)])

    def _script_cycle(self) -> None:
        cmd = self._reg_i(0)
        if self._pending_done is not None:
            # A blocking motion (moveJ, stopJ) is still running: the script is inside it.
            return
        if cmd in REALTIME_COMMANDS:
            self._process(cmd)
            self._out_i(0, SCRIPT_READY)
        elif cmd == CMD_NO_CMD:
            self._executing = False
            self._out_i(0, SCRIPT_READY)
        else:
            if not self._executing:
                self._executing = True
                if self._process(cmd) and self._pending_done is None:
                    self._out_i(0, SCRIPT_DONE)

    def _process(self, cmd: int) -> bool:
        """Execute one command; False when the script ends."""
        if cmd not in REALTIME_COMMANDS:
            self.log("command", f"{cmd}")
        if cmd == CMD_SERVOJ:
            self._servo_target = np.clip(self._q_from_regs(0), dh.Q_LOWER, dh.Q_UPPER)
            self._servo_lookahead = min(max(self._reg_d(9), 0.03), 0.2)
            self.motion = Motion.SERVOJ
        elif cmd == CMD_SERVOL:
            self._servo_pose = vector_to_pose(self._q_from_regs(0))
            self._servo_lookahead = min(max(self._reg_d(9), 0.03), 0.2)
            self.motion = Motion.SERVOL
        elif cmd in (CMD_SPEEDJ, CMD_SPEEDL):
            self._speed_target = self._q_from_regs(0)
            self._acceleration = max(self._reg_d(6), 0.01)
            self.motion = Motion.SPEEDJ if cmd == CMD_SPEEDJ else Motion.SPEEDL
        elif cmd in (CMD_SPEED_STOP, CMD_SERVO_STOP):
            self._begin_stop(max(self._reg_d(0), 4.0) if cmd == CMD_SPEED_STOP else 10.0)
        elif cmd in (CMD_STOPJ, CMD_STOPL):
            decel = self._reg_d(0)
            # stopL's deceleration is a tool deceleration [m/s^2]: about 4x in joint terms.
            self._begin_stop(decel if cmd == CMD_STOPJ else 4.0 * decel)
            if self._reg_i(1) != 1:
                self._pending_done = "stop"
        elif cmd == CMD_MOVEJ:
            self._move_target = np.clip(self._q_from_regs(0), dh.Q_LOWER, dh.Q_UPPER)
            self._move_speed = min(max(self._reg_d(6), 0.01), float(np.min(dh.V_MAX)))
            self._acceleration = max(self._reg_d(7), 0.01)
            self.motion = Motion.MOVEJ
            if self._reg_i(1) != 1:
                self._pending_done = "movej"
        elif cmd == CMD_SET_WATCHDOG:
            self.watchdog_min_frequency = self._reg_d(0)
            self.watchdog_variable = f"input_int_register_{self.reg_offset}"
            self.last_input_time[self.watchdog_variable] = self.time
            self.log("watchdog", f"set on {self.watchdog_variable} at "
                     f"{self.watchdog_min_frequency:g} Hz")
        elif cmd == CMD_SET_TCP:
            self.tcp_offset = vector_to_pose(self._q_from_regs(0))
        elif cmd == CMD_GET_TCP_OFFSET:
            for k, v in enumerate(pose_to_vector(self.tcp_offset)):
                self._out_d(k, v)
        elif cmd in (CMD_GET_FK_DEFAULT, CMD_GET_FK_ARGS):
            q = self.q if cmd == CMD_GET_FK_DEFAULT else self._q_from_regs(0)
            for k, v in enumerate(pose_to_vector(self.tcp_pose(q))):
                self._out_d(k, v)
        elif cmd == CMD_IS_STEADY:
            self._out_i(1, int(float(np.max(np.abs(self.qd))) < 1e-4))
        elif cmd == CMD_SET_PAYLOAD:
            self.payload = self._reg_d(0)
        elif cmd == CMD_ZERO_FT_SENSOR:
            self.ft_offset = self.wrench_base.copy()
        elif cmd == CMD_PROTECTIVE_STOP:
            self.protective_stop("triggerProtectiveStop() by the client")
        elif cmd == CMD_STOP_SCRIPT:
            self.stop_program("stop script command")
            return False
        return True

    # -- joint integration --------------------------------------------------------------
    def _toward(self, qd_des: Array, acceleration: float) -> None:
        vmax = dh.V_MAX
        scale = float(np.max(np.abs(qd_des) / vmax))
        if scale > 1.0:
            qd_des = qd_des / scale
        dv = qd_des - self.qd
        step = acceleration * DT
        n = float(np.max(np.abs(dv)))
        if n > step:
            dv = dv * (step / n)
        self.qdd = dv / DT
        self.qd = self.qd + dv

    def _integrate(self) -> None:
        stopped = self.safety_mode != SAFETY_MODE_NORMAL or not self.program_running
        if stopped and self.motion is not Motion.STOP and self.motion is not Motion.HOLD:
            self._begin_stop(SAFETY_STOP_DECELERATION)
        m = self.motion
        if m is Motion.SERVOJ:
            # A first-order servo with the lookahead time as its time constant.
            tau = max(self._servo_lookahead / 2.0, DT)
            self._toward((self._servo_target - self.q) / tau, SERVO_ACCELERATION)
        elif m is Motion.SERVOL and self._servo_pose is not None:
            self._toward(self._cartesian_rate(self._servo_pose,
                                              max(self._servo_lookahead / 2.0, DT)),
                         SERVO_ACCELERATION)
        elif m is Motion.SPEEDJ:
            self._toward(self._speed_target, self._acceleration)
        elif m is Motion.SPEEDL:
            J = self._jacobian_tcp(self.q)
            qd_l = np.asarray(np.linalg.solve(J.T @ J + 1e-6 * np.eye(6),
                                              J.T @ self._speed_target), dtype=np.float64)
            self._toward(qd_l, self._acceleration * 4.0)
        elif m is Motion.MOVEJ:
            err = self._move_target - self.q
            dist = float(np.max(np.abs(err)))
            if dist < 1e-5 and float(np.max(np.abs(self.qd))) < 1e-3:
                self.qd[:] = 0.0
                self.motion = Motion.HOLD
                self._finish_pending("movej")
            else:
                speed = min(self._move_speed, math.sqrt(2.0 * self._acceleration * dist))
                qd_j: Array = np.asarray(err * (speed / max(dist, 1e-12)), dtype=np.float64)
                self._toward(qd_j, self._acceleration)
        elif m is Motion.STOP:
            self._toward(np.zeros(dh.NJ), self._stop_deceleration)
            if not np.any(self.qd):
                self.motion = Motion.HOLD
                self._finish_pending("stop")
        else:
            self.qd[:] = 0.0
            self.qdd[:] = 0.0
        q_next = self.q + self.qd * DT
        hit = (q_next < dh.Q_LOWER) | (q_next > dh.Q_UPPER)
        if np.any(hit):
            q_next = np.clip(q_next, dh.Q_LOWER, dh.Q_UPPER)
            self.qd[hit] = 0.0
        self.q = q_next

    def _finish_pending(self, what: str) -> None:
        if self._pending_done == what:
            self._pending_done = None
            self._out_i(0, SCRIPT_DONE)

    def _cartesian_rate(self, target: Pose, tau: float) -> Array:
        current = self.tcp_pose()
        v = (target.translation - current.translation) / tau
        w = current.rotation @ rotation_log(current.rotation.T @ target.rotation) / tau
        J = self._jacobian_tcp(self.q)
        return np.asarray(np.linalg.solve(J.T @ J + 1e-6 * np.eye(6),
                                          J.T @ np.concatenate([v, w])))

    # -- outputs ------------------------------------------------------------------------
    def outputs(self) -> dict[str, object]:
        """Every output variable's current value (taken under the lock)."""
        with self.lock:
            tcp = self.tcp_pose()
            tcp_vec = pose_to_vector(tcp)
            speed = tuple(float(v) for v in self.tcp_speed())
            wrench = tuple(float(v) for v in self.wrench_base - self.ft_offset)
            q = tuple(float(v) for v in self.q)
            qd = tuple(float(v) for v in self.qd)
            qdd = tuple(float(v) for v in self.qdd)
            zeros6 = (0.0,) * 6
            values: dict[str, object] = {
                "timestamp": self.time,
                "target_q": q, "target_qd": qd, "target_qdd": qdd,
                "target_current": zeros6, "target_moment": zeros6,
                "actual_q": q, "actual_qd": qd, "actual_current": zeros6,
                "actual_current_window": zeros6,
                "joint_control_output": zeros6, "actual_TCP_pose": tcp_vec,
                "actual_TCP_speed": speed, "actual_TCP_force": wrench,
                "target_TCP_pose": tcp_vec, "target_TCP_speed": speed,
                "actual_digital_input_bits": 0, "actual_digital_output_bits": 0,
                "joint_temperatures": (30.0,) * 6, "actual_execution_time": 0.2,
                "robot_mode": self.robot_mode, "joint_mode": (253,) * 6,
                "safety_mode": self.safety_mode, "safety_status": self.safety_mode,
                "actual_tool_accelerometer": (0.0, 0.0, 9.81),
                "speed_scaling": 1.0, "target_speed_fraction": 1.0,
                "actual_momentum": 0.0, "actual_main_voltage": 48.0,
                "actual_robot_voltage": 48.0, "actual_robot_current": 1.0,
                "actual_joint_voltage": (48.0,) * 6, "runtime_state": self.runtime_state,
                "elbow_position": (0.0, 0.0, 0.0), "elbow_velocity": (0.0, 0.0, 0.0),
                "robot_status_bits": self.robot_status_bits,
                "safety_status_bits": self.safety_status_bits,
                "analog_io_types": 0, "standard_analog_input0": 0.0,
                "standard_analog_input1": 0.0, "standard_analog_output0": 0.0,
                "standard_analog_output1": 0.0, "io_current": 0.0,
                "euromap67_input_bits": 0, "euromap67_output_bits": 0,
                "tool_mode": 0, "tool_analog_input_types": 0, "tool_analog_input0": 0.0,
                "tool_analog_input1": 0.0, "tool_output_voltage": 0,
                "tool_output_current": 0.0, "tool_temperature": 30.0,
                "tcp_force_scalar": float(np.linalg.norm(wrench[:3])),
                "output_bit_registers0_to_31": 0, "output_bit_registers32_to_63": 0,
                "payload": self.payload, "payload_cog": (0.0, 0.0, 0.0),
                "payload_inertia": zeros6, "script_control_line": 0,
                "ft_raw_wrench": wrench, "tool_output_mode": 0,
                "tool_digital_output0_mode": 0, "tool_digital_output1_mode": 0,
            }
            for i in range(48):
                values[f"output_int_register_{i}"] = self.regs.out_int[i]
                values[f"output_double_register_{i}"] = self.regs.out_double[i]
                values[f"input_int_register_{i}"] = self.regs.in_int[i]
                values[f"input_double_register_{i}"] = self.regs.in_double[i]
            return values
