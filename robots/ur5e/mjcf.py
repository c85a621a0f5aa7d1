"""MJCF fragments for one UR5e arm, generated from the DH table in `dh.py`.

The body chain follows the DH convention exactly: the body moved by joint i has its frame
at DH frame i-1 (z along joint i's axis), and the child body sits at Tz(d_i) Tx(a_i)
Rx(alpha_i). Body `<prefix>flange` is DH frame 6, identical to Pinocchio's `tool0`.

Servo actuators: one `general` actuator per joint with

    force = kp * ctrl - kp * q - kv * qdot          (gainprm = kp, biasprm = [0, -kp, -kv])

so a joint reference (q_ref, qd_ref) with velocity feed-forward is commanded as
`ctrl = q_ref + (kv / kp) * qd_ref` (`servo_ctrl`), giving
`force = kp * (q_ref - q) + kv * (qd_ref - qdot)`. Gravity is compensated on every arm
body (`gravcomp="1"`) and routed through the actuators (`actuatorgravcomp="true"`), so the
joint torque limit (`actuatorfrcrange`) bounds servo plus gravity torque, as on the robot.

Angles are written in radians: the model the fragments are pasted into must declare
`<compiler angle="radian"/>` (`ArmMjcf.compiler`); MuJoCo's default is degrees.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import numpy.typing as npt

from bt_cable.errors import ConfigurationError
from bt_cable.robots.ur5e import dh

Array = npt.NDArray[np.float64]

KP: Array = np.array([2000.0, 2000.0, 2000.0, 500.0, 500.0, 500.0])
"""Servo position gains [N*m/rad]."""

KV: Array = np.array([100.0, 100.0, 80.0, 20.0, 20.0, 10.0])
"""Servo velocity gains [N*m*s/rad]."""

# Collision capsules per link, in the body frame (DH frame i-1 turned by joint i):
# (from xyz, to xyz, radius [m]). The real links are offset sideways along the joint
# axes (upper arm ~0.138 m, forearm back by ~0.131 m); the capsules follow that.
_SHOULDER_OFFSET = 0.138
_ELBOW_OFFSET = 0.007
_CAPSULES: tuple[tuple[tuple[tuple[float, float, float], tuple[float, float, float], float],
                       ...], ...] = (
    # shoulder_link: drawn as a cylinder (see _SHOULDER_CYLINDER); no capsules.
    (),
    # upper_arm_link: shoulder housing, the tube, elbow housing.
    (((0.0, 0.0, 0.0), (0.0, 0.0, _SHOULDER_OFFSET), 0.06),
     ((-0.03, 0.0, _SHOULDER_OFFSET), (float(dh.A[1]) + 0.03, 0.0, _SHOULDER_OFFSET), 0.054),
     ((float(dh.A[1]), 0.0, _SHOULDER_OFFSET), (float(dh.A[1]), 0.0, _ELBOW_OFFSET), 0.05)),
    # forearm_link: the tube from the elbow to the wrist-1 housing.
    (((-0.03, 0.0, _ELBOW_OFFSET), (float(dh.A[2]) + 0.03, 0.0, _ELBOW_OFFSET), 0.04),),
    # wrist_1_link: from the wrist-1 axis out to the wrist-2 axis.
    (((0.0, 0.0, 0.0), (0.0, 0.0, float(dh.D[3]) - 0.02), 0.045),),
    # wrist_2_link: from the wrist-2 axis out to the wrist-3 axis.
    (((0.0, 0.0, 0.0), (0.0, 0.0, float(dh.D[4]) - 0.02), 0.045),),
    # wrist_3_link: a cylinder (flat end at the flange, nothing sticks out past it).
)
_WRIST3_CYLINDER = (0.0375, float(dh.D[5]))  # radius, length [m] ending at the flange
# The shoulder column: a cylinder clear of the base casting (contacts with a body whose
# parent is welded to the world are not filtered by MuJoCo, so they must not touch).
_BASE_HEIGHT = 0.05
_SHOULDER_CYLINDER = (0.06, _BASE_HEIGHT + 0.005, float(dh.D[0]) + 0.06)  # r, z0, z1 [m]


COMPILER = '<compiler angle="radian"/>'
"""The compiler setting the fragments need: joint ranges are in radians."""


@dataclass(frozen=True)
class ArmMjcf:
    """XML fragments of one arm, to paste into a scene model.

    Attributes:
        prefix: Name prefix of every element of this arm.
        worldbody: The body chain rooted at body `<prefix>base`; paste inside `<worldbody>`
            (or inside any body the arm should ride on).
        actuator: The six servo actuators; paste inside `<actuator>`.
        sensor: Joint position/velocity and wrist force/torque sensors; paste inside
            `<sensor>`.
        default: Default classes this arm needs; paste inside the top-level `<default>`.
            Empty: every attribute is written on its element.
        joint_names: The six joint names, base to flange.
        actuator_names: The six actuator names, in joint order.
        base_body: Name of the root body.
        flange_body: Name of the flange body (frame = Pinocchio `tool0`).
        flange_site: Name of the site at the flange origin carrying the F/T sensors.
        force_sensor: Name of the wrist force sensor [N], in the flange-site frame. MuJoCo
            reports the force the arm (wrist_3_link) applies to the flange subtree (tool
            included). At rest that is minus (tool weight + external force on the tool), so
            the force the environment applies to the tool is `-reading - tool_weight_site`
            (tool bodies without gravcomp; measured: a 1 kg tool hanging along +z_site reads
            Fz = -9.81 N, and pushing the tool along +z with 10 N adds -10 N).
        torque_sensor: Name of the wrist torque sensor [N*m], about the flange-site origin,
            in its frame, same sign convention as the force.
        compiler: The `<compiler>` element the model must carry (angles in radians).
    """

    prefix: str
    worldbody: str
    actuator: str
    sensor: str
    default: str
    joint_names: tuple[str, ...]
    actuator_names: tuple[str, ...]
    base_body: str
    flange_body: str
    flange_site: str
    force_sensor: str
    torque_sensor: str
    compiler: str = COMPILER


def _f(x: float) -> str:
    return repr(float(x))


def _v(xs: Array | tuple[float, ...] | list[float]) -> str:
    return " ".join(_f(x) for x in xs)


def _quat_x(angle: float) -> tuple[float, float, float, float]:
    return (float(np.cos(angle / 2)), float(np.sin(angle / 2)), 0.0, 0.0)


def _inertial(i: int) -> str:
    """Inertial of link i in its body frame (DH frame i-1 turned by joint i)."""
    lt = dh.link_transform(i)
    com = lt.rotation @ dh.COM[i] + lt.translation
    inertia = lt.rotation @ dh.INERTIA[i] @ lt.rotation.T
    full = [inertia[0, 0], inertia[1, 1], inertia[2, 2],
            inertia[0, 1], inertia[0, 2], inertia[1, 2]]
    return f'<inertial pos="{_v(com)}" mass="{_f(dh.MASS[i])}" fullinertia="{_v(full)}"/>'


def _geoms(prefix: str, i: int) -> list[str]:
    style = 'group="2" rgba="0.62 0.64 0.68 1" contype="1" conaffinity="1" condim="3"'
    out = []
    if i == 0:
        r, z0, z1 = _SHOULDER_CYLINDER
        out.append(f'<geom name="{prefix}{dh.LINK_NAMES[i]}_c0" type="cylinder" '
                   f'fromto="0 0 {_f(z0)} 0 0 {_f(z1)}" size="{_f(r)}" mass="0" {style}/>')
    elif i < len(_CAPSULES):
        for k, (a, b, r) in enumerate(_CAPSULES[i]):
            out.append(f'<geom name="{prefix}{dh.LINK_NAMES[i]}_c{k}" type="capsule" '
                       f'fromto="{_v(a)} {_v(b)}" size="{_f(r)}" mass="0" {style}/>')
    else:
        r, length = _WRIST3_CYLINDER
        out.append(f'<geom name="{prefix}{dh.LINK_NAMES[i]}_c0" type="cylinder" '
                   f'fromto="0 0 0 0 0 {_f(length)}" size="{_f(r)}" mass="0" {style}/>')
    return out


def _validate_prefix(prefix: str) -> None:
    if not isinstance(prefix, str) or any(c in prefix for c in ' "<>&\'\t\n'):
        raise ConfigurationError(
            f"arm_mjcf: prefix must be a string without spaces, quotes or XML markup, "
            f"got {prefix!r}")


def _as_floats(value: object, n: int, what: str) -> Array:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError) as exc:
        raise ConfigurationError(f"arm_mjcf: {what} must be {n} numbers, got {value!r}") from exc
    if arr.shape != (n,) or not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"arm_mjcf: {what} must be {n} finite numbers, got {value!r}")
    return arr


def arm_mjcf(prefix: str, *, base_pos: tuple[float, float, float] = (0.0, 0.0, 0.0),
             base_quat: tuple[float, float, float, float] = (1.0, 0.0, 0.0, 0.0),
             tool_xml: str = "") -> ArmMjcf:
    """Generate the MJCF fragments of one UR5e arm.

    Args:
        prefix: Prefix of every name (e.g. "left_"); joints are `<prefix>shoulder_pan_joint`
            ... `<prefix>wrist_3_joint`.
        base_pos: Position of the arm base (DH frame 0, the UR controller's base frame) in
            the parent frame [m].
        base_quat: Orientation of the arm base in the parent frame (w, x, y, z).
        tool_xml: XML pasted inside the flange body (frame: z out of the flange).

    Returns:
        The fragments and the names of the arm's elements.

    Raises:
        ConfigurationError: If the prefix or the base pose is malformed.
    """
    _validate_prefix(prefix)
    pos = _as_floats(base_pos, 3, "base_pos")
    quat = _as_floats(base_quat, 4, "base_quat")
    if np.linalg.norm(quat) < 1e-9:
        raise ConfigurationError(f"arm_mjcf: base_quat must be non-zero, got {base_quat!r}")
    quat = quat / np.linalg.norm(quat)

    joint_names = tuple(prefix + j for j in dh.JOINT_NAMES)
    actuator_names = tuple(prefix + j.removesuffix("_joint") for j in dh.JOINT_NAMES)

    lines = [f'<body name="{prefix}base" pos="{_v(pos)}" quat="{_v(quat)}">',
             f'<inertial pos="0 0 0.03" mass="{_f(dh.BASE_MASS)}" '
             'diaginertia="0.0061 0.0061 0.0113"/>',
             f'<geom name="{prefix}base_c0" type="cylinder" '
             f'fromto="0 0 0 0 0 {_f(_BASE_HEIGHT)}" '
             'size="0.075" group="2" rgba="0.62 0.64 0.68 1" contype="1" conaffinity="1" '
             'mass="0"/>']
    depth = 1
    for i in range(dh.NJ):
        if i == 0:
            placement = ""
        else:
            lt = dh.link_transform(i - 1)
            placement = f' pos="{_v(lt.translation)}" quat="{_v(_quat_x(float(dh.ALPHA[i - 1])))}"'
        lines.append(f'<body name="{prefix}{dh.LINK_NAMES[i]}"{placement} gravcomp="1">')
        lines.append(
            f'<joint name="{joint_names[i]}" type="hinge" axis="0 0 1" '
            f'range="{_f(dh.Q_LOWER[i])} {_f(dh.Q_UPPER[i])}" limited="true" '
            f'armature="{_f(dh.ARMATURE[i])}" damping="{_f(dh.DAMPING[i])}" '
            f'actuatorfrcrange="{_f(-dh.EFFORT_MAX[i])} {_f(dh.EFFORT_MAX[i])}" '
            'actuatorfrclimited="true" actuatorgravcomp="true"/>')
        lines.append(_inertial(i))
        lines.extend(_geoms(prefix, i))
        depth += 1
    lt6 = dh.link_transform(dh.NJ - 1)
    lines.append(f'<body name="{prefix}flange" pos="{_v(lt6.translation)}" '
                 f'quat="{_v(_quat_x(float(dh.ALPHA[dh.NJ - 1])))}" gravcomp="1">')
    lines.append(f'<site name="{prefix}flange_site" pos="0 0 0" size="0.01" group="4"/>')
    if tool_xml:
        lines.append(tool_xml)
    lines.append("</body>")
    lines.extend("</body>" for _ in range(depth))
    worldbody = "\n".join(lines)

    act = []
    for i in range(dh.NJ):
        kp, kv = float(KP[i]), float(KV[i])
        margin = kv / kp * float(dh.V_MAX[i]) + 0.1
        act.append(
            f'<general name="{actuator_names[i]}" joint="{joint_names[i]}" gaintype="fixed" '
            f'biastype="affine" gainprm="{_f(kp)}" biasprm="0 {_f(-kp)} {_f(-kv)}" '
            f'ctrllimited="true" ctrlrange="{_f(dh.Q_LOWER[i] - margin)} '
            f'{_f(dh.Q_UPPER[i] + margin)}" forcelimited="true" '
            f'forcerange="{_f(-dh.EFFORT_MAX[i])} {_f(dh.EFFORT_MAX[i])}"/>')
    actuator = "\n".join(act)

    sens = [f'<jointpos name="{j}_pos" joint="{j}"/>' for j in joint_names]
    sens += [f'<jointvel name="{j}_vel" joint="{j}"/>' for j in joint_names]
    sens.append(f'<force name="{prefix}ft_force" site="{prefix}flange_site"/>')
    sens.append(f'<torque name="{prefix}ft_torque" site="{prefix}flange_site"/>')
    sensor = "\n".join(sens)

    return ArmMjcf(prefix=prefix, worldbody=worldbody, actuator=actuator, sensor=sensor,
                   default="", joint_names=joint_names, actuator_names=actuator_names,
                   base_body=f"{prefix}base", flange_body=f"{prefix}flange",
                   flange_site=f"{prefix}flange_site", force_sensor=f"{prefix}ft_force",
                   torque_sensor=f"{prefix}ft_torque")


def arm_spec(arm: ArmMjcf) -> mujoco.MjSpec:
    """One arm as a model of its own, to attach into a scene (`mujoco.MjSpec.attach`).

    Generate it unprefixed at the origin (`arm_mjcf("")`) and let the attachment give the
    prefix and the base pose; tools attach at its flange site.

    Raises:
        ConfigurationError: If MuJoCo rejects the fragments.
    """
    xml = (f'<mujoco model="ur5e">\n{arm.compiler}\n'
           f"<worldbody>\n{arm.worldbody}\n</worldbody>\n"
           + (f"<default>\n{arm.default}\n</default>\n" if arm.default else "")
           + f"<actuator>\n{arm.actuator}\n</actuator>\n"
           f"<sensor>\n{arm.sensor}\n</sensor>\n</mujoco>\n")
    try:
        return mujoco.MjSpec.from_string(xml)
    except ValueError as exc:
        raise ConfigurationError(f"arm_spec: the arm model does not parse: {exc}") from exc


def standalone_mjcf(arms: list[ArmMjcf] | ArmMjcf, *, timestep: float = 0.002,
                    integrator: str = "implicitfast", gravity: bool = True) -> str:
    """A complete MJCF document holding only the given arm(s) (for tests and tools).

    Args:
        arms: One arm or several (with distinct prefixes).
        timestep: Simulation step [s].
        integrator: MuJoCo integrator name.
        gravity: Whether gravity is on (-9.81 m/s^2 along world z).
    """
    arm_list = [arms] if isinstance(arms, ArmMjcf) else list(arms)
    g = "0 0 -9.81" if gravity else "0 0 0"
    defaults = "".join(a.default for a in arm_list)
    return (
        f'<mujoco model="ur5e_standalone">\n{COMPILER}\n'
        f'<option timestep="{_f(timestep)}" integrator="{integrator}" gravity="{g}"/>\n'
        + (f"<default>\n{defaults}\n</default>\n" if defaults else "")
        + "<worldbody>\n" + "\n".join(a.worldbody for a in arm_list) + "\n</worldbody>\n"
        + "<actuator>\n" + "\n".join(a.actuator for a in arm_list) + "\n</actuator>\n"
        + "<sensor>\n" + "\n".join(a.sensor for a in arm_list) + "\n</sensor>\n"
        + "</mujoco>\n")


def servo_ctrl(q_ref: Array, qd_ref: Array | None = None) -> Array:
    """Actuator controls for a joint reference with velocity feed-forward.

    `ctrl = q_ref + (kv / kp) * qd_ref`, so that the servo force becomes
    `kp * (q_ref - q) + kv * (qd_ref - qdot)`.

    Args:
        q_ref: Reference joint positions [rad], shape (6,).
        qd_ref: Reference joint velocities [rad/s], shape (6,); None for zero.

    Returns:
        The six controls, in actuator (joint) order.
    """
    q = np.asarray(q_ref, dtype=float)
    if q.shape != (dh.NJ,):
        raise ConfigurationError(f"servo_ctrl: q_ref must have shape (6,), got {q.shape}")
    if qd_ref is None:
        return q.copy()
    qd = np.asarray(qd_ref, dtype=float)
    if qd.shape != (dh.NJ,):
        raise ConfigurationError(f"servo_ctrl: qd_ref must have shape (6,), got {qd.shape}")
    return q + (KV / KP) * qd
