"""Where the cables are before and after a policy, on one default-preset scene.

    MUJOCO_GL=egl .venv/bin/python docs/results/table2_default/experiments/diagnostics/views.py \
        p2_empty 3 empty OUT.png

Runs the tree as `bt-eval` does (same scene, same result as the Table II store), saves
a view from above the robots' side (45 deg down onto the port row) before | after, and
prints, for every cable with a rod vertex inside the clearance region's footprint
(3 x 1.5 cm around the port axis, in front of the face), how far in front of the face
its nearest such vertex is, with the chopstick's TCP (prong tips) in the port frame.
"""

from __future__ import annotations

import os
import sys

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from PIL import Image

from bt_cable.backends import BackendOptions
from bt_cable.language.builder import build_tree
from bt_cable.language.loader import load_tree
from bt_cable.sim.backend import create_backend_from, settle_scene
from bt_cable.trial import ClearanceSettings, run_trial


def view(cell, renderer: mujoco.Renderer) -> np.ndarray:
    port = cell.spec.target_pose_world
    camera = mujoco.MjvCamera()
    camera.lookat[:] = port.translation + port.rotation @ np.array([0.0, 0.0, -0.03])
    camera.distance, camera.azimuth, camera.elevation = 0.22, 0.0, -45.0
    renderer.update_scene(cell.data, camera)
    return renderer.render()


def crossing(cell) -> list[tuple[int, float]]:
    """(flex id, distance in front of the face [cm]) of cables over the region footprint."""
    m, d = cell.model, cell.data
    port = cell.spec.target_pose_world
    out = []
    for i in range(m.nflex):
        a, n = m.flex_vertadr[i], m.flex_vertnum[i]
        p = (d.flexvert_xpos[a:a + n] - port.translation) @ port.rotation
        inside = (np.abs(p[:, 0]) < 0.015) & (np.abs(p[:, 1]) < 0.0075) & (p[:, 2] < 0.0)
        if inside.any():
            out.append((i, round(float(-p[inside, 2].min()) * 100.0, 1)))
    return out


def main(tree: str, seed: int, port_state: str, image: str) -> None:
    settled = settle_scene(BackendOptions(seed=seed, scene="default", port_state=port_state))
    cell = create_backend_from(settled)
    renderer = mujoco.Renderer(cell.model, 480, 640)
    mujoco.mj_forward(cell.model, cell.data)
    before = view(cell, renderer)
    print("before: cables over the region (id, cm in front of the face):", crossing(cell))
    result = run_trial(build_tree(load_tree(f"trees/{tree}.yaml")), cell, budget_s=60.0,
                       clearance=ClearanceSettings(0.03, 0.015, 0.01))
    mujoco.mj_forward(cell.model, cell.data)
    after = view(cell, renderer)
    tip = cell.spec.target_pose_world.inverse().apply(cell.chopstick_arm.tool_pose().translation)
    print("after:  cables over the region:", crossing(cell))
    print("after:  chopstick TCP in the port frame [cm] (x right, y down, z into the switch):",
          np.round(100.0 * tip, 1).tolist())
    print("clearance:", result.to_dict()["clearance"])
    Image.fromarray(np.hstack([before, after])).resize((960, 360)).save(image, optimize=True)
    renderer.close()
    cell.close()


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4])
