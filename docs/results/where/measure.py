"""Where the cables that occlude the target port are, in the port frame, before and after a policy.

For each settled scene, the evaluation camera's segmentation and depth image of the
clearance region are back-projected into the port frame (x across, y down, z out of the
face), and every occluding pixel is attributed to its cable and that cable's port. The
summary says how much of the occlusion lies where the chopstick can reach it: the
fixed trees' prong tips stop 6.8 cm out of the face (Insert's face clearance, 6.5 cm,
plus 3 mm), the tool axis crosses the port axis 9 cm out, and P4's Comb sweeps the band
from 0.8 cm above the axis down to it.

    MUJOCO_GL=egl python docs/results/where/measure.py --seeds 1000:1010 \
        --tree trees/p4_empty.yaml --out docs/results/where/p4_empty.json
    MUJOCO_GL=egl python docs/results/where/measure.py --seeds 1000:1007 \
        --tree trees/p4_empty.yaml --set start=0.8cm --set comb.direction=up \
        --out docs/results/where/p4_up_empty.json

The committed JSON files hold the rows of those runs; the rows of seeds 1000-1003, 1005
and 1006 (and all of p4_up_empty.json) were written before the script recorded the
points' x and the prongs' positions, so they lack `x_cm` and `prongs_cm`.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import Counter
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from bt_cable.backends import BackendOptions
from bt_cable.language.builder import build_tree
from bt_cable.language.loader import load_tree
from bt_cable.perception.clearance import (
    DEFAULT_REGION_HEIGHT,
    DEFAULT_REGION_WIDTH,
    clearance_region_mask,
)
from bt_cable.perception.clutter import back_project
from bt_cable.sim.backend import create_backend_from, settle_scene
from bt_cable.sim.render import SegmentationCamera
from bt_cable.trial import run_trial

#: Depth bands out of the face [m]: behind the prong tips, the tips to 3 cm past the
#: aim point, and beyond (towards the camera, 15 cm out).
BANDS = ((0.0, 0.068, "behind the tips (< 6.8 cm)"), (0.068, 0.12, "6.8-12 cm"),
         (0.12, 0.15, "12-15 cm (near the camera)"))
COMB_BAND = (-0.008, 0.0)  # port y (down) swept by P4's Comb


def measure(seed: int, scene: str, env_class: str, tree: Path | None,
            port_state: str = "empty",
            overrides: dict[str, str] | None = None) -> dict[str, object]:
    """Where the occluding cable points are before (and, with `tree`, after) a policy."""
    settled = settle_scene(BackendOptions(seed=seed, scene=scene, env_class=env_class,
                                          port_state=port_state))
    cell = create_backend_from(settled)
    try:
        row = {"seed": seed, "before": locate(cell)}
        if tree is not None:
            result = run_trial(build_tree(load_tree(tree, overrides)), cell, budget_s=60.0)
            row["outcome"] = result.record.outcome
            row["after"] = locate(cell)
    finally:
        cell.close()
    return row


def locate(cell: Any) -> dict[str, object]:
    """The occlusion of the cell's current state, attributed to depth bands and ports."""
    spec, model, data = cell.spec, cell.model, cell.data
    cam = SegmentationCamera(model, spec.eval_camera, width=cell.settings.camera_width,
                             height=cell.settings.camera_height)
    try:
        frame = cam.render(data, depth=True, rgb=False, ignore_cable=spec.target_cable_flex_id)
        K, pose = cam.intrinsics, cam.camera_pose(data)
    finally:
        cam.close()
    region = clearance_region_mask(spec.target_pose_world, DEFAULT_REGION_WIDTH,
                                   DEFAULT_REGION_HEIGHT, K, pose, frame.cable_mask.shape)
    hits = frame.occluding_mask & region  # the port's own cable does not count
    pixels = np.argwhere(hits)
    points = back_project(pixels, K, pose, spec.target_pose_world, frame.depth, 0.075)
    out = -points[:, 2]  # port z points into the port
    ids = frame.cable_ids[hits]
    port_of = {c.flex_id: c.port for c in spec.cables}
    n_region = int(region.sum())
    per_port: Counter[int] = Counter(port_of[int(i)] for i in ids)
    bands = {label: float(((out >= lo) & (out < hi)).sum()) / n_region
             for lo, hi, label in BANDS}
    in_comb = (points[:, 1] >= COMB_BAND[0]) & (points[:, 1] <= COMB_BAND[1])
    target = spec.layout.port(spec.target_port)
    port_from_world = spec.target_pose_world.inverse()
    prongs = {}
    for prong in ("a", "b"):
        for section in range(6):
            gid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM,
                                    f"chop_chopstick_prong_{prong}_g{section}")
            if gid >= 0:
                x, y, z = port_from_world.apply(data.geom_xpos[gid])
                prongs[f"{prong}{section}"] = [round(100 * x, 2), round(100 * y, 2),
                                               round(-100 * z, 2)]
    return {
        "prongs_cm": prongs,
        "occlusion": len(pixels) / n_region,
        "bands": bands,
        "in_p4_comb_band": float(in_comb.sum()) / n_region,
        "median_out_cm": float(np.median(out) * 100) if len(out) else None,
        "x_cm": [float(np.percentile(points[:, 0], q) * 100) for q in (10, 50, 90)]
        if len(out) else None,
        "y_cm": [float(np.percentile(points[:, 1], q) * 100) for q in (10, 50, 90)]
        if len(out) else None,
        "ports": {str(p): round(n / n_region, 4) for p, n in per_port.most_common()},
        "target": {"row": target.row, "col": target.col},
        "neighbours": {str(p.number): {"row": p.row, "col": p.col}
                       for p in (spec.layout.port(int(k)) for k in per_port)},
    }


def summary(m: dict[str, Any]) -> str:
    """One line of a `locate` result."""
    bands = ", ".join(f"{k} {v * 100:.1f}" for k, v in m["bands"].items())
    x = "-" if m["x_cm"] is None else "/".join(f"{v:.2f}" for v in m["x_cm"])
    y = "-" if m["y_cm"] is None else "/".join(f"{v:.2f}" for v in m["y_cm"])
    out = "-" if m["median_out_cm"] is None else f"{m['median_out_cm']:.1f}"
    ports = ", ".join(f"{p}: {v * 100:.1f}" for p, v in m["ports"].items())
    return (f"occlusion {m['occlusion'] * 100:.1f} % | {bands} | P4 comb band "
            f"{m['in_p4_comb_band'] * 100:.1f} | median {out} cm out, x p10/50/90 {x} cm, y {y} cm "
            f"| by port {ports}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", default="1000:1010", help="first:last (exclusive)")
    parser.add_argument("--scene", default="default")
    parser.add_argument("--env-class", default="semi-chaotic")
    parser.add_argument("--port-state", default="empty", choices=("empty", "occupied"))
    parser.add_argument("--tree", type=Path, default=None,
                        help="also run this tree (60 s budget) and locate what is left")
    parser.add_argument("--set", action="append", default=[], metavar="K=V",
                        help="override a parameter of --tree (repeatable)")
    parser.add_argument("--out", type=Path, default=Path(__file__).with_name("measured.json"))
    args = parser.parse_args(argv)
    lo, hi = (int(v) for v in args.seeds.split(":"))
    overrides = dict(item.split("=", 1) for item in args.set)
    rows = []
    for seed in range(lo, hi):
        row = measure(seed, args.scene, args.env_class, args.tree, args.port_state, overrides)
        rows.append(row)
        for stage in ("before", "after"):
            if stage in row:
                print(f"seed {seed} {stage}: {summary(row[stage])}", flush=True)
    args.out.write_text(json.dumps({"scene": args.scene, "env_class": args.env_class,
                                    "port_state": args.port_state,
                                    "tree": str(args.tree) if args.tree else None,
                                    "set": overrides,
                                    "rows": rows}, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
