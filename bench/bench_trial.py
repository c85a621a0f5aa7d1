"""Trial wall time in MuJoCo, and its ratio to a bare `mj_step` loop over the same steps.

Usage (from the repository root):

    MUJOCO_GL=egl .venv/bin/python bench/bench_trial.py [--scene default] [--seed 7]
        [--tree trees/p4_empty.yaml] [--repeats 3] [--out bench/results/trial.md]

One repeat runs the tree once as a full trial (`bt_cable.trial.run_trial`: clearance
measured before and after with two renders, the tree ticked at 50 Hz, both arms'
controllers and differential IK at every physics step, protective-stop and divergence
checks), then restores the same settled state and runs the same number of bare
`mujoco.mj_step` calls in the same process. The overhead ratio is trial / bare; the
target is at most 1.15. Repeats alternate the two and report medians.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
from machine import cpu_model

from bt_cable.backends import BackendOptions
from bt_cable.language.builder import build_tree
from bt_cable.language.loader import load_tree
from bt_cable.sim.backend import SETTLED_STATE_SPEC, create_backend_from, settle_scene
from bt_cable.sim.scene.cell import build
from bt_cable.trial import run_trial

TARGET_RATIO = 1.15


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="default")
    parser.add_argument("--seed", type=int, default=7)
    parser.add_argument("--tree", default="trees/p4_empty.yaml")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    settled = settle_scene(BackendOptions(seed=args.seed, scene=args.scene))
    trial_s, bare_s, steps, outcome = [], [], 0, ""
    for _ in range(args.repeats):
        cell = create_backend_from(settled)
        root = build_tree(load_tree(args.tree))
        t0 = time.perf_counter()
        result = run_trial(root, cell, tick_rate_hz=50.0, budget_s=120.0)
        trial_s.append(time.perf_counter() - t0)
        steps, outcome = cell.physics_steps, result.record.outcome
        cell.close()

        model, data = build(settled.spec)
        mujoco.mj_setState(model, data, settled.state, SETTLED_STATE_SPEC)
        mujoco.mj_forward(model, data)
        t0 = time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        bare_s.append(time.perf_counter() - t0)

    trial, bare = statistics.median(trial_s), statistics.median(bare_s)
    ratio = trial / bare
    cfg = settled.spec.config
    lines = [
        "## Trial wall time vs bare mj_step",
        "",
        f"- command: `MUJOCO_GL=egl .venv/bin/python bench/bench_trial.py --scene {args.scene} "
        f"--seed {args.seed} --tree {args.tree} --repeats {args.repeats}`",
        f"- machine: {platform.machine()}, {cpu_model()}, {os.cpu_count()} cores; "
        f"mujoco {mujoco.__version__}",
        f"- date: {datetime.now(UTC).strftime('%Y-%m-%d')}",
        f"- scene: preset {cfg.preset}, {cfg.n_cables} cables x {cfg.segments} segments, "
        f"nv {build(settled.spec)[0].nv}, timestep {cfg.timestep * 1e3:g} ms",
        f"- trial: {outcome}, {steps} physics steps ({steps * cfg.timestep:.2f} s sim)",
        "",
        "| | median wall [s] | steps/s |",
        "|---|---:|---:|",
        f"| trial (tree + IK + renders) | {trial:.2f} | {steps / trial:.0f} |",
        f"| bare mj_step, same scene and steps | {bare:.2f} | {steps / bare:.0f} |",
        "",
        f"Ratio trial / bare: **{ratio:.3f}** (target <= {TARGET_RATIO}); repeats: "
        + ", ".join(f"{t:.2f}/{b:.2f}" for t, b in zip(trial_s, bare_s, strict=True)),
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
