"""The compiled scene and its settled state, recorded for a few seeds, to check that a
change to how the scene is put together leaves the model and the physics as they were.

`tests/sim/data/scene_reference.{json,npz}` were first written by this module from the
scene as the MJCF text template built it (commit 567ae53, before the MjSpec assembly; the
assembled scene matched them bit for bit), then rewritten once on purpose when the
chopstick arm's park changed (`PARK_QPOS`, 2026-12-17). Rewrite them
(`python tests/support/scene_reference.py`) only when the scene is changed on purpose.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from bt_cable.backends import BackendOptions
from bt_cable.sim.backend import SETTLED_STATE_SPEC, settle_scene
from bt_cable.sim.scene import build

DATA = Path(__file__).resolve().parents[1] / "sim" / "data"
CASES: tuple[tuple[str, int], ...] = (("small", 0), ("small", 1), ("small", 2), ("default", 0))
"""(preset, seed) of each recorded scene, with the backend's default settings."""

COUNTS = ("nq", "nv", "nbody", "ngeom", "nflex", "nflexvert", "njnt", "nsite", "nu",
          "nsensor", "neq", "ntendon", "nexclude", "ncam", "nlight")
NAMED = {"bodies": mujoco.mjtObj.mjOBJ_BODY, "geoms": mujoco.mjtObj.mjOBJ_GEOM,
         "sites": mujoco.mjtObj.mjOBJ_SITE, "actuators": mujoco.mjtObj.mjOBJ_ACTUATOR,
         "flexes": mujoco.mjtObj.mjOBJ_FLEX}
SIZES = {"bodies": "nbody", "geoms": "ngeom", "sites": "nsite", "actuators": "nu",
         "flexes": "nflex"}


def key(preset: str, seed: int) -> str:
    return f"{preset}_{seed}"


def record(preset: str, seed: int) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """Counts and element names of the compiled scene, and its settled state (the
    settle-once path, `settle_scene`): qpos, flex vertex positions, and the full
    physics state with the solver's warm start (qpos is part of it)."""
    settled = settle_scene(BackendOptions(seed=seed, scene=preset))
    model, data = build(settled.spec)
    mujoco.mj_setState(model, data, settled.state, SETTLED_STATE_SPEC)
    mujoco.mj_forward(model, data)
    meta: dict[str, Any] = {"counts": {c: int(getattr(model, c)) for c in COUNTS}}
    for what, obj in NAMED.items():
        meta[what] = [mujoco.mj_id2name(model, obj, i) or ""
                      for i in range(int(getattr(model, SIZES[what])))]
    arrays = {"flexvert_xpos": data.flexvert_xpos.copy(), "state": settled.state.copy()}
    return meta, arrays


def load() -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """The recorded metadata ("mujoco": the version, "scenes": by `key`) and arrays
    (`<key>/<name>`)."""
    meta = json.loads((DATA / "scene_reference.json").read_text())
    with np.load(DATA / "scene_reference.npz") as z:
        arrays = {k: z[k] for k in z.files}
    return meta, arrays


def write() -> None:
    meta_all: dict[str, Any] = {}
    arrays_all: dict[str, np.ndarray] = {}
    for preset, seed in CASES:
        meta, arrays = record(preset, seed)
        meta_all[key(preset, seed)] = meta
        arrays_all.update({f"{key(preset, seed)}/{k}": v for k, v in arrays.items()})
    DATA.mkdir(parents=True, exist_ok=True)
    doc = {"mujoco": mujoco.__version__, "recorded_from": "", "scenes": meta_all}
    (DATA / "scene_reference.json").write_text(json.dumps(doc, separators=(",", ":")) + "\n")
    np.savez_compressed(DATA / "scene_reference.npz", **arrays_all)


if __name__ == "__main__":
    write()
    sys.exit(0)
