"""The UR5e DH table, joint limits and link inertias: the one source for every model."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

Array = npt.NDArray[np.float64]

# Source: Universal Robots UR5e DH / dynamics table ("DH parameters for calculations
# of kinematics and dynamics", universal-robots.com): standard (distal) DH convention,
# link i transform A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i), joint i rotating about
# z_{i-1}. Frame 0 is the robot's base frame as used by the UR controller; frame 6 is the
# tool flange (`tool0`, z out of the flange).

JOINT_NAMES: tuple[str, ...] = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
"""Joint names (UR / ROS convention), base to flange."""

LINK_NAMES: tuple[str, ...] = (
    "shoulder_link",
    "upper_arm_link",
    "forearm_link",
    "wrist_1_link",
    "wrist_2_link",
    "wrist_3_link",
)
"""Name of the link moved by each joint; link i's frame is DH frame i."""

NJ = 6
"""Number of joints."""

D: Array = np.array([0.1625, 0.0, 0.0, 0.1333, 0.0997, 0.0996])
"""DH offsets d_i along z_{i-1} [m]."""

A: Array = np.array([0.0, -0.425, -0.3922, 0.0, 0.0, 0.0])
"""DH lengths a_i along x_i [m]."""

ALPHA: Array = np.array([np.pi / 2, 0.0, 0.0, np.pi / 2, -np.pi / 2, 0.0])
"""DH twists alpha_i about x_i [rad]."""

# Joint limits. Position: every UR5e joint turns +-360 deg; the elbow is limited to
# +-180 deg as in UR's own ROS description because the forearm hits the upper arm
# beyond that. Velocity: 180 deg/s on every joint. Effort: 150 N*m on the size-3
# joints (base, shoulder, elbow), 28 N*m on the size-1 wrist joints.
Q_LOWER: Array = np.array([-2 * np.pi, -2 * np.pi, -np.pi, -2 * np.pi, -2 * np.pi, -2 * np.pi])
"""Lower joint position limits [rad]."""

Q_UPPER: Array = -Q_LOWER
"""Upper joint position limits [rad]."""

V_MAX: Array = np.full(NJ, np.pi)
"""Joint speed limits [rad/s]."""

EFFORT_MAX: Array = np.array([150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
"""Joint torque limits [N*m]."""

# Dynamics (same UR table): link masses [kg] and centres of mass in DH frame i [m].
MASS: Array = np.array([3.761, 8.058, 2.846, 1.37, 1.3, 0.365])
"""Link masses [kg]."""

COM: Array = np.array([
    [0.0, -0.02561, 0.00193],
    [0.2125, 0.0, 0.11336],
    [0.15, 0.0, 0.0265],
    [0.0, -0.0018, 0.01634],
    [0.0, 0.0018, 0.01634],
    [0.0, 0.0, -0.001159],
])
"""Centre of mass of link i in DH frame i [m]."""

BASE_MASS = 4.0
"""Mass of the fixed base casting [kg] (does not move; only used for rendering/contact)."""

# UR does not publish link inertia tensors. Each link is approximated as a uniform solid
# cylinder of the radius below, with its axis along the link's longest extent in DH frame
# i, about its centre of mass. Lengths are the link's span in the table above.
_CYL_RADIUS: Array = np.array([0.06, 0.054, 0.04, 0.045, 0.045, 0.045])
_CYL_LENGTH: Array = np.array([0.15, 0.425, 0.3922, 0.12, 0.12, 0.05])
_CYL_AXIS: tuple[int, ...] = (1, 0, 0, 1, 1, 2)  # axis index (x=0, y=1, z=2) in frame i


def _cylinder_inertia(mass: float, radius: float, length: float, axis: int) -> Array:
    along = 0.5 * mass * radius**2
    across = mass * (3.0 * radius**2 + length**2) / 12.0
    diag = np.full(3, across)
    diag[axis] = along
    return np.diag(diag)


INERTIA: Array = np.stack([
    _cylinder_inertia(float(MASS[i]), float(_CYL_RADIUS[i]), float(_CYL_LENGTH[i]),
                      _CYL_AXIS[i])
    for i in range(NJ)
])
"""Rotational inertia of link i about its centre of mass, in DH frame i [kg*m^2]."""

ARMATURE: Array = np.array([0.1, 0.1, 0.1, 0.03, 0.03, 0.03])
"""Reflected rotor inertia per joint [kg*m^2] (gearbox; estimate, not from the UR table)."""

DAMPING: Array = np.array([0.5, 0.5, 0.5, 0.1, 0.1, 0.1])
"""Viscous joint friction [N*m*s/rad] (estimate, not from the UR table)."""


@dataclass(frozen=True)
class LinkTransform:
    """The fixed part of DH link i: Tz(d) Tx(a) Rx(alpha), as rotation and translation."""

    rotation: Array
    translation: Array


def link_transform(i: int) -> LinkTransform:
    """Fixed transform from frame i-1 (after joint i's rotation) to frame i.

    Args:
        i: Link index, 0-based (0 is the shoulder link).

    Returns:
        Tz(d_i) Tx(a_i) Rx(alpha_i): translation (a_i, 0, d_i), rotation Rx(alpha_i).
    """
    c, s = np.cos(ALPHA[i]), np.sin(ALPHA[i])
    rot = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return LinkTransform(rotation=rot, translation=np.array([A[i], 0.0, D[i]]))


def dh_forward(q: Array) -> Array:
    """Flange pose in the base frame (T_base_tool0) as a 4x4 matrix, straight from the table.

    Args:
        q: Joint positions [rad], shape (6,).
    """
    t = np.eye(4)
    for i in range(NJ):
        cq, sq = np.cos(q[i]), np.sin(q[i])
        rz = np.array([[cq, -sq, 0.0, 0.0], [sq, cq, 0.0, 0.0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
        lt = link_transform(i)
        m = np.eye(4)
        m[:3, :3] = lt.rotation
        m[:3, 3] = lt.translation
        t = t @ rz @ m
    return t
