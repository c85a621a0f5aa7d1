"""Session-wide test setup: headless rendering before anything imports mujoco."""

import os

# MuJoCo picks its GL backend when it is first imported; every test renders offscreen.
os.environ.setdefault("MUJOCO_GL", "egl")
