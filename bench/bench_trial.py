"""Trial wall time in MuJoCo, and its ratio to a bare `mj_step` loop over the same steps.

Usage (from the repository root):

    MUJOCO_GL=egl .venv/bin/python bench/bench_trial.py [--scene default] [--seed 7]
        [--tree trees/p4_empty.yaml] [--repeats 3] [--out bench/results/trial.md]

One repeat runs the tree once as a full trial (`bt_cable.trial.run_trial`: clearance
measured before and after with two renders, the tree ticked at 50 Hz, both arms'
controllers and differential IK at every physics step, protective-stop, divergence and
collision checks) with a `ControlLog` attached, then restores the same settled state
and replays the logged controls with bare `mujoco.mj_step` calls in the same process:
the same physics, step for step (the final states are compared and printed), without
the framework. The overhead ratio is trial / replay; the target is at most 1.15.

A third column steps the settled scene the same number of times with the arms at rest
(the baseline this bench used before 2026-12-17). It is not the same physics: a step with
the prongs pressing cables can cost more than a step of a resting scene, so that ratio
mixes the framework's overhead with the cost of contact (replay / rest says how much).
Repeats alternate the three. Times are the process's CPU time (`time.process_time`:
MuJoCo steps on this thread, so it is the work done, and other jobs on a shared machine
disturb it far less than the wall clock); wall times are printed beside them. The
headline is the median of the repeats' paired trial / replay ratios.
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
import numpy as np
from machine import cpu_model

from bt_cable.backends import BackendOptions
from bt_cable.language.builder import build_tree
from bt_cable.language.loader import load_tree
from bt_cable.sim.backend import (
    SETTLED_STATE_SPEC,
    ControlLog,
    create_backend_from,
    settle_scene,
)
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
    trial_s: list[float] = []
    replay_s: list[float] = []
    rest_s: list[float] = []
    walls: list[tuple[float, float, float]] = []
    steps, outcome, same_state = 0, "", True
    for _ in range(args.repeats):
        cell = create_backend_from(settled)
        log = ControlLog()
        cell.control_log = log
        root = build_tree(load_tree(args.tree))
        t0, w0 = time.process_time(), time.perf_counter()
        result = run_trial(root, cell, tick_rate_hz=50.0, budget_s=120.0)
        trial_s.append(time.process_time() - t0)
        wall_trial = time.perf_counter() - w0
        steps, outcome = cell.physics_steps, result.record.outcome
        if steps == 0:
            raise SystemExit(f"bench_trial: the trial made no physics step "
                             f"({outcome}: {result.record.reason}); nothing to compare")
        final_qpos = cell.data.qpos.copy()
        cell.close()

        model, data = build(settled.spec)
        mujoco.mj_setState(model, data, settled.state, SETTLED_STATE_SPEC)
        mujoco.mj_forward(model, data)
        ctrls = log.ctrls
        t0, w0 = time.process_time(), time.perf_counter()
        for ctrl in ctrls:
            data.ctrl[:] = ctrl
            mujoco.mj_step(model, data)
        replay_s.append(time.process_time() - t0)
        wall_replay = time.perf_counter() - w0
        same_state = same_state and bool(np.array_equal(data.qpos, final_qpos))

        mujoco.mj_setState(model, data, settled.state, SETTLED_STATE_SPEC)
        mujoco.mj_forward(model, data)
        t0, w0 = time.process_time(), time.perf_counter()
        for _ in range(steps):
            mujoco.mj_step(model, data)
        rest_s.append(time.process_time() - t0)
        walls.append((wall_trial, wall_replay, time.perf_counter() - w0))

    trial = statistics.median(trial_s)
    replay, rest = statistics.median(replay_s), statistics.median(rest_s)
    # Each repeat's trial and replay ran back to back under the same load: the median of
    # the paired ratios is steadier on a shared machine than the ratio of the medians.
    ratio = statistics.median(t / r for t, r in zip(trial_s, replay_s, strict=True))
    replay_check = ("the replay ends in the trial's final state, bit for bit" if same_state
                    else "the replay DIVERGED from the trial: not the same physics")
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
        "| | median CPU [s] | steps per CPU second |",
        "|---|---:|---:|",
        f"| trial (tree + IK + checks + renders) | {trial:.2f} | {steps / trial:.0f} |",
        f"| bare mj_step replaying the trial's controls | {replay:.2f} | {steps / replay:.0f} |",
        f"| bare mj_step, arms at rest (old baseline) | {rest:.2f} | {steps / rest:.0f} |",
        "",
        f"Ratio trial / replay (median of the repeats' paired ratios): **{ratio:.3f}** "
        f"(target <= {TARGET_RATIO}; ratio of the medians {trial / replay:.3f}); {replay_check}. "
        f"Trial / rest: {trial / rest:.3f}; replay / rest: {replay / rest:.3f} (the cost of "
        "contact). Repeats trial/replay/rest, CPU [s]: "
        + ", ".join(f"{t:.2f}/{r:.2f}/{b:.2f}"
                    for t, r, b in zip(trial_s, replay_s, rest_s, strict=True))
        + "; wall [s]: " + ", ".join(f"{t:.2f}/{r:.2f}/{b:.2f}" for t, r, b in walls),
        "",
    ]
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
