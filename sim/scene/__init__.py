"""Randomized MuJoCo scenes: rack, ARISTA switch, flex-rod cables, UR5e arms with tools."""

from bt_cable.sim.scene.cables import CablePhysics, Ranges
from bt_cable.sim.scene.cell import (
    PRESETS,
    ArmNames,
    CableInfo,
    SceneConfig,
    SceneSpec,
    SettleReport,
    assemble,
    build,
    compile_scene,
    generate_scene,
    settle,
)
from bt_cable.sim.scene.errors import SceneBuildError, SceneConfigError
from bt_cable.task import EnvClass

__all__ = [
    "PRESETS",
    "ArmNames",
    "CableInfo",
    "CablePhysics",
    "EnvClass",
    "Ranges",
    "SceneBuildError",
    "SceneConfig",
    "SceneConfigError",
    "SceneSpec",
    "SettleReport",
    "assemble",
    "build",
    "compile_scene",
    "generate_scene",
    "settle",
]
