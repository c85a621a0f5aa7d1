"""Regenerate the committed wrist-camera frames of the AssessClutter tests (run from the repo root).

    MUJOCO_GL=egl python tests/perception/data/make_clutter_frames.py

For each scene: the small preset at a development seed, settled; the gripper arm's wrist
camera put on the port axis 15 cm out (as trees/adaptive.yaml does); one capture saved
with its segmentation, depth, intrinsics and poses (`clutter_<preset>_<seed>.npz`).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from bt_cable.backends import BackendOptions, create_backend
from bt_cable.language import build_tree, load_tree
from bt_cable.runner import Runner

HERE = Path(__file__).resolve().parent
SCENES = (("small", 1000, "empty"), ("small", 1001, "empty"))
VIEW = """bt_cable: 1
root:
  sequence:
    children:
      - ViewPort: {distance: 30 cm}
      - ViewPort: {distance: 15 cm}
"""


def main() -> int:
    tree = HERE / "_view.yaml"
    tree.write_text(VIEW, encoding="utf-8")
    try:
        for preset, seed, state in SCENES:
            cell = create_backend("sim", BackendOptions(seed=seed, scene=preset,
                                                        port_state=state))
            Runner(build_tree(load_tree(tree)), cell).run()
            frame = cell.camera.capture()
            assert frame.depth is not None
            np.savez_compressed(
                HERE / f"clutter_{preset}_{seed}.npz", rgb=frame.rgb,
                cable_mask=frame.cable_mask,
                ignore_mask=(frame.ignore_mask if frame.ignore_mask is not None
                             else np.zeros_like(frame.cable_mask)),
                depth=frame.depth.astype(np.float16), intrinsics=frame.intrinsics,
                camera_pose=frame.camera_pose.matrix(),
                port_pose=cell.target_port().pose_world.matrix())
            print(f"clutter_{preset}_{seed}.npz")
    finally:
        tree.unlink()
    return 0


if __name__ == "__main__":
    sys.exit(main())
