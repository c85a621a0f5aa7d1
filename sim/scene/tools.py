"""End-effector MJCF: the chopstick tool, the 2F-85-like gripper with a QSFP, the wrist camera.

Each tool is a small MJCF model of its own (`tool_spec`), written in the flange frame (+z
out of the flange), that the scene attaches at the arm's flange site with the arm's name
prefix. Each tool's TCP site has +z along the tool axis; for the gripper the
TCP frame equals the port frame (x right, y down, z into the switch) when the held
transceiver is aligned for insertion.

Chopstick (paper IV-A): two tapered prongs (`PRONG_LENGTH`) each carried by a crank on a
servo hinge; joint equality constraints keep the prongs parallel to the tool axis while
the cranks turn, so the prong separation is the same along their whole length
(`chopstick_separation`). The servo is a position actuator on the first crank's hinge:
`ctrl` is the opening angle [rad].

Gripper: two finger slides coupled by an equality; a position actuator on the fixed
tendon `<prefix>gripper_width` (the finger separation [m]; the 2F-85's actuator, 0..0.085,
with the custom fingers' stroke limited to `FINGER_OPEN_WIDTH`). The customized
fingers (paper VI-A: "customized Robotiq 2F-85") are long and slim: they close along the
tool y axis (port y: up/down) on the module's top and bottom faces near its rear end,
stay narrower than the module along x, and keep the gripper body `FINGER_REACH` behind
the module, so that a module seated in a port between populated neighbours (21.5 mm
pitch, connectors, boots and pull tabs standing about 6-7 cm out of the face) meets
neither the neighbours nor their cables with the fingers or the body; the body sits above
the finger axis (`GRIPPER_BODY_BOTTOM`). The QSFP module is
a rigid child of the gripper body between the pads (release/hand-over is not modelled).
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from bt_cable.sim.scene.switch import XCVR_HEIGHT, XCVR_LENGTH, XCVR_WIDTH
from bt_cable.sim.scene.xmlfmt import num, vec

TOOL_CONTACT = 'contype="1" conaffinity="3"'
"""Tool geoms collide with scenery and arms (bit 1) and with cables (bit 2)."""

PRONG_LENGTH = 0.12
"""Length of each chopstick prong [m]."""
PRONG_RADII = (0.0035, 0.0031, 0.0027, 0.0023, 0.0019, 0.0015)
"""Radii of the prong's sections, root to tip [m]: a 7 mm chopstick tapering linearly to a
3 mm point (paper IV-A: "tapered tips ... slide between densely packed cables"). The point
is as sharp as MuJoCo's contacts resolve: a 3 mm cable (7.5 mm rod edges) passed through
tip sections of 0.75 and 1.25 mm radius without being moved, and was pushed by 1.5 and
2 mm ones (small scene, seed 1003, the P3 Comb; docs/fidelity.md)."""
CRANK_LENGTH = 0.025
"""Crank length: each prong moves sideways by CRANK_LENGTH*sin(angle) [m]."""
PRONG_OFFSET = PRONG_RADII[0]
"""Half the closed prong separation at the root (root axis to tool axis) [m]: closed,
the two prongs touch along their whole length (each section's axis is moved in towards
the tool axis by as much as it is thinner than the root, so the inner faces stay flat
and meet on the tool axis)."""
HINGE_Z = 0.068
"""Height of the servo hinge above the flange [m]."""
CHOPSTICK_TCP_Z = HINGE_Z + CRANK_LENGTH + PRONG_LENGTH
"""TCP (closed prong tips) along the tool axis from the flange [m]."""
MAX_OPENING = float(np.pi / 2)
"""Largest servo opening angle [rad]."""

GRIPPER_STROKE = 0.085
"""Largest finger separation [m] (Robotiq 2F-85)."""
GRIPPER_BODY_Z = 0.1
"""Front face of the gripper body (where the fingers start) above the flange [m]."""
FINGER_REACH = 0.065
"""Distance from the gripper body's front face to the held module's rear end [m]."""
XCVR_HELD_Z = GRIPPER_BODY_Z + FINGER_REACH
"""Rear end of the held QSFP module above the flange [m]."""
PAD_LENGTH = 0.015
"""Length of the module's rear end held between the pads, along the tool axis [m]."""
PAD_THICKNESS = 0.002
"""Finger pad thickness across the module (tool y) [m]."""
FINGER_HALF_WIDTH = 0.007
"""Half the finger width along tool x [m] (narrower than the module)."""
XCVR_FRICTION = 0.3
"""Sliding friction of the held module's metal shell on anything (its geom has contact
priority, so this coefficient wins over the scenery's default 1)."""
FINGER_OPEN_WIDTH = XCVR_HEIGHT + 0.0035
"""Finger separation when open [m]: the custom fingers' stroke ends 1.75 mm off the
module on each side, so that an opening finger stays clear of the neighbour below."""
GRIPPER_BODY_BOTTOM = 0.004
"""Lowest point (largest tool y) of the gripper body [m]: the body is mounted above the
finger axis, so that it passes over the cables that cross in front of the port below
its axis once the module is seated."""
GRIPPER_TCP_Z = XCVR_HELD_Z + XCVR_LENGTH
"""TCP (leading end of the held module) along the tool axis from the flange [m]."""

CAMERA_FOVY_DEG = 58.0
"""Vertical field of view of the wrist camera [deg] (RealSense D405 class, 87 x 58 deg)."""
CAMERA_OFFSET = (0.0, 0.07, 0.06)
"""Camera position in the flange frame [m]: below (tool +y) the gripper, looking along +z.

Below, so that when the camera looks into the port the gripper is above the port axis,
where nothing stands out of the face over a top-row port, and comes down onto the axis
from there (rather than from below, through the bottom row's connectors, tabs and
cables).
"""


@dataclass(frozen=True)
class ToolMjcf:
    """XML fragments and element names of one tool.

    Attributes:
        body: The tool's body tree (the `<worldbody>` of its model).
        actuator: Its `<actuator>` elements.
        equality: Its `<equality>` elements.
        tendon: Its `<tendon>` elements.
        contact: Its `<contact>` elements (pair exclusions).
        tcp_site: Site at the TCP, +z along the tool axis.
        actuator_name: The tool's actuator.
        joint_names: The tool's joints.
        camera: Camera name, or "" if the tool carries none.
    """

    body: str
    actuator: str
    equality: str
    tendon: str
    contact: str
    tcp_site: str
    actuator_name: str
    joint_names: tuple[str, ...]
    camera: str = ""


def chopstick_separation(angle: float) -> float:
    """Distance between the prong root axes at opening `angle` [rad] -> [m].

    The gap between the prongs' inner faces is this less 2 * PRONG_OFFSET, the same all
    along them (0 when closed).
    """
    return 2.0 * PRONG_OFFSET + 2.0 * CRANK_LENGTH * float(np.sin(angle))


def _prong(name: str, rgba: str, inward: float) -> str:
    """One prong's geoms in its body frame (the root axis at x = 0); `inward` is the sign
    of x towards the tool axis."""
    n = len(PRONG_RADII)
    lines = []
    for k, r in enumerate(PRONG_RADII):
        z0 = PRONG_LENGTH * k / n
        z1 = PRONG_LENGTH * (k + 1) / n - (PRONG_RADII[-1] if k == n - 1 else 0.0)
        x = inward * (PRONG_OFFSET - r)
        lines.append(f'<geom name="{name}_g{k}" type="capsule" fromto="{num(x)} 0 {num(z0)} '
                     f'{num(x)} 0 {num(z1)}" size="{num(r)}" rgba="{rgba}" friction="0.3" '
                     f'{TOOL_CONTACT}/>')
    lines.append(f'<site name="{name}_root" pos="0 0 0" size="0.002" group="4"/>')
    lines.append(f'<site name="{name}_tip" pos="0 0 {num(PRONG_LENGTH)}" size="0.002" '
                 'group="4"/>')
    return "\n".join(lines)


def chopstick_mjcf(prefix: str) -> ToolMjcf:
    """The chopstick tool for the arm with name prefix `prefix`."""
    p = prefix
    rgba = "0.15 0.15 0.15 1"
    hinge = f"{p}chopstick_hinge"
    joints = (hinge, f"{p}chopstick_crank_b", f"{p}chopstick_prong_a", f"{p}chopstick_prong_b")
    crank_inertial = ('<inertial pos="0 0 0.0125" mass="0.01" '
                      'diaginertia="6e-7 6e-7 1e-8"/>')
    prong_inertial = ('<inertial pos="0 0 0.05" mass="0.02" '
                      'diaginertia="3e-5 3e-5 2e-7"/>')
    joint_attr = 'type="hinge" axis="0 1 0" armature="0.0005" damping="0.02"'
    body = f"""<body name="{p}chopstick">
<inertial pos="0 0 0.032" mass="0.25" diaginertia="1.2e-4 1.1e-4 6e-5"/>
<geom name="{p}chopstick_housing" type="box" pos="0 0 0.032" size="0.02 0.025 0.032"
 rgba="0.1 0.1 0.12 1" {TOOL_CONTACT}/>
<site name="{p}chopstick_tcp" pos="0 0 {num(CHOPSTICK_TCP_Z)}" size="0.003" group="4"/>
<body name="{p}chopstick_crank_a" pos="{num(PRONG_OFFSET)} 0 {num(HINGE_Z)}">
<joint name="{joints[0]}" {joint_attr} range="0 {num(MAX_OPENING)}"/>
{crank_inertial}
<geom name="{p}chopstick_crank_a_g" type="capsule" fromto="0 0 0 0 0 {num(CRANK_LENGTH)}"
 size="0.003" rgba="0.5 0.5 0.5 1" contype="0" conaffinity="0"/>
<body name="{p}chopstick_prong_a" pos="0 0 {num(CRANK_LENGTH)}">
<joint name="{joints[2]}" {joint_attr} range="{num(-MAX_OPENING)} 0"/>
{prong_inertial}
{_prong(f"{p}chopstick_prong_a", rgba, -1.0)}
</body>
</body>
<body name="{p}chopstick_crank_b" pos="{num(-PRONG_OFFSET)} 0 {num(HINGE_Z)}">
<joint name="{joints[1]}" {joint_attr} range="{num(-MAX_OPENING)} 0"/>
{crank_inertial}
<geom name="{p}chopstick_crank_b_g" type="capsule" fromto="0 0 0 0 0 {num(CRANK_LENGTH)}"
 size="0.003" rgba="0.5 0.5 0.5 1" contype="0" conaffinity="0"/>
<body name="{p}chopstick_prong_b" pos="0 0 {num(CRANK_LENGTH)}">
<joint name="{joints[3]}" {joint_attr} range="0 {num(MAX_OPENING)}"/>
{prong_inertial}
{_prong(f"{p}chopstick_prong_b", rgba, 1.0)}
</body>
</body>
</body>"""
    eq_attr = 'solref="0.008 1"'
    equality = "\n".join([
        f'<joint name="{p}chopstick_mirror" joint1="{joints[1]}" joint2="{hinge}" '
        f'polycoef="0 -1 0 0 0" {eq_attr}/>',
        f'<joint name="{p}chopstick_parallel_a" joint1="{joints[2]}" joint2="{hinge}" '
        f'polycoef="0 -1 0 0 0" {eq_attr}/>',
        f'<joint name="{p}chopstick_parallel_b" joint1="{joints[3]}" joint2="{hinge}" '
        f'polycoef="0 1 0 0 0" {eq_attr}/>',
    ])
    actuator = (f'<position name="{p}chopstick_servo" joint="{hinge}" kp="20" kv="0.4" '
                f'ctrlrange="0 {num(MAX_OPENING)}" forcerange="-4 4"/>')
    contact = (f'<exclude body1="{p}chopstick_prong_a" body2="{p}chopstick_prong_b"/>\n'
               f'<exclude body1="{p}chopstick" body2="{p}chopstick_prong_a"/>\n'
               f'<exclude body1="{p}chopstick" body2="{p}chopstick_prong_b"/>')
    return ToolMjcf(body=body, actuator=actuator, equality=equality, tendon="",
                    contact=contact, tcp_site=f"{p}chopstick_tcp",
                    actuator_name=f"{p}chopstick_servo", joint_names=joints)


def _finger(p: str, side: str, sign: float) -> str:
    """One finger: slides along sign*y; its pad's inner face is at y = sign*q.

    A slim bar from the gripper body's front face to the pad; the pad covers the rear
    `PAD_LENGTH` of the held module.
    """
    name = f"{p}finger_{side}"
    t = PAD_THICKNESS
    bar_half = 0.5 * (XCVR_HELD_Z - GRIPPER_BODY_Z)
    pad_z = XCVR_HELD_Z - GRIPPER_BODY_Z + 0.5 * PAD_LENGTH
    w = FINGER_HALF_WIDTH
    stroke = 0.5 * FINGER_OPEN_WIDTH
    return f"""<body name="{name}" pos="0 0 {num(GRIPPER_BODY_Z)}">
<joint name="{name}_joint" type="slide" axis="0 {num(sign)} 0" range="0 {num(stroke)}"
 armature="0.01" damping="5"/>
<inertial pos="0 {num(sign * 0.5 * t)} {num(bar_half)}" mass="0.05" diaginertia="2e-5 2e-5 1e-6"/>
<geom name="{name}_link" type="box" pos="0 {num(sign * 0.5 * t)} {num(bar_half)}"
 size="{vec([w, 0.5 * t, bar_half])}" rgba="0.2 0.2 0.22 1" {TOOL_CONTACT}/>
<geom name="{name}_pad" type="box" pos="0 {num(sign * 0.5 * t)} {num(pad_z)}"
 size="{vec([w, 0.5 * t, 0.5 * PAD_LENGTH])}" rgba="0.1 0.1 0.1 1" friction="1.0" {TOOL_CONTACT}/>
</body>"""


def gripper_mjcf(prefix: str) -> ToolMjcf:
    """The parallel gripper holding a QSFP module, with the wrist camera."""
    p = prefix
    hx, hy, hz = 0.5 * XCVR_WIDTH, 0.5 * XCVR_HEIGHT, 0.5 * XCVR_LENGTH
    camera = f"{p}wrist_camera"
    cx, cy, cz = CAMERA_OFFSET
    body = f"""<body name="{p}gripper">
<inertial pos="0 0 0.05" mass="0.9" diaginertia="1.5e-3 1.5e-3 8e-4"/>
<geom name="{p}gripper_coupling" type="cylinder" fromto="0 0 0 0 0 0.012" size="0.0375"
 rgba="0.2 0.2 0.22 1" {TOOL_CONTACT}/>
<geom name="{p}gripper_base" type="box"
 pos="0 {num(GRIPPER_BODY_BOTTOM - 0.045)} {num(0.5 * (0.012 + GRIPPER_BODY_Z))}"
 size="0.02 0.045 {num(0.5 * (GRIPPER_BODY_Z - 0.012))}"
 rgba="0.25 0.25 0.28 1" {TOOL_CONTACT}/>
<geom name="{p}camera_housing" type="box" pos="{vec([cx, cy, cz - 0.012])}"
 size="0.021 0.021 0.0115" rgba="0.3 0.3 0.32 1" {TOOL_CONTACT}/>
<camera name="{camera}" pos="{vec(CAMERA_OFFSET)}" xyaxes="1 0 0 0 -1 0"
 fovy="{num(CAMERA_FOVY_DEG)}"/>
<site name="{p}gripper_tcp" pos="0 0 {num(GRIPPER_TCP_Z)}" size="0.003" group="4"/>
{_finger(p, "left", -1.0)}
{_finger(p, "right", 1.0)}
<body name="{p}xcvr" pos="0 0 {num(XCVR_HELD_Z)}">
<inertial pos="0 0 {num(hz)}" mass="0.02" diaginertia="9e-6 9e-6 1e-6"/>
<geom name="{p}xcvr_module" type="box" pos="0 0 {num(hz)}" size="{vec([hx, hy, hz])}"
 rgba="0.72 0.73 0.75 1" priority="1" friction="{num(XCVR_FRICTION)} 0.005 0.0001"
 {TOOL_CONTACT}/>
</body>
</body>"""
    left, right = f"{p}finger_left_joint", f"{p}finger_right_joint"
    tendon = (f'<fixed name="{p}gripper_width">\n<joint joint="{left}" coef="1"/>\n'
              f'<joint joint="{right}" coef="1"/>\n</fixed>')
    equality = (f'<joint name="{p}gripper_mirror" joint1="{left}" joint2="{right}" '
                'polycoef="0 1 0 0 0" solref="0.008 1"/>')
    actuator = (f'<position name="{p}gripper" tendon="{p}gripper_width" kp="2000" kv="40" '
                f'ctrlrange="0 {num(FINGER_OPEN_WIDTH)}" forcerange="-60 60"/>')
    contact = (f'<exclude body1="{p}gripper" body2="{p}finger_left"/>\n'
               f'<exclude body1="{p}gripper" body2="{p}finger_right"/>')
    return ToolMjcf(body=body, actuator=actuator, equality=equality, tendon=tendon,
                    contact=contact, tcp_site=f"{p}gripper_tcp", actuator_name=f"{p}gripper",
                    joint_names=(left, right), camera=camera)


def tool_spec(tool: ToolMjcf) -> mujoco.MjSpec:
    """The tool as a model of its own, to attach at a flange site (`mujoco.MjSpec.attach`).

    Generate the tool unprefixed (`chopstick_mjcf("")`) and give the prefix when
    attaching it.
    """
    def section(tag: str, body: str) -> str:
        return f"<{tag}>\n{body}\n</{tag}>\n" if body else ""

    return mujoco.MjSpec.from_string(
        '<mujoco model="tool">\n<compiler angle="radian"/>\n'
        + section("worldbody", tool.body) + section("tendon", tool.tendon)
        + section("equality", tool.equality) + section("contact", tool.contact)
        + section("actuator", tool.actuator) + "</mujoco>\n")
