"""Fixtures for the simulation tests: headless GL and small generated scenes."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
import pytest

from bt_cable.sim.scene import SceneConfig, SceneSpec, build, generate_scene


@pytest.fixture(scope="module")
def small_occupied() -> tuple[SceneSpec, mujoco.MjModel, mujoco.MjData]:
    """A small semi-chaotic scene with an occupied target port, built (not settled)."""
    spec = generate_scene(SceneConfig(preset="small", port_state="occupied"),
                          np.random.default_rng(7))
    model, data = build(spec)
    return spec, model, data
