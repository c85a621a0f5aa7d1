"""The ARISTA 7050QX-32S switch in its rack: 2 x 16 QSFP port recesses and transceivers.

Dimensions (metres). Chassis: 1U (44 mm incl. clearance, 43.6 mm body), 440 mm wide
between the rack ears, 406 mm deep (datasheet 19 x 1.75 x 16 in). QSFP cage opening
18.75 mm x 8.6 mm (SFF-8436 cage aperture class); the QSFP module 18.35 x 8.5 x 72.4 mm,
so a centred module has 0.2 mm of side and 0.05 mm of top/bottom clearance. Each cage
mouth has a 45-degree lead-in chamfer of `LEAD_IN` on all four walls, which guides a
module that arrives within about the chamfer size of the axis.
The 2 x 16 stacked port pitch (21.5 mm horizontal, 13.0 mm vertical between row centres)
is a plausible value for ganged, stacked QSFP cages, not a number read from a datasheet.
The panel's numbers (rows, columns, pitch, opening, depth, lead-in, numbering and the port
frame) are the task's vocabulary, `bt_cable.task.ports`; this module adds the switch to a
`mujoco.MjSpec` (`add_switch`), element by element with typed fields.

Frames:
    switch frame: origin at the centre of the port face; +x into the switch (away from the
        robots), +y to the left as seen from the robots, +z up. Placed in the world by
        translation only (`SwitchLayout.face_center_world`); world axes are the same.
    port frame (site `<port>_site`): origin at the centre of the cage opening; +z into the
        switch (insertion direction), +x to the right as seen from the robots, +y down
        (so that the frame is right-handed; it matches the camera/image convention).

Ports are numbered as on the switch: port 1 top-left, odd ports in the top row (row 0),
even ports in the bottom row (row 1); column 0 is the left-most as seen from the robots.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass, field

import mujoco
import numpy as np
import numpy.typing as npt

from bt_cable.perception.clearance import Box
from bt_cable.robots.pose import Pose
from bt_cable.sim.scene.errors import SceneConfigError
from bt_cable.sim.scene.xmlfmt import rounded, rounded_vec
from bt_cable.task import (
    LEAD_IN,
    N_COLS,
    N_PORTS,
    N_ROWS,
    PORT_DEPTH,
    PORT_HEIGHT,
    PORT_PITCH_X,
    PORT_PITCH_Y,
    PORT_WIDTH,
    port_center_switch,
    port_pose_world,
    port_position,
)

Array = npt.NDArray[np.float64]

CHASSIS_WIDTH = 0.440
"""Chassis width between the rack ears [m]."""
CHASSIS_HEIGHT = 0.0436
"""Chassis height (1U) [m]."""
CHASSIS_DEPTH = 0.406
"""Chassis depth [m]."""

XCVR_WIDTH = 0.01835
"""QSFP module width [m]."""
XCVR_HEIGHT = 0.0085
"""QSFP module height [m]."""
XCVR_LENGTH = 0.0724
"""QSFP module length [m]."""
XCVR_PROTRUSION = XCVR_LENGTH - PORT_DEPTH
"""Length of a seated module outside the face [m]."""
CONNECTOR_LENGTH = 0.025
"""MPO connector housing length in front of the module [m]."""
BOOT_LENGTH = 0.015
"""Strain-relief boot length in front of the connector [m]."""
CABLE_START_OFFSET = XCVR_PROTRUSION + CONNECTOR_LENGTH + BOOT_LENGTH + 0.002
"""Distance from the face to where the cable starts (2 mm clear of the boot), along -z [m]."""
PULL_TAB_LENGTH = 0.050
"""Pull tab length in front of the module [m]."""
_CONNECTOR_HALF = (0.006, 0.0035)
"""Half width and half height of the MPO connector housing [m]."""
_BOOT_RADIUS = 0.0026
"""Strain-relief boot radius [m]."""
_TAB_HALF = (0.004, 0.0004)
"""Half width and half thickness of the pull tab [m]."""

RACK_POST_WIDTH = 0.020
"""Rack post width (along switch y) [m]."""
RACK_POST_INNER = 0.226
"""Distance from the switch centre line to the inner face of each rack post [m]."""
RACK_POST_DEPTH = 0.045
"""Rack post depth behind the face (along switch x) [m]."""
RACK_POST_SPAN = (-0.75, 0.85)
"""Vertical extent of the rack posts relative to the face centre [m]."""

# Contact bits shared by every scene element: static scenery (1), cables (2).
# Arm and tool geoms use contype=1/conaffinity=1 like the arm model.
STATIC_CONTYPE = 1
"""contype of static scenery (bit 1)."""
STATIC_CONAFFINITY = 3
"""conaffinity of static scenery: collides with arms/tools (1) and cables (2)."""

@dataclass(frozen=True)
class Port:
    """One QSFP port.

    Attributes:
        number: Port number on the switch (1..32).
        row: 0 for the top row, 1 for the bottom row.
        col: Column 0..15, left to right as seen from the robots.
        name: Element name stem, e.g. "port15".
        site: Name of the site at the opening centre (the port frame).
        pose_world: T_world_port.
    """

    number: int
    row: int
    col: int
    name: str
    site: str
    pose_world: Pose

    @property
    def cable_start_world(self) -> Array:
        """Where an attached cable leaves the boot, in the world frame [m]."""
        return self.pose_world.apply(np.array([0.0, 0.0, -CABLE_START_OFFSET]))

    @property
    def out_dir_world(self) -> Array:
        """Unit vector out of the port (port -z) in the world frame."""
        return -self.pose_world.rotation[:, 2]

    @property
    def transceiver_body(self) -> str:
        """Name of the body of a transceiver seated in this port."""
        return f"{self.name}_xcvr"


@dataclass(frozen=True)
class SwitchLayout:
    """Where the switch sits and where its ports are.

    Attributes:
        face_center_world: Centre of the port face in the world frame [m].
        ports: The 32 ports, indexed by `number - 1`.
    """

    face_center_world: Array
    ports: tuple[Port, ...] = field(default=())

    @staticmethod
    def at(face_center_world: Array | tuple[float, float, float]) -> SwitchLayout:
        """The layout of a switch whose face centre is at `face_center_world` [m]."""
        c = np.asarray(face_center_world, dtype=float).reshape(3)
        ports = []
        for number in range(1, N_PORTS + 1):
            row, col = port_position(number)
            pose = port_pose_world(c, number)
            ports.append(Port(number=number, row=row, col=col, name=f"port{number:02d}",
                              site=f"port{number:02d}_site", pose_world=pose))
        return SwitchLayout(face_center_world=c, ports=tuple(ports))

    def port(self, number: int) -> Port:
        """The port with switch number `number` (1..32)."""
        port_position(number)
        return self.ports[int(number) - 1]

    @property
    def post_center_y(self) -> float:
        """|y| of the rack post centres in the switch frame [m]."""
        return RACK_POST_INNER + 0.5 * RACK_POST_WIDTH


Rgba = tuple[float, float, float, float]


@dataclass(frozen=True)
class StaticBox:
    """A static box geom: scenery, e.g. the cage walls.

    Attributes:
        name: Geom name.
        center: Centre in its body's frame [m].
        half: Half sizes [m].
        rgba: Colour.
        quat: Orientation in its body's frame (w, x, y, z), or None for the body's axes.
    """

    name: str
    center: Array
    half: Array
    rgba: Rgba
    quat: tuple[float, float, float, float] | None = None


def _static_geom(body: mujoco.MjsBody, name: str, type_: mujoco.mjtGeom, rgba: Rgba,
                 size: Array | list[float]) -> mujoco.MjsGeom:
    geom = body.add_geom()
    geom.name = name
    geom.type = type_
    geom.size[: len(size)] = rounded_vec(size)
    geom.rgba = list(rgba)
    geom.contype = STATIC_CONTYPE
    geom.conaffinity = STATIC_CONAFFINITY
    return geom


def add_box(body: mujoco.MjsBody, box: StaticBox) -> mujoco.MjsGeom:
    """Add the static box `box` to `body` (sizes rounded like all scene numbers)."""
    geom = _static_geom(body, box.name, mujoco.mjtGeom.mjGEOM_BOX, box.rgba, box.half)
    geom.pos = rounded_vec(box.center)
    if box.quat is not None:
        geom.quat = rounded_vec(np.array(box.quat))
    return geom


def _box(name: str, center: Array, half: Array, rgba: Rgba,
         quat: tuple[float, float, float, float] | None = None) -> StaticBox:
    return StaticBox(name, np.asarray(center, dtype=float), np.asarray(half, dtype=float),
                     rgba, quat)


_CHASSIS_RGBA: Rgba = (0.16, 0.17, 0.18, 1.0)
_CAGE_RGBA: Rgba = (0.55, 0.56, 0.58, 1.0)
_RACK_RGBA: Rgba = (0.08, 0.08, 0.09, 1.0)
_XCVR_RGBA: Rgba = (0.72, 0.73, 0.75, 1.0)
_CONNECTOR_RGBA: Rgba = (0.25, 0.45, 0.75, 1.0)
_TAB_RGBA: Rgba = (0.85, 0.55, 0.15, 1.0)
_PORT_SITE_RGBA: Rgba = (1.0, 0.0, 0.0, 1.0)
_PORT_XYAXES = (0.0, -1.0, 0.0, 0.0, 0.0, -1.0)
"""Port frame axes (x, y) in the switch frame: x right and y down as seen from the robots."""


_Q45_Z = (0.9238795325112867, 0.0, 0.0, 0.3826834323650898)
"""Quaternion of a 45-degree turn about the switch z axis."""
_Q45_Y = (0.9238795325112867, 0.0, 0.3826834323650898, 0.0)
"""Quaternion of a 45-degree turn about the switch y axis."""


def _port_geoms(port: Port) -> list[StaticBox]:
    """The cage: four thin walls around the opening with a lead-in chamfer, switch frame.

    Each wall is a box from `LEAD_IN` behind the face to the end stop, a box filling the
    wall's outer part in front of it, and a square prism turned 45 degrees whose face
    is the chamfer: from the face plane `LEAD_IN` outside the opening to the wall's
    inner face `LEAD_IN` deep. The prism stays inside the wall (it never stands out of
    the face or into the opening).
    """
    c = port_center_switch(port.row, port.col)
    t_side = 0.5 * (PORT_PITCH_X - PORT_WIDTH)
    t_tb = 0.5 * (PORT_PITCH_Y - PORT_HEIGHT)
    e = LEAD_IN
    hx = 0.5 * (PORT_DEPTH - e)
    xc = e + hx
    w, h = PORT_WIDTH, PORT_HEIGHT
    half_tb_span = 0.5 * w + t_side
    walls = {
        "top": (np.array([xc, 0.0, 0.5 * h + 0.5 * t_tb]),
                np.array([hx, half_tb_span, 0.5 * t_tb])),
        "bottom": (np.array([xc, 0.0, -0.5 * h - 0.5 * t_tb]),
                   np.array([hx, half_tb_span, 0.5 * t_tb])),
        "left": (np.array([xc, 0.5 * w + 0.5 * t_side, 0.0]),
                 np.array([hx, 0.5 * t_side, 0.5 * h])),
        "right": (np.array([xc, -0.5 * w - 0.5 * t_side, 0.0]),
                  np.array([hx, 0.5 * t_side, 0.5 * h])),
    }
    out = [_box(f"{port.name}_wall_{k}", c + off, half, _CAGE_RGBA)
           for k, (off, half) in walls.items()]
    he = 0.5 * e
    r = e / np.sqrt(2.0)  # half side of the chamfer prism
    front = {  # the wall's outer part in front of the main box: beyond the chamfer
        "top": (np.array([he, 0.0, 0.5 * h + 0.5 * (e + t_tb)]),
                np.array([he, half_tb_span, 0.5 * (t_tb - e)])),
        "bottom": (np.array([he, 0.0, -0.5 * h - 0.5 * (e + t_tb)]),
                   np.array([he, half_tb_span, 0.5 * (t_tb - e)])),
        "left": (np.array([he, 0.5 * w + 0.5 * (e + t_side), 0.0]),
                 np.array([he, 0.5 * (t_side - e), 0.5 * h])),
        "right": (np.array([he, -0.5 * w - 0.5 * (e + t_side), 0.0]),
                  np.array([he, 0.5 * (t_side - e), 0.5 * h])),
    }
    out += [_box(f"{port.name}_wall_{k}_front", c + off, half, _CAGE_RGBA)
            for k, (off, half) in front.items()]
    chamfers = {
        "top": (np.array([e, 0.0, 0.5 * h + e]), np.array([r, 0.5 * w, r]), _Q45_Y),
        "bottom": (np.array([e, 0.0, -0.5 * h - e]), np.array([r, 0.5 * w, r]), _Q45_Y),
        "left": (np.array([e, 0.5 * w + e, 0.0]), np.array([r, r, 0.5 * h]), _Q45_Z),
        "right": (np.array([e, -0.5 * w - e, 0.0]), np.array([r, r, 0.5 * h]), _Q45_Z),
    }
    out += [_box(f"{port.name}_lead_in_{k}", c + off, half, _CAGE_RGBA, q)
            for k, (off, half, q) in chamfers.items()]
    return out


def _chassis_geoms() -> list[StaticBox]:
    hw, hh = 0.5 * CHASSIS_WIDTH, 0.5 * CHASSIS_HEIGHT
    ay = 0.5 * N_COLS * PORT_PITCH_X
    az = 0.5 * N_ROWS * PORT_PITCH_Y
    hx = 0.5 * PORT_DEPTH
    out = [
        _box("switch_body", np.array([PORT_DEPTH + 0.5 * (CHASSIS_DEPTH - PORT_DEPTH), 0, 0]),
             np.array([0.5 * (CHASSIS_DEPTH - PORT_DEPTH), hw, hh]), _CHASSIS_RGBA),
        _box("switch_face_top", np.array([hx, 0, 0.5 * (hh + az)]),
             np.array([hx, hw, 0.5 * (hh - az)]), _CHASSIS_RGBA),
        _box("switch_face_bottom", np.array([hx, 0, -0.5 * (hh + az)]),
             np.array([hx, hw, 0.5 * (hh - az)]), _CHASSIS_RGBA),
        _box("switch_face_left", np.array([hx, 0.5 * (hw + ay), 0]),
             np.array([hx, 0.5 * (hw - ay), az]), _CHASSIS_RGBA),
        _box("switch_face_right", np.array([hx, -0.5 * (hw + ay), 0]),
             np.array([hx, 0.5 * (hw - ay), az]), _CHASSIS_RGBA),
    ]
    return out


def _rack_geoms(layout: SwitchLayout) -> list[StaticBox]:
    z0, z1 = RACK_POST_SPAN
    out = []
    for side, sign in (("left", 1.0), ("right", -1.0)):
        center = np.array([0.5 * RACK_POST_DEPTH + 0.003, sign * layout.post_center_y,
                           0.5 * (z0 + z1)])
        half = np.array([0.5 * RACK_POST_DEPTH, 0.5 * RACK_POST_WIDTH, 0.5 * (z1 - z0)])
        out.append(_box(f"rack_post_{side}", center, half, _RACK_RGBA))
        ear = np.array([0.0015, sign * (0.5 * CHASSIS_WIDTH + 0.5 * (RACK_POST_INNER + 0.02
                                                                  - 0.5 * CHASSIS_WIDTH)), 0])
        ear_half = np.array([0.0015, 0.5 * (RACK_POST_INNER + 0.02 - 0.5 * CHASSIS_WIDTH),
                             0.5 * CHASSIS_HEIGHT])
        out.append(_box(f"switch_ear_{side}", ear, ear_half, _CHASSIS_RGBA))
    return out


def add_transceiver(switch: mujoco.MjsBody, port: Port,
                    layout: SwitchLayout) -> mujoco.MjsBody:
    """Add a seated transceiver with MPO connector, boot and pull tab (a static body) to
    the switch body.

    The body frame is the port frame; the cable leaves the boot at port z
    `-CABLE_START_OFFSET`.
    """
    rel = port.pose_world.translation - layout.face_center_world
    z_front = -XCVR_PROTRUSION
    z_conn = z_front - CONNECTOR_LENGTH
    z_boot = z_conn - BOOT_LENGTH
    body = switch.add_body()
    body.name = port.transceiver_body
    body.pos = rounded_vec(rel)
    _set_xyaxes(body.alt, _PORT_XYAXES)
    add_box(body, _box(f"{port.name}_xcvr_module",
                       np.array([0.0, 0.0, 0.5 * (z_front + PORT_DEPTH)]),
                       np.array([0.5 * XCVR_WIDTH, 0.5 * XCVR_HEIGHT, 0.5 * XCVR_LENGTH]),
                       _XCVR_RGBA))
    add_box(body, _box(f"{port.name}_xcvr_connector",
                       np.array([0.0, 0.0, 0.5 * (z_front + z_conn)]),
                       np.array([*_CONNECTOR_HALF, 0.5 * CONNECTOR_LENGTH]), _CONNECTOR_RGBA))
    boot = _static_geom(body, f"{port.name}_xcvr_boot", mujoco.mjtGeom.mjGEOM_CYLINDER,
                        _CONNECTOR_RGBA, [_BOOT_RADIUS])
    boot.fromto = rounded_vec([0.0, 0.0, z_conn, 0.0, 0.0, z_boot])
    add_box(body, _box(f"{port.name}_xcvr_tab",
                       np.array([0.0, 0.5 * XCVR_HEIGHT - _TAB_HALF[1],
                                 z_front - 0.5 * PULL_TAB_LENGTH]),
                       np.array([*_TAB_HALF, 0.5 * PULL_TAB_LENGTH]), _TAB_RGBA))
    return body


def _set_xyaxes(alt: mujoco.MjsOrientation, xyaxes: tuple[float, ...]) -> None:
    alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    alt.xyaxes = list(xyaxes)


def attached_plug_boxes(straight_cable: float, margin: float = 0.001) -> tuple[Box, ...]:
    """Where a seated transceiver and the start of its cable are, as boxes in the port frame.

    The module outside the face, the MPO connector, the pull tab, and the boot followed
    by `straight_cable` [m] of cable leaving straight along the port axis (port -z),
    each grown by `margin` [m] on every side: the geometry of `add_transceiver`, for a
    camera that must not count the port's own plug and cable as occlusion.
    """
    if not (0.0 <= straight_cable <= 0.5 and 0.0 <= margin <= 0.02):
        raise SceneConfigError(f"attached plug: straight_cable must be in [0, 0.5] m and "
                               f"margin in [0, 0.02] m, got {straight_cable}, {margin}")
    z_front = -XCVR_PROTRUSION
    z_conn = z_front - CONNECTOR_LENGTH
    z_cable = z_conn - BOOT_LENGTH - straight_cable
    r = _BOOT_RADIUS

    def box(hx: float, hy: float, z0: float, z1: float, y0: float = 0.0) -> Box:
        m = margin
        return Box((-hx - m, y0 - hy - m, z0 - m), (hx + m, y0 + hy + m, z1 + m))

    return (box(0.5 * XCVR_WIDTH, 0.5 * XCVR_HEIGHT, z_front, 0.0),
            box(_CONNECTOR_HALF[0], _CONNECTOR_HALF[1], z_conn, z_front),
            box(_TAB_HALF[0], _TAB_HALF[1], z_front - PULL_TAB_LENGTH, z_front,
                y0=0.5 * XCVR_HEIGHT - _TAB_HALF[1]),
            box(r, r, z_cable, z_conn))


def add_switch(world: mujoco.MjsBody, layout: SwitchLayout,
               occupied: Collection[int]) -> mujoco.MjsBody:
    """Add the switch body: rack posts, chassis, port recesses, port sites, transceivers.

    Args:
        world: The body the switch is placed in (the world body: the switch frame is
            placed by translation only).
        layout: Where the switch is.
        occupied: Port numbers with a seated transceiver.

    Returns:
        The switch body (frame: the switch frame).
    """
    for n in occupied:
        port_position(n)
    switch = world.add_body()
    switch.name = "switch"
    switch.pos = rounded_vec(layout.face_center_world)
    for box in _chassis_geoms() + _rack_geoms(layout):
        add_box(switch, box)
    for port in layout.ports:
        for box in _port_geoms(port):
            add_box(switch, box)
        site = switch.add_site()
        site.name = port.site
        site.pos = rounded_vec(port_center_switch(port.row, port.col))
        _set_xyaxes(site.alt, _PORT_XYAXES)
        site.size[0] = rounded(0.002)
        site.group = 4
        site.rgba = list(_PORT_SITE_RGBA)
    for n in sorted(set(occupied)):
        add_transceiver(switch, layout.port(n), layout)
    return switch


def switch_spec(layout: SwitchLayout, occupied: Collection[int]) -> mujoco.MjSpec:
    """A model holding only the switch of `layout` (e.g. to check the panel on its own)."""
    spec = mujoco.MjSpec()
    add_switch(spec.worldbody, layout, occupied)
    return spec
