"""How well the hardware's geometric own-cable mask stands in for the sim's true one.

On an occupied port the sim knows which pixels show the port's own cable (the flex id)
and does not count them as occlusion. The real camera only has a cable / not-cable
segmentation and a depth image. Two stand-ins for the flex id, both from the geometry
of the seated plug and of the first `straight` metres of its cable (`attached_plug_boxes`):

* silhouette: ignore every pixel whose line of sight meets the plug;
* depth: ignore those pixels only where the measured depth is no closer than the plug's
  surface minus a tolerance (what the hardware backend does).

This script settles occupied scenes, renders the evaluation camera's segmentation and
depth, and compares the occlusion of the clearance region each way with the sim's.

    MUJOCO_GL=egl python docs/results/own_cable/measure.py --seeds 0:10 --scene default
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from bt_cable.backends import BackendOptions
from bt_cable.perception.clearance import (
    DEFAULT_REGION_HEIGHT,
    DEFAULT_REGION_WIDTH,
    attached_plug_mask,
    box_depth_map,
    box_silhouette_mask,
    clearance_region_mask,
    occlusion_fraction,
)
from bt_cable.sim.backend import create_backend_from, settle_scene
from bt_cable.sim.render import SegmentationCamera
from bt_cable.sim.scene.switch import attached_plug_boxes

STRAIGHT = (0.0, 0.01, 0.02, 0.04)
TOLERANCE = 0.005
METHODS = ("silhouette", "depth")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="0:10", help="first:last (exclusive)")
    parser.add_argument("--scene", default="default")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("measured.json"))
    args = parser.parse_args(argv)
    lo, hi = (int(v) for v in args.seeds.split(":"))
    rows = []
    for seed in range(lo, hi):
        settled = settle_scene(BackendOptions(seed=seed, scene=args.scene,
                                              port_state="occupied"))
        cell = create_backend_from(settled)
        spec, model, data = cell.spec, cell.model, cell.data
        cam = SegmentationCamera(model, spec.eval_camera, width=cell.settings.camera_width,
                                 height=cell.settings.camera_height)
        try:
            frame = cam.render(data, ignore_cable=spec.target_cable_flex_id, depth=True)
            K, pose = cam.intrinsics, cam.camera_pose(data)
        finally:
            cam.close()
            cell.close()
        assert frame.ignore_mask is not None and frame.depth is not None
        region = clearance_region_mask(spec.target_pose_world, DEFAULT_REGION_WIDTH,
                                       DEFAULT_REGION_HEIGHT, K, pose, frame.cable_mask.shape)
        cable, own = frame.cable_mask, frame.ignore_mask
        n_region = int(region.sum())
        row = {"seed": seed, "truth": occlusion_fraction(cable, region, own),
               "own_in_region": int((own & region).sum()) / n_region,
               "no_mask": occlusion_fraction(cable, region)}
        for straight in STRAIGHT:
            boxes = attached_plug_boxes(straight)
            masks = {"silhouette": box_silhouette_mask(spec.target_pose_world, boxes, K, pose,
                                                       region.shape),
                     "depth": attached_plug_mask(frame.depth, box_depth_map(
                         spec.target_pose_world, boxes, K, pose, region.shape), TOLERANCE)}
            for method, ignored in masks.items():
                key = f"{method}_{straight:g}"
                row[f"occ_{key}"] = occlusion_fraction(cable, region, ignored)
                row[f"own_missed_{key}"] = int((own & region & ~ignored).sum()) / n_region
                row[f"others_hidden_{key}"] = int((cable & ~own & region & ignored).sum()
                                                  ) / n_region
        rows.append(row)
        print(json.dumps({k: round(v, 4) if isinstance(v, float) else v
                          for k, v in row.items()}), flush=True)
    args.out.write_text(json.dumps(rows, indent=1) + "\n")
    truth, counted = (100 * np.mean([r[k] for r in rows]) for k in ("truth", "no_mask"))
    print(f"{len(rows)} occupied scenes; occlusion truth {truth:.1f} %, counting the own "
          f"cable {counted:.1f} %")
    print(f"{'method':>10} {'straight':>8} {'mean |err|':>10} {'mean err':>9} "
          f"{'own missed':>10} {'others hidden':>13}")
    for method in METHODS:
        for straight in STRAIGHT:
            key = f"{method}_{straight:g}"
            err = np.array([r[f"occ_{key}"] - r["truth"] for r in rows])
            print(f"{method:>10} {straight * 100:>6g}cm {100 * np.abs(err).mean():>9.2f}% "
                  f"{100 * err.mean():>8.2f}% "
                  f"{100 * np.mean([r[f'own_missed_{key}'] for r in rows]):>9.2f}% "
                  f"{100 * np.mean([r[f'others_hidden_{key}'] for r in rows]):>12.2f}%")
    return 0


if __name__ == "__main__":
    sys.exit(main())
