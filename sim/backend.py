"""The MuJoCo backend: a randomized cable scene behind the robot abstraction."""

from __future__ import annotations

import dataclasses
import logging
import time
from dataclasses import dataclass, field
from typing import Any

import mujoco
import numpy as np
import numpy.typing as npt

from bt_cable.backends import BackendOptions
from bt_cable.errors import BackendError, BtCableError, ConfigurationError
from bt_cable.perception.clearance import clearance_region_mask, occlusion_fraction
from bt_cable.robots.collision import PredictedCollision
from bt_cable.robots.interface import (
    Arm,
    CameraFrame,
    Cell,
    ClearanceMeasurement,
    ClearanceProbe,
    Fault,
    FaultKind,
    PortInfo,
)
from bt_cable.robots.pose import Pose
from bt_cable.sim.arm import SimArm
from bt_cable.sim.collision_geometry import SimMoveChecker, configured_cell_geometry
from bt_cable.sim.devices import SimCamera, SimChopstick, SimClock, SimGripper
from bt_cable.sim.scene.cell import SceneConfig, SceneSpec, build, generate_scene, settle
from bt_cable.sim.scene.switch import XCVR_HEIGHT
from bt_cable.task import check_env_class, check_port_state

log = logging.getLogger(__name__)

#: A joint speed above this [rad/s or m/s] means the physics has diverged. Light cable
#: twist DOFs can spin at a few thousand rad/s after settling and damp out harmlessly,
#: so the bound sits well above that (MuJoCo itself flags 1e10).
DIVERGENCE_SPEED = 1.0e5

#: A cable edge longer than this multiple of its rest length means the physics has
#: failed, even where no speed is extreme: an optical cable's strength member keeps its
#: elongation below 1 % at its rated pulling load, and MuJoCo keeps edge lengths with a
#: soft constraint that gives a few percent under the tools' forces (up to 6 % measured
#: on development scenes). A rod stretched by a quarter is no longer a cable: it had
#: stretched 40-50 % under a prong before it exploded to thousands of times its length
#: (docs/fidelity.md, "Cable length").
MAX_CABLE_STRAIN = 1.25

_INSTABILITY_WARNINGS = (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL,
                         mujoco.mjtWarning.mjWARN_BADQACC)


GEOMETRY_KEYS = ("switch_face_center", "target_port", "chopstick_base", "gripper_base")
"""Scene geometry that `options.extra` may give in place of the preset's (SceneConfig's
fields of those names): the hardware dry run passes its configured switch, target port
and arm bases."""


@dataclass(frozen=True)
class SimSettings:
    """Backend settings beyond the scene (from `BackendOptions.extra`).

    Attributes:
        settle_time: Simulated time the cables settle with the tools parked [s].
        port_noise: Standard deviation of the error of the believed port position, per
            axis in the port plane [m] (0: the port pose is known exactly). The default,
            2 mm, is a calibrated cell's error: larger than the cage's lead-in, so the
            insertion has to search for the opening.
        cable_contact: False clears the cables out of the gripper arm's way, as a person
            holding them aside would (paper VI-D, "Neighbours, Cables Clear"): no geom of
            the gripper arm or its tool touches a cable; everything else collides as
            before.
        cable_abort_force: The gripper arm stops with a fault ("cables caught on the
            tool") when cables press on its tool with more than this [N], summed over the
            contacts, for `cable_abort_time` [s]: where the paper's operator aborted an
            insertion because cables entangled with the transceiver and the gripper
            (VI-D). 0 disables it. The chopstick, whose job is to push cables, has none.
        cable_abort_time: See `cable_abort_force` [s].
        camera_width: Wrist camera image width [px].
        camera_height: Wrist camera image height [px].
        ik_solver: QP solver of the arms' differential IK.
        cable_kind: Cable kind of the scene ("fibre" or "dac", see
            `bt_cable.sim.scene.cables.CABLE_KINDS`).
        edge_length: Rod edge length away from the port [m]; None: the preset's.
        port_edge_length: Rod edge length near the port's axis [m]; None: the preset's.
        collision_margin: Least distance a joint-space move must keep from the cell at
            its fastest [m] (`Cell.check_free_move`, `bt_cable.robots.collision`); a
            negative value turns the check off.
    """

    settle_time: float = 1.5
    port_noise: float = 0.002
    cable_contact: bool = True
    cable_abort_force: float = 5.0
    cable_abort_time: float = 0.5
    camera_width: int = 320
    camera_height: int = 240
    ik_solver: str = "daqp"
    cable_kind: str = "fibre"
    edge_length: float | None = None
    port_edge_length: float | None = None
    collision_margin: float = 0.01

    @staticmethod
    def from_extra(extra: dict[str, Any]) -> SimSettings:
        """The settings in a backend's `extra` (scene geometry keys are left to
        `scene_config`).

        Raises:
            BackendError: An unknown key or a negative time, noise or force.
        """
        known = set(SimSettings.__dataclass_fields__)
        unknown = sorted(set(extra) - known - set(GEOMETRY_KEYS))
        if unknown:
            raise BackendError(f"sim backend: unknown option(s) {', '.join(unknown)}; "
                               f"known: {', '.join(sorted(known | set(GEOMETRY_KEYS)))}")
        settings = SimSettings(**{k: v for k, v in extra.items() if k in known})
        if min(settings.settle_time, settings.port_noise, settings.cable_abort_force,
               settings.cable_abort_time) < 0:
            raise BackendError("sim backend: settle_time, port_noise, cable_abort_force and "
                               "cable_abort_time must be >= 0")
        return settings


class ControlLog:
    """Every actuator's control as it entered each physics step: a trial's inputs.

    Attach one to `SimCell.control_log` before a run; `advance` then appends
    (time before the step [s], `data.ctrl`) for every step. The scene, its settled state
    and this log determine the trial's physics exactly (`bt_cable.sim.fidelity` replays
    it). Unattached (None), the step loop pays one comparison per step.
    """

    def __init__(self) -> None:
        self.times: list[float] = []
        self.ctrls: list[npt.NDArray[np.float64]] = []

    def append(self, time_s: float, ctrl: npt.NDArray[np.float64]) -> None:
        """Record the control `ctrl` applied over the step starting at `time_s` [s]."""
        self.times.append(time_s)
        self.ctrls.append(ctrl.copy())

    def __len__(self) -> int:
        return len(self.times)


@dataclass
class SceneReport:
    """What was built: for the run record."""

    seed: int
    scene: dict[str, Any]
    settle_wall_time: float
    settle_kinetic_energy: tuple[float, float]
    build_wall_time: float
    extra: dict[str, Any] = field(default_factory=dict)


class SimCell(Cell, ClearanceProbe):
    """The dual-UR5e cell in MuJoCo.

    Physics steps at the scene's timestep; both arms' controllers run every step.
    `advance(dt)` steps the physics for `dt` of simulated time and then checks the state
    for divergence (a recorded fault, never a crash). With a `ControlLog` in
    `control_log` (None by default), every step's controls are logged as it starts.

    Args:
        spec: The generated scene.
        model: Its compiled model (arms parked, cables settled).
        data: Its state.
        rng: Generator for sensor and calibration noise.
        settings: Backend settings.
    """

    chopstick_arm: SimArm
    gripper_arm: SimArm
    chopstick: SimChopstick
    gripper: SimGripper
    camera: SimCamera
    scene_report: SceneReport | None = None
    _move_checker: SimMoveChecker | None = None

    def __init__(self, spec: SceneSpec, model: mujoco.MjModel, data: mujoco.MjData,
                 rng: np.random.Generator, settings: SimSettings) -> None:
        if spec.chopstick is None or spec.gripper is None or spec.camera is None:
            raise BackendError("sim backend: the scene has no arms (with_arms=False)")
        self.spec = spec
        self.model = model
        self.data = data
        self.settings = settings
        self.clock = SimClock(data)
        self.chopstick_arm = SimArm(model, data, spec.chopstick, solver=settings.ik_solver)
        self.gripper_arm = SimArm(model, data, spec.gripper, solver=settings.ik_solver,
                                  cable_abort_force=settings.cable_abort_force,
                                  cable_abort_time=settings.cable_abort_time)
        self.chopstick = SimChopstick(model, data, spec.chopstick.tool_actuator,
                                      spec.chopstick.tool_joints[0])
        self.gripper = SimGripper(model, data, spec.gripper.tool_actuator,
                                  spec.gripper.tool_joints, object_width=XCVR_HEIGHT)
        ignore = spec.target_cable_flex_id if spec.config.port_state == "occupied" else None
        self.camera = SimCamera(model, data, spec.camera, width=settings.camera_width,
                                height=settings.camera_height, ignore_cable=ignore)
        self._eval_camera = SimCamera(model, data, spec.eval_camera,
                                      width=settings.camera_width,
                                      height=settings.camera_height, ignore_cable=ignore)
        noise = rng.normal(0.0, settings.port_noise, size=2) if settings.port_noise else \
            np.zeros(2)
        self._port = PortInfo(
            pose_world=spec.target_pose_world.translated_local([noise[0], noise[1], 0.0]),
            width=spec.port_width, height=spec.port_height,
            occupied=spec.config.port_state == "occupied")
        if not settings.cable_contact:
            _clear_cables_for(model, spec.gripper.base_body)
        self._fault: Fault | None = None
        self._warnings_at_start = self._instability_warnings()
        self._free_edges = np.flatnonzero(model.flexedge_rigid == 0)
        self._edge_length0 = np.asarray(model.flexedge_length0)[self._free_edges]
        self.max_cable_strain = 1.0
        self._dt = float(model.opt.timestep)
        self.physics_steps = 0
        self.control_log: ControlLog | None = None

    def target_port(self) -> PortInfo:
        return self._port

    def true_port_pose(self) -> Pose:
        """T_world_port of the real target port (what the noisy belief is off from)."""
        return self.spec.target_pose_world

    def advance(self, dt: float) -> None:
        if self._fault is not None:
            return
        steps = max(1, round(dt / self._dt))
        m, d = self.model, self.data
        arms = (self.chopstick_arm, self.gripper_arm)
        log = self.control_log
        for _ in range(steps):
            for arm in arms:
                arm.control(self._dt)
            self.chopstick.control(self._dt)
            if log is not None:
                log.append(float(d.time), d.ctrl)
            mujoco.mj_step(m, d)
        self.physics_steps += steps
        self._check_divergence()
        if self._fault is None:
            for arm in arms:
                arm.check_protective_stop()

    def _instability_warnings(self) -> int:
        w = self.data.warning
        return sum(int(w[k].number) for k in _INSTABILITY_WARNINGS)

    def _check_divergence(self) -> None:
        d = self.data
        speed = float(np.max(np.abs(d.qvel))) if d.qvel.size else 0.0
        # MuJoCo resets the state itself when it meets a non-finite value, and counts a
        # warning: either is a divergence.
        warned = self._instability_warnings() > self._warnings_at_start
        strain = self._cable_strain()
        self.max_cable_strain = max(self.max_cable_strain, strain)
        if warned or not (np.all(np.isfinite(d.qpos)) and np.isfinite(speed)) or \
                speed > DIVERGENCE_SPEED or not strain <= MAX_CABLE_STRAIN:
            self._fault = Fault(FaultKind.PHYSICS_DIVERGED, "physics diverged",
                                {"time": float(d.time), "max_speed": speed,
                                 "cable_strain": strain,
                                 "mujoco_warnings": float(self._instability_warnings())})
            log.info("physics diverged at t = %.3f s: %s", d.time, self._fault.evidence)
            self.safe_stop()

    def _cable_strain(self) -> float:
        """Largest ratio of a cable edge's length to its rest length (1.0: none stretched)."""
        if self._free_edges.size == 0:
            return 1.0
        lengths = self.data.flexedge_length[self._free_edges]
        return float(np.max(lengths / self._edge_length0))

    def health(self) -> Fault | None:
        return self._fault

    def check_free_move(self, arm: Arm, target_world: Pose, *,
                        joint_space: bool) -> PredictedCollision | None:
        """Check the move against the scene's geometry (`bt_cable.sim.collision_geometry`)."""
        if self.settings.collision_margin < 0.0:
            return None
        if self._move_checker is None:
            self._move_checker = SimMoveChecker(self, self.settings.collision_margin)
        return self._move_checker.check(arm, target_world, joint_space=joint_space)

    def safe_stop(self) -> None:
        for arm in (self.chopstick_arm, self.gripper_arm):
            arm.stop()

    def close(self) -> None:
        self.camera.close()
        self._eval_camera.close()

    def measure_clearance(self, *, region_width: float,
                          region_height: float) -> ClearanceMeasurement:
        """Clearance seen by the fixed evaluation camera on the true port axis."""
        frame: CameraFrame = self._eval_camera.capture()
        region = clearance_region_mask(self.spec.target_pose_world, region_width,
                                       region_height, frame.intrinsics, frame.camera_pose,
                                       frame.cable_mask.shape)
        fraction = occlusion_fraction(frame.cable_mask, region, frame.ignore_mask)
        return ClearanceMeasurement(occlusion=fraction, frame=frame, region_mask=region)

    def describe(self) -> dict[str, Any]:
        report = self.scene_report
        cfg = self.spec.config
        data: dict[str, Any] = {
            "backend": "sim",
            "scene": {"preset": cfg.preset, "n_cables": cfg.n_cables,
                      "segments": cfg.segments, "edge_length": cfg.edge_length,
                      "port_edge_length": cfg.port_edge_length,
                      "rod_edges": sum(len(c.route.points_world) - 1 for c in self.spec.cables),
                      "cable_kind": cfg.cable_kind,
                      "env_class": str(getattr(cfg.env_class,
                                                                         "value",
                                                                         cfg.env_class)),
                      "port_state": cfg.port_state, "target_port": cfg.target_port,
                      "timestep": cfg.timestep, "solver": cfg.solver},
            "physics_steps": self.physics_steps,
            "max_cable_strain": self.max_cable_strain,
            "settings": dataclasses.asdict(self.settings),
        }
        if report is not None:
            data.update(seed=report.seed, randomization=report.scene,
                        settle_wall_time=report.settle_wall_time,
                        build_wall_time=report.build_wall_time)
        return data

    def pose_in_front_of_port(self, standoff: float) -> Pose:
        """A tool pose on the port axis, `standoff` [m] before the port opening."""
        return self.spec.target_pose_world.translated_local([0.0, 0.0, -standoff])


#: Contact bits of the gripper arm's geoms when the cables are cleared: a type (4) that
#: cables (conaffinity 3) ignore and an affinity (1) that scenery and the other arm meet.
_NO_CABLE_CONTYPE, _NO_CABLE_CONAFFINITY = 4, 5


def _clear_cables_for(model: mujoco.MjModel, base_body: str) -> None:
    """Make every geom of the subtree under `base_body` pass through the cables."""
    root = model.body(base_body).id
    for g in range(model.ngeom):
        b = int(model.geom_bodyid[g])
        while b > 0 and b != root:
            b = int(model.body_parentid[b])
        if b == root and model.geom_contype[g] | model.geom_conaffinity[g]:
            model.geom_contype[g] = _NO_CABLE_CONTYPE
            model.geom_conaffinity[g] = _NO_CABLE_CONAFFINITY


def scene_config(options: BackendOptions) -> SceneConfig:
    """The scene a set of backend options asks for (geometry keys of `extra` included)."""
    kwargs: dict[str, Any] = {"preset": options.scene or "default"}
    if options.cables is not None:
        kwargs["n_cables"] = options.cables
    if options.segments is not None:
        kwargs["segments"] = options.segments
    if options.port_state is not None:
        kwargs["port_state"] = options.port_state
    if options.env_class is not None:
        kwargs["env_class"] = options.env_class.replace("-", "_")
    settings = SimSettings.from_extra(dict(options.extra))
    kwargs["cable_kind"] = settings.cable_kind
    if settings.edge_length is not None:
        kwargs["edge_length"] = settings.edge_length
    if settings.port_edge_length is not None:
        kwargs["port_edge_length"] = settings.port_edge_length
    kwargs.update({k: options.extra[k] for k in GEOMETRY_KEYS if k in options.extra})
    return SceneConfig(**kwargs)


def check_options(options: BackendOptions) -> None:
    """Validate `options` without generating or building anything (see
    `bt_cable.backends.check_backend_options`).

    Raises:
        BackendError: Unknown or invalid sim settings in `options.extra`.
        TaskError: A port state or environment class outside the task vocabulary.
        ConfigurationError: Fewer than one cable or segment.
        SceneConfigError: A scene option the generator refuses (preset, cable count...).
    """
    check_port_state(options.port_state)
    check_env_class(options.env_class)
    for name in ("cables", "segments"):
        value = getattr(options, name)
        if value is not None and value < 1:
            raise ConfigurationError(f"{name} must be at least 1; got {value}")
    SimSettings.from_extra(dict(options.extra))
    scene_config(options).resolved()


@dataclass(frozen=True)
class SettledScene:
    """A generated scene with its settled state, to reuse across trials (picklable).

    Every policy evaluated on the same seed starts from exactly this state (common
    random numbers), and the scene is generated and settled once.

    Attributes:
        options: The options it was made from.
        spec: The generated scene.
        state: Full physics state after settling (`mj_getState`, mjSTATE_FULLPHYSICS).
        settle_wall_time: Wall time spent settling [s].
        settle_kinetic_energy: Kinetic energy before and after settling [J].
        build_wall_time: Wall time spent compiling [s].
    """

    options: BackendOptions
    spec: SceneSpec
    state: npt.NDArray[np.float64]
    settle_wall_time: float
    settle_kinetic_energy: tuple[float, float]
    build_wall_time: float


SETTLED_STATE_SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS | mujoco.mjtState.mjSTATE_WARMSTART
"""What a settled scene keeps: the physics state and the constraint solver's warm start.
Without the warm start a cell made from a settled scene (bt-eval) differs from one made
in place (bt-run) by about 1e-8 m, and contact with the tool grows that into a different
trial (seen on a small scene: the region 0.6 % against 36 % occluded after P3)."""


def settle_scene(options: BackendOptions) -> SettledScene:
    """Generate, build and settle the scene of `options` (the seed included).

    Raises:
        BackendError: Invalid options, or a scene that does not build or settle.
    """
    return _settle(options)[0]


def _settle(options: BackendOptions) -> tuple[SettledScene, mujoco.MjModel, mujoco.MjData]:
    settings = SimSettings.from_extra(dict(options.extra))
    scene_rng, _ = np.random.default_rng(options.seed).spawn(2)
    config = scene_config(options)
    log.debug("generating the %s scene, seed %d", config.preset, options.seed)
    try:
        spec = generate_scene(config, scene_rng)
        t0 = time.perf_counter()
        model, data = build(spec)
        build_wall = time.perf_counter() - t0
        log.debug("built the scene: %d cables, %d bodies, %d DoF in %.2f s wall",
                  len(spec.cables), model.nbody, model.nv, build_wall)
        report = settle(model, data, settings.settle_time)
    except BtCableError as exc:
        raise BackendError(f"sim backend: {exc}") from exc
    log.info("scene settled: %g s simulated in %.2f s wall (built in %.2f s), kinetic "
             "energy %.3g -> %.3g J", settings.settle_time, report.wall_time, build_wall,
             *report.kinetic_energy)
    state = np.empty(mujoco.mj_stateSize(model, SETTLED_STATE_SPEC))
    mujoco.mj_getState(model, data, state, SETTLED_STATE_SPEC)
    settled = SettledScene(options=options, spec=spec, state=state,
                           settle_wall_time=report.wall_time,
                           settle_kinetic_energy=report.kinetic_energy,
                           build_wall_time=build_wall)
    return settled, model, data


def create_backend_from(settled: SettledScene,
                        options: BackendOptions | None = None) -> SimCell:
    """A fresh cell starting from a settled scene's state.

    Args:
        settled: From `settle_scene`.
        options: Options for this trial (backend settings in `extra`); the settled
            scene's own options if None. Scene options (seed, preset, cables...) always
            come from the settled scene.

    Raises:
        BackendError: If the scene no longer compiles.
    """
    try:
        model, data = build(settled.spec)
    except BtCableError as exc:
        raise BackendError(f"sim backend: {exc}") from exc
    mujoco.mj_setState(model, data, settled.state, SETTLED_STATE_SPEC)
    mujoco.mj_forward(model, data)
    log.debug("cell from the settled scene of seed %d (no settling)", settled.options.seed)
    return _wrap(settled, model, data, options if options is not None else settled.options)


def _wrap(settled: SettledScene, model: mujoco.MjModel, data: mujoco.MjData,
          options: BackendOptions) -> SimCell:
    settings = SimSettings.from_extra(dict(options.extra))
    _, noise_rng = np.random.default_rng(settled.options.seed).spawn(2)
    cell = SimCell(settled.spec, model, data, noise_rng, settings)
    cell.scene_report = SceneReport(
        seed=settled.options.seed, scene=settled.spec.randomization(),
        settle_wall_time=settled.settle_wall_time,
        settle_kinetic_energy=settled.settle_kinetic_energy,
        build_wall_time=settled.build_wall_time)
    return cell


def create_backend(options: BackendOptions) -> SimCell:
    """Generate, build and settle the scene of `options`, and wrap it as a Cell.

    The same options (seed included) give the same scene and the same cell state.

    Raises:
        BackendError: Invalid options or a scene that does not build or settle.
    """
    settled, model, data = _settle(options)
    return _wrap(settled, model, data, options)


#: The shapes of a configured cell, for `bt_cable.backends.collision_geometry` (the
#: hardware backend's move check).
collision_geometry = configured_cell_geometry
