"""The simulated cell: config, scene generation (draws + metadata), assembly, build, settling.

Layout (paper Fig. 5): two UR5e on a shared base at the world origin (table top at z = 0),
the chopstick arm on the left (+y) and the gripper arm on the right (-y) as seen facing
the switch; the switch face is `switch_face_center` in front of them (+x), with the rack
posts and the cable bundles at its side. World: +x from the robots towards the switch,
+z up.

Assembly (`assemble`) builds the scene as a `mujoco.MjSpec`: the world, lights, cameras
and the switch from typed element fields; each UR5e (its own model, `arm_spec`) attached
at a frame at its base pose with its name prefix, each tool (`tool_spec`) attached at its
arm's flange site with the same prefix; each cable (a flexcomp model, `cable_spec`)
attached with the prefix `cable`. Every number enters the spec rounded as MJCF text
would carry it (`xmlfmt.rounded`), and elements are added in the order the former text
template had them, so the compiled model is the one the template gave, bit for bit.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field, replace
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e.mjcf import arm_mjcf, arm_spec
from bt_cable.sim.scene.cables import (
    CABLE_PREFIX,
    Bundle,
    CablePhysics,
    CableRoute,
    Discretisation,
    Ranges,
    bend_radii,
    cable_kind,
    cables_spec,
    make_rest_shape_straight,
    route_cables,
)
from bt_cable.sim.scene.errors import SceneBuildError, SceneConfigError
from bt_cable.sim.scene.switch import (
    StaticBox,
    SwitchLayout,
    add_box,
    add_switch,
    add_transceiver,
)
from bt_cable.sim.scene.tools import ToolMjcf, chopstick_mjcf, gripper_mjcf, tool_spec
from bt_cable.sim.scene.xmlfmt import rounded, rounded_vec
from bt_cable.task import (
    N_PORTS,
    PORT_HEIGHT,
    PORT_PITCH_X,
    PORT_PITCH_Y,
    PORT_STATES,
    PORT_WIDTH,
    EnvClass,
    TaskError,
    port_position,
)

Array = npt.NDArray[np.float64]

CHOPSTICK_PREFIX = "chop_"
"""Name prefix of the chopstick arm and its tool."""
GRIPPER_PREFIX = "grip_"
"""Name prefix of the gripper arm, its gripper and camera."""

PRESETS: dict[str, dict[str, Any]] = {
    "small": {"n_cables": 8, "edge_length": 0.03, "port_edge_length": 0.0075,
              "solver": "newton"},
    "default": {"n_cables": 31, "edge_length": 0.02, "port_edge_length": 0.005,
                "solver": "newton"},
}
"""Cable count, rod edge lengths (away from and near the target port's axis, see
`Discretisation`; docs/fidelity.md has the convergence study behind them) and constraint
solver of each preset, both at the 4 ms timestep (5 physics steps per 50 Hz tick). Both
use Newton at 4 ms, the fidelity check's reference (`bt_cable.sim.fidelity`,
`bench/bench_fidelity.py`, docs/benchmarks.md). On the previous scene (routed rest
shape, uniform rods) CG at 4 ms passed that check on 5 of 5 small scenes and 4 of 5
default ones, and every 5 ms configuration failed; on this scene (straight rest shape,
graded rods) CG at 4 ms failed all 5 small scenes (cables flung metres away on 3) and cost
more than Newton, so neither preset uses it. CG stays an option (`solver="cg"`)."""

SOLVERS: dict[str, mujoco.mjtSolver] = {"newton": mujoco.mjtSolver.mjSOL_NEWTON,
                                         "cg": mujoco.mjtSolver.mjSOL_CG}
"""Constraint solver names accepted in SceneConfig, and MuJoCo's."""

_YAW_PI: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)

PARK_QPOS: tuple[float, ...] = (-2.5, -1.6, -2.75, 1.6, 1.5, 0.0)
"""Chopstick arm joints while the cables settle: the tool 31 cm back from the switch face,
12 cm beyond the arm's base on its own side (+y) and 12 cm above the target port's height;
no joint turns more than 0.52 rad on the way to the port, and the tool stays below 0.44 m
[rad].

The park also chooses the arm's configuration at the port, since joint-space goals are
solved from it by differential IK: the shoulder turned so that the wrist_1 link lies on
the arm's own side of its wrist_2 link, away from the port axis. At a bottom-row port the
gripper arm works on the port axis, out to 45 cm before the face; the configuration the
previous park led to put the chopstick arm's wrist_1 on that axis 43.5 cm out and 10 cm
below it, where the gripper arm's wrist passes on its way onto the axis (the collision
check refused that move at 0.4 mm). Now it is 25 cm to the side of the axis
(docs/fidelity.md, "The two arms at the port")."""

EVAL_CAMERA = "clearance_eval"
"""Name of the fixed clearance-evaluation camera."""
EVAL_CAMERA_DISTANCE = 0.15
"""Distance of the evaluation camera before the target port plane [m]: where the trees put
the wrist camera to check clearance (`ViewPort` at 15 cm), so that the trial's measurement
and the tree's own see the cables from the same place (paper VI-A: the clearance is
evaluated with the D405 on the gripper arm)."""
EVAL_CAMERA_FOVY_DEG = 58.0
"""Vertical field of view of the evaluation camera [deg]: the wrist camera's (D405 class,
`bt_cable.sim.scene.tools.CAMERA_FOVY_DEG`)."""

GRIPPER_PARK_QPOS: tuple[float, ...] = (-1.035, -2.2, 2.4, -1.77, -1.5708, 0.0)
"""The gripper arm's park pose: the mirror image, its tool out to its side (-y), so that
neither parked tool is in the other arm's way [rad]."""


@dataclass(frozen=True)
class SceneConfig:
    """Everything that defines a scene besides the random draws.

    Attributes:
        preset: "small" (8 cables, coarse rods, for tests) or "default" (31 cables).
        n_cables: Number of cables, including the target's own when occupied; None takes
            the preset's. At most 31 with an empty target port, 32 with an occupied one.
        segments: Uniform rod edges per cable (>= 3) instead of the preset's graded edge
            lengths; None grades them (`edge_length`, `port_edge_length`).
        edge_length: Rod edge length away from the target port [m]; None: the preset's.
        port_edge_length: Rod edge length within `port_zone_radius` of the target port's
            axis [m]; None: the preset's.
        port_zone_radius: Distance from the target port's axis within which rod edges are
            `port_edge_length` long [m].
        cable_kind: "fibre" (3 mm AOC / MPO) or "dac" (6.5 mm copper); see CABLE_KINDS.
        solver: MuJoCo constraint solver, "newton" or "cg"; None takes the preset's.
        env_class: "structured", "semi_chaotic" or "chaotic" (paper VI-B).
        port_state: "empty" or "occupied" target port.
        target_port: Switch port number of the target, 1..32 (odd: top row, even: bottom
            row). 16, the bottom row's middle: the paper's empty port is "in the middle of
            all the populated ports", and cables, which rest straight and hang under
            gravity, cross a port from the row above it (docs/fidelity.md).
        timestep: Physics step [s].
        bundle_side: "left" or "right" (as seen from the robots).
        with_arms: Include the two UR5e arms with their tools (False: cables and switch
            only, e.g. for cable-only tests).
        switch_face_center: Centre of the port face in the world [m].
        chopstick_base: Chopstick arm base position in the world [m].
        gripper_base: Gripper arm base position in the world [m].
        physics: Cable material; None takes the `cable_kind`'s.
        ranges: Randomization ranges.
    """

    preset: str = "default"
    n_cables: int | None = None
    segments: int | None = None
    edge_length: float | None = None
    port_edge_length: float | None = None
    port_zone_radius: float = 0.04
    cable_kind: str = "fibre"
    solver: str | None = None
    env_class: EnvClass | str = EnvClass.SEMI_CHAOTIC
    port_state: str = "empty"
    target_port: int = 16
    timestep: float = 0.004
    bundle_side: str = "left"
    with_arms: bool = True
    switch_face_center: tuple[float, float, float] = (0.72, 0.0, 0.32)
    chopstick_base: tuple[float, float, float] = (0.0, 0.26, 0.0)
    gripper_base: tuple[float, float, float] = (0.0, -0.26, 0.0)
    physics: CablePhysics | None = None
    ranges: Ranges = field(default_factory=Ranges)

    def resolved(self) -> SceneConfig:
        """A copy with preset values filled in and every field validated.

        Raises:
            SceneConfigError: Naming the field and the values it accepts.
        """
        if self.preset not in PRESETS:
            raise SceneConfigError(
                f"unknown scene preset {self.preset!r} (presets: {', '.join(PRESETS)})")
        try:
            env = EnvClass.parse(self.env_class)
            port_position(self.target_port)
        except TaskError as exc:
            raise SceneConfigError(str(exc)) from exc
        if self.port_state not in PORT_STATES:
            raise SceneConfigError(
                f"port_state must be one of {list(PORT_STATES)}, got {self.port_state!r}")
        preset = PRESETS[self.preset]
        n_cables = preset["n_cables"] if self.n_cables is None else self.n_cables
        edge = preset["edge_length"] if self.edge_length is None else self.edge_length
        port_edge = (preset["port_edge_length"] if self.port_edge_length is None
                     else self.port_edge_length)
        Discretisation(self.segments, edge, port_edge, self.port_zone_radius).validate()
        physics = cable_kind(self.cable_kind) if self.physics is None else self.physics
        physics.validate()
        max_cables = N_PORTS if self.port_state == "occupied" else N_PORTS - 1
        if not isinstance(n_cables, int) or not 1 <= n_cables <= max_cables:
            raise SceneConfigError(
                f"n_cables must be an integer in 1..{max_cables} with the target port "
                f"{self.port_state}, got {n_cables!r}")
        solver = PRESETS[self.preset]["solver"] if self.solver is None else self.solver
        if solver not in SOLVERS:
            raise SceneConfigError(
                f"solver must be one of {sorted(SOLVERS)}, got {solver!r}")
        if not isinstance(self.timestep, int | float) or not 1e-4 <= self.timestep <= 0.01:
            raise SceneConfigError(
                f"timestep must be a number in [0.0001, 0.01] s, got {self.timestep!r}")
        if self.bundle_side not in ("left", "right"):
            raise SceneConfigError(
                f"bundle_side must be 'left' or 'right', got {self.bundle_side!r}")
        for name in ("switch_face_center", "chopstick_base", "gripper_base"):
            v = np.asarray(getattr(self, name), dtype=float)
            if v.shape != (3,) or not np.all(np.isfinite(v)):
                raise SceneConfigError(f"{name} must be 3 finite numbers [m], got "
                                       f"{getattr(self, name)!r}")
        for name in ("attachment_height", "bundle_diameter", "slack"):
            lo, hi = getattr(self.ranges, name)
            if not 0.0 <= lo <= hi:
                raise SceneConfigError(
                    f"ranges.{name} must be (low, high) with 0 <= low <= high, got {(lo, hi)}")
        return replace(self, n_cables=n_cables, edge_length=edge, port_edge_length=port_edge,
                       physics=physics, solver=solver, env_class=env)

    @property
    def discretisation(self) -> Discretisation:
        """How the cables are cut into rod edges (call on a `resolved()` config)."""
        assert self.edge_length is not None and self.port_edge_length is not None
        return Discretisation(self.segments, self.edge_length, self.port_edge_length,
                              self.port_zone_radius)


@dataclass(frozen=True)
class CableInfo:
    """One cable of a generated scene.

    Attributes:
        name: Flex name.
        flex_id: Flex id in the compiled model (the segmentation object id).
        port: Port number it is plugged into.
        is_target: True for the target port's own cable.
        route: Its routed rest shape and randomization values.
    """

    name: str
    flex_id: int
    port: int
    is_target: bool
    route: CableRoute


@dataclass(frozen=True)
class ArmNames:
    """Names the backend needs to drive one arm and its tool.

    Attributes:
        prefix: Name prefix.
        joints: Six arm joint names, base to flange.
        actuators: Six arm servo actuators.
        base_body: Arm base body.
        flange_site: Site carrying the F/T sensors.
        force_sensor: Wrist force sensor.
        torque_sensor: Wrist torque sensor.
        tcp_site: Tool TCP site (+z along the tool axis).
        tool_actuator: Chopstick servo or gripper actuator.
        tool_joints: The tool's joints.
        base_pose_world: T_world_base of the arm.
        park_qpos: Joint positions while parked [rad].
    """

    prefix: str
    joints: tuple[str, ...]
    actuators: tuple[str, ...]
    base_body: str
    flange_site: str
    force_sensor: str
    torque_sensor: str
    tcp_site: str
    tool_actuator: str
    tool_joints: tuple[str, ...]
    base_pose_world: Pose
    park_qpos: tuple[float, ...]


@dataclass(frozen=True)
class SceneSpec:
    """A generated scene: every draw, and everything a backend or evaluator needs to know.

    Plain data (picklable): `assemble` turns it into a `mujoco.MjSpec`, `build` into a
    compiled model.

    Attributes:
        config: The resolved config.
        layout: Switch and port poses.
        target_port: Target port number.
        target_site: Site at the target port opening (the port frame).
        target_pose_world: T_world_port of the target.
        port_width: Opening width [m].
        port_height: Opening height [m].
        occupied_ports: Ports with a transceiver and cable.
        cables: Every cable, in flex-id order.
        target_cable: Name of the target's own cable, or None for an empty port.
        bundles: The zip-tie bundles drawn.
        chopstick: Names of the chopstick arm, or None without arms.
        gripper: Names of the gripper arm, or None without arms.
        camera: Wrist camera name, or None without arms.
        overview_camera: A fixed camera looking at the switch.
        eval_camera: A fixed camera on the target port's axis, for the clearance metric
            before and after a policy (independent of where the robots are).
        debris: Extra static boxes in the switch body (switch frame), e.g. something
            stuck in a cage; none in a generated scene.
    """

    config: SceneConfig
    layout: SwitchLayout
    target_port: int
    target_site: str
    target_pose_world: Pose
    port_width: float
    port_height: float
    occupied_ports: tuple[int, ...]
    cables: tuple[CableInfo, ...]
    target_cable: str | None
    bundles: tuple[Bundle, ...]
    chopstick: ArmNames | None
    gripper: ArmNames | None
    camera: str | None
    overview_camera: str
    eval_camera: str = "clearance_eval"
    debris: tuple[StaticBox, ...] = ()

    @property
    def target_cable_flex_id(self) -> int | None:
        """Flex id of the target's own cable, or None."""
        for c in self.cables:
            if c.is_target:
                return c.flex_id
        return None

    def randomization(self) -> dict[str, Any]:
        """The values drawn for this scene (paper V-A parameters), for logging."""
        return {
            "env_class": EnvClass.parse(self.config.env_class).value,
            "port_state": self.config.port_state,
            "bundles": [{"attachment_height": b.attachment_height,
                         "bundle_diameter": b.drawn_diameter,
                         "bundle_diameter_effective": b.diameter, "slack": b.slack}
                        for b in self.bundles],
            "cables": [{"name": c.name, "port": c.port, "slack": c.route.slack,
                        "length": c.route.length, "stand_off": c.route.stand_off,
                        "bundle": c.route.bundle} for c in self.cables],
        }


def cable_ports(target_port: int, n_cables: int, occupied_target: bool) -> list[int]:
    """The ports carrying cables: those nearest the target (the target first if occupied).

    Distance is measured on the panel (horizontal and vertical pitch); ties go to the lower
    port number, so the choice is deterministic.
    """
    tr, tc = port_position(target_port)

    def dist(n: int) -> tuple[float, int]:
        r, c = port_position(n)
        return (((c - tc) * PORT_PITCH_X) ** 2 + ((r - tr) * PORT_PITCH_Y) ** 2, n)

    others = sorted((n for n in range(1, N_PORTS + 1) if n != target_port), key=dist)
    chosen = ([target_port] if occupied_target else []) + others
    return chosen[:n_cables]


_ARM = arm_mjcf("")
"""The UR5e, unprefixed at the origin: the scene attaches it with a prefix and a pose."""
_TOOLS: dict[str, ToolMjcf] = {CHOPSTICK_PREFIX: chopstick_mjcf(""),
                               GRIPPER_PREFIX: gripper_mjcf("")}
"""The tool of each arm, unprefixed: attached at its arm's flange with the arm's prefix."""


def _arm_names(prefix: str, base: tuple[float, float, float],
               park: tuple[float, ...]) -> ArmNames:
    arm, tool = _ARM, _TOOLS[prefix]
    rot = np.diag([-1.0, -1.0, 1.0])  # yaw pi: the arm's base x points away from the switch

    def p(names: tuple[str, ...]) -> tuple[str, ...]:
        return tuple(prefix + n for n in names)

    return ArmNames(prefix=prefix, joints=p(arm.joint_names), actuators=p(arm.actuator_names),
                    base_body=prefix + arm.base_body, flange_site=prefix + arm.flange_site,
                    force_sensor=prefix + arm.force_sensor,
                    torque_sensor=prefix + arm.torque_sensor,
                    tcp_site=prefix + tool.tcp_site, tool_actuator=prefix + tool.actuator_name,
                    tool_joints=p(tool.joint_names), base_pose_world=Pose(rot, np.array(base)),
                    park_qpos=park)


def generate_scene(config: SceneConfig, rng: np.random.Generator) -> SceneSpec:
    """Generate the MJCF and metadata of one randomized scene.

    Args:
        config: The scene definition; validated here.
        rng: Source of every random draw (same seed, byte-identical XML).

    Returns:
        The scene spec; compile it with `build`.

    Raises:
        SceneConfigError: If the config is invalid.
    """
    if not isinstance(rng, np.random.Generator):
        raise SceneConfigError(
            f"rng must be a numpy.random.Generator, got {type(rng).__name__}")
    cfg = config.resolved()
    assert cfg.n_cables is not None and cfg.physics is not None  # set by resolved()
    env = EnvClass.parse(cfg.env_class)
    occupied_target = cfg.port_state == "occupied"
    layout = SwitchLayout.at(cfg.switch_face_center)
    ports = cable_ports(cfg.target_port, cfg.n_cables, occupied_target)
    routes, bundles = route_cables(layout, ports, env, cfg.discretisation, rng,
                                   side=cfg.bundle_side, physics=cfg.physics,
                                   ranges=cfg.ranges, target_port=cfg.target_port)
    cables = tuple(CableInfo(name=r.name, flex_id=i, port=r.port,
                             is_target=r.port == cfg.target_port, route=r)
                   for i, r in enumerate(routes))

    chop_names = grip_names = None
    camera = None
    if cfg.with_arms:
        chop_names = _arm_names(CHOPSTICK_PREFIX, cfg.chopstick_base, PARK_QPOS)
        grip_names = _arm_names(GRIPPER_PREFIX, cfg.gripper_base, GRIPPER_PARK_QPOS)
        camera = GRIPPER_PREFIX + _TOOLS[GRIPPER_PREFIX].camera

    target_port = layout.port(cfg.target_port)
    return SceneSpec(
        config=cfg, layout=layout, target_port=cfg.target_port,
        target_site=target_port.site, target_pose_world=target_port.pose_world,
        port_width=PORT_WIDTH, port_height=PORT_HEIGHT, occupied_ports=tuple(sorted(ports)),
        cables=cables, target_cable=next((c.name for c in cables if c.is_target), None),
        bundles=tuple(bundles), chopstick=chop_names, gripper=grip_names, camera=camera,
        overview_camera="overview", eval_camera=EVAL_CAMERA)


def _xyaxes(alt: mujoco.MjsOrientation, xyaxes: Array | tuple[float, ...]) -> None:
    alt.type = mujoco.mjtOrientation.mjORIENTATION_XYAXES
    alt.xyaxes = rounded_vec(np.asarray(xyaxes, dtype=float))


def _add_light(world: mujoco.MjsBody, name: str, pos: tuple[float, ...],
               direction: tuple[float, ...], diffuse: float) -> None:
    light = world.add_light()
    light.name = name
    light.pos = list(pos)
    light.dir = list(direction)
    light.type = mujoco.mjtLightType.mjLIGHT_DIRECTIONAL
    light.diffuse = [diffuse] * 3
    light.castshadow = False


def _add_static_geom(world: mujoco.MjsBody, name: str, type_: mujoco.mjtGeom,
                     pos: tuple[float, ...], size: tuple[float, ...],
                     rgba: tuple[float, ...]) -> None:
    geom = world.add_geom()
    geom.name = name
    geom.type = type_
    geom.pos = list(pos)
    geom.size = list(size)
    geom.rgba = list(rgba)
    geom.contype = 1
    geom.conaffinity = 3


def _add_camera(world: mujoco.MjsBody, name: str, pos: Array,
                xyaxes: Array | tuple[float, ...], fovy: float) -> None:
    cam = world.add_camera()
    cam.name = name
    cam.pos = rounded_vec(pos)
    _xyaxes(cam.alt, xyaxes)
    cam.fovy = rounded(fovy)


@functools.cache
def _component(name: str) -> mujoco.MjSpec:
    """The parsed model of the arm ("arm") or of an arm's tool (its prefix); attach a copy
    (an attachment keeps the spec it is given)."""
    return arm_spec(_ARM) if name == "arm" else tool_spec(_TOOLS[name])


def _attach_arm(scene: mujoco.MjSpec, prefix: str, base: tuple[float, float, float]) -> None:
    """Attach a UR5e at a frame at `base` (yaw pi) and its tool at its flange site."""
    frame = scene.worldbody.add_frame()
    frame.pos = list(np.asarray(base, dtype=float))
    frame.quat = list(_YAW_PI)
    scene.attach(_component("arm").copy(), prefix=prefix, frame=frame)
    flange = scene.site(prefix + _ARM.flange_site)
    scene.attach(_component(prefix).copy(), prefix=prefix, site=flange)


@functools.cache
def _static_scene(face_center: tuple[float, float, float]) -> mujoco.MjSpec:
    """What every scene with the switch face at `face_center` shares: the model's name
    and visual settings, the lights, floor and shared base, and the switch with its 32
    empty cages (the same for every draw: assembled once, copied for each scene)."""
    scene = mujoco.MjSpec()
    scene.modelname = "bt_cable_cell"
    scene.compiler.degree = False
    vis = scene.visual
    vis.global_.offwidth, vis.global_.offheight = 1280, 960
    vis.quality.shadowsize, vis.quality.offsamples = 0, 0
    vis.headlight.ambient = [0.35] * 3
    vis.headlight.diffuse = [0.4] * 3
    world = scene.worldbody
    _add_light(world, "key", (0.2, 0.4, 1.6), (0.3, -0.2, -1.0), 0.7)
    _add_light(world, "fill", (-0.4, -0.6, 1.0), (0.6, 0.3, -0.5), 0.35)
    _add_static_geom(world, "floor", mujoco.mjtGeom.mjGEOM_PLANE, (0.0, 0.0, -0.75),
                     (3.0, 3.0, 0.1), (0.5, 0.5, 0.52, 1.0))
    _add_static_geom(world, "shared_base", mujoco.mjtGeom.mjGEOM_BOX, (0.0, 0.0, -0.375),
                     (0.3, 0.55, 0.375), (0.35, 0.36, 0.4, 1.0))
    add_switch(world, SwitchLayout.at(face_center), ())
    return scene


def assemble(spec: SceneSpec) -> mujoco.MjSpec:
    """The MjSpec of a generated scene (a fresh one on every call: edit it, compile it).

    Raises:
        SceneBuildError: If a component model does not parse or attach.
    """
    cfg = spec.config
    assert cfg.physics is not None  # set by resolved()
    scene = _static_scene(tuple(float(x) for x in cfg.switch_face_center)).copy()
    opt = scene.option
    opt.timestep = rounded(cfg.timestep)
    opt.integrator = mujoco.mjtIntegrator.mjINT_DISCRETE
    opt.solver = SOLVERS[str(cfg.solver)]
    opt.tolerance = 1e-6
    opt.gravity = [0.0, 0.0, -9.81]
    world = scene.worldbody
    overview_pos = np.asarray(cfg.switch_face_center) + np.array([-0.55, -0.25, 0.25])
    _add_camera(world, spec.overview_camera, overview_pos, (0.4, -0.92, 0.0, 0.36, 0.16, 0.92),
                45.0)
    # The evaluation camera: fixed on the target port's axis, looking into it, image x
    # along port x and image down along port y (MuJoCo cameras look along their -z, with
    # their y up).
    target = spec.target_pose_world
    eval_pos = target.translated_local([0.0, 0.0, -EVAL_CAMERA_DISTANCE]).translation
    eval_axes = np.concatenate([target.rotation[:, 0], -target.rotation[:, 1]])
    _add_camera(world, spec.eval_camera, eval_pos, eval_axes, EVAL_CAMERA_FOVY_DEG)
    switch = scene.body("switch")
    for n in spec.occupied_ports:
        add_transceiver(switch, spec.layout.port(n), spec.layout)
    for box in spec.debris:
        add_box(switch, box)
    try:
        if cfg.with_arms:
            _attach_arm(scene, CHOPSTICK_PREFIX, cfg.chopstick_base)
            _attach_arm(scene, GRIPPER_PREFIX, cfg.gripper_base)
        if spec.cables:
            scene.attach(cables_spec([c.route for c in spec.cables], cfg.physics,
                                     edge_timeconst=2.0 * cfg.timestep),
                         prefix=CABLE_PREFIX, frame=world.add_frame())
    except ValueError as exc:
        raise SceneBuildError(f"scene assembly failed: {exc}") from exc
    return scene


def compile_scene(spec: SceneSpec) -> mujoco.MjModel:
    """Assemble and compile a scene, as generated (cable rest shapes as routed).

    Raises:
        SceneBuildError: If MuJoCo rejects the scene.
    """
    try:
        return assemble(spec).compile()
    except ValueError as exc:
        raise SceneBuildError(f"generated scene does not compile: {exc}") from exc


def build(spec: SceneSpec) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """Compile a scene and put the arms in their park pose (tools closed).

    Raises:
        SceneBuildError: If MuJoCo rejects the scene or the flex ids differ from the spec.
    """
    model = compile_scene(spec)
    for cable in spec.cables:
        fid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_FLEX, cable.name)
        if fid != cable.flex_id:
            raise SceneBuildError(
                f"cable {cable.name!r} compiled to flex id {fid}, expected {cable.flex_id}")
        assert spec.config.physics is not None  # set by resolved()
        if spec.config.physics.rest_shape == "straight":
            make_rest_shape_straight(model, fid, cable.route.points_world)
    data = mujoco.MjData(model)
    for arm in (spec.chopstick, spec.gripper):
        if arm is None:
            continue
        for joint, actuator, q in zip(arm.joints, arm.actuators, arm.park_qpos, strict=True):
            data.qpos[model.joint(joint).qposadr[0]] = q
            data.ctrl[model.actuator(actuator).id] = q
    if spec.gripper is not None:
        # Close on the held module: the fingers stop at its width.
        data.ctrl[model.actuator(spec.gripper.tool_actuator).id] = 0.0
    mujoco.mj_forward(model, data)
    return model, data


@dataclass(frozen=True)
class SettleReport:
    """What `settle` did.

    Attributes:
        steps: Physics steps taken.
        sim_time: Simulated time [s].
        wall_time: Wall-clock time [s].
        kinetic_energy: Kinetic energy at the start and the end [J].
    """

    steps: int
    sim_time: float
    wall_time: float
    kinetic_energy: tuple[float, float]


def _held_dofs(model: mujoco.MjModel) -> tuple[npt.NDArray[np.int64], npt.NDArray[np.int64]]:
    """qpos/qvel addresses of every arm and tool joint (names with an arm prefix)."""
    qadr, dadr = [], []
    for j in range(model.njnt):
        name = model.joint(j).name
        if name.startswith((CHOPSTICK_PREFIX, GRIPPER_PREFIX)):
            qadr.append(int(model.jnt_qposadr[j]))
            dadr.append(int(model.jnt_dofadr[j]))
    return np.array(qadr, dtype=np.int64), np.array(dadr, dtype=np.int64)


def kinetic_energy(model: mujoco.MjModel, data: mujoco.MjData) -> float:
    """0.5 * qvel^T M qvel [J] (uses the mass matrix of the last forward pass)."""
    mv = np.zeros(model.nv)
    mujoco.mj_mulM(model, data, mv, data.qvel)
    return 0.5 * float(data.qvel @ mv)


RELAX_FACTOR = 0.9
"""Velocity kept per physics step during the first half of settling (dynamic relaxation)."""


def settle(model: mujoco.MjModel, data: mujoco.MjData, duration: float) -> SettleReport:
    """Let the cables come to rest for `duration` [s] with both arms and tools held parked.

    Arm and tool joints are held kinematically at their current positions (restored after
    every step), so the tools cannot disturb the cables while they settle.

    Raises:
        SceneConfigError: If `duration` is negative.
        SceneBuildError: If the physics diverges (non-finite state).
    """
    if not duration >= 0.0:
        raise SceneConfigError(f"settle duration must be >= 0 s, got {duration!r}")
    qadr, dadr = _held_dofs(model)
    hold = data.qpos[qadr].copy()
    mujoco.mj_forward(model, data)
    ke0 = kinetic_energy(model, data)
    steps = round(duration / model.opt.timestep)
    t0 = time.perf_counter()
    # Dynamic relaxation: the cables start in their routes but rest straight, so they
    # push off at once; bleeding off a share of every velocity each step for the first
    # half lets them relax quasi-statically (no flung vertices, no cable passing through
    # another), the second half is free motion and shows they have come to rest.
    relax_steps = steps // 2
    for k in range(steps):
        mujoco.mj_step(model, data)
        data.qpos[qadr] = hold
        data.qvel[dadr] = 0.0
        if k < relax_steps:
            data.qvel *= RELAX_FACTOR
    wall = time.perf_counter() - t0
    mujoco.mj_forward(model, data)
    if not (np.all(np.isfinite(data.qpos)) and np.all(np.isfinite(data.qvel))):
        raise SceneBuildError(f"physics diverged while settling (after {steps} steps)")
    return SettleReport(steps=steps, sim_time=steps * model.opt.timestep, wall_time=wall,
                        kinetic_energy=(ke0, kinetic_energy(model, data)))


@dataclass(frozen=True)
class CableBend:
    """The tightest bend of one cable in a simulated state.

    Attributes:
        cable: The cable.
        tightest: Smallest discrete bend radius over its interior vertices [m].
        tightest_near_port: The same over the vertices within the config's
            `port_zone_radius` of the target port's axis [m], or None if none is.
    """

    cable: CableInfo
    tightest: float
    tightest_near_port: float | None


def cable_bends(spec: SceneSpec, model: mujoco.MjModel, data: mujoco.MjData) -> list[CableBend]:
    """Every cable's tightest bend in `data` (e.g. after `settle`), in flex-id order."""
    port = spec.layout.port(spec.target_port)
    axis_o, axis_d = port.pose_world.translation, port.out_dir_world
    bends = []
    for cable in spec.cables:
        adr, n = model.flex_vertadr[cable.flex_id], model.flex_vertnum[cable.flex_id]
        p = data.flexvert_xpos[adr:adr + n]
        r = bend_radii(p)
        d = p[1:-1] - axis_o
        near = np.linalg.norm(d - np.outer(d @ axis_d, axis_d), axis=1) \
            < spec.config.port_zone_radius
        bends.append(CableBend(cable, float(np.min(r)),
                               float(np.min(r[near])) if near.any() else None))
    return bends
