"""Fixtures for the bt-eval tests: headless GL, tiny sweeps, fake trial functions."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")
