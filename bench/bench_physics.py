"""Where a physics step of a settled scene spends its time, and what solver settings buy.

Usage (from the repository root):

    MUJOCO_GL=egl .venv/bin/python bench/bench_physics.py [--scene default] [--seed 0]
        [--steps 150] [--repeats 3] [--out bench/results/physics.md]

It settles one scene as the trials do, then, from that same state, runs `--steps` bare
`mujoco.mj_step` calls per variant (Newton at two tolerances, CG). Variants alternate
within each repeat; medians are reported with the ratio to the baseline run in the same
process. It answers how much
cheaper a trial can get on a CPU without changing the scene.

The baseline is Newton with tolerance 1e-6 (what every preset used first); the per-stage
split (MuJoCo's own timers) is taken from the baseline.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
import numpy as np
from machine import cpu_model

from bt_cable.backends import BackendOptions
from bt_cable.sim.backend import SETTLED_STATE_SPEC, settle_scene
from bt_cable.sim.scene.cell import build

STAGES = ("POSITION", "POS_COLLISION", "POS_MAKE", "VELOCITY", "CONSTRAINT", "ADVANCE")

Setter = Callable[[mujoco.MjOption], None]


def _solver(solver: mujoco.mjtSolver, tolerance: float) -> Setter:
    def apply(opt: mujoco.MjOption) -> None:
        opt.solver, opt.tolerance = solver, tolerance
    return apply


VARIANTS: dict[str, Setter] = {
    "Newton, tol 1e-6": _solver(mujoco.mjtSolver.mjSOL_NEWTON, 1e-6),
    "Newton, tol 1e-5": _solver(mujoco.mjtSolver.mjSOL_NEWTON, 1e-5),
    "CG, tol 1e-6": _solver(mujoco.mjtSolver.mjSOL_CG, 1e-6),
}
"""The first is the baseline; the scene's own (preset) setting is marked in the table."""


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="default")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--steps", type=int, default=150)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    settled = settle_scene(BackendOptions(seed=args.seed, scene=args.scene))
    model, data = build(settled.spec)
    shipped = (model.opt.solver, model.opt.tolerance)
    times: dict[str, list[float]] = {name: [] for name in VARIANTS}
    iterations: dict[str, list[float]] = {name: [] for name in VARIANTS}
    stage_ms: dict[str, list[float]] = {s: [] for s in STAGES}
    for _ in range(args.repeats):
        for k, (name, setter) in enumerate(VARIANTS.items()):
            setter(model.opt)
            mujoco.mj_setState(model, data, settled.state, SETTLED_STATE_SPEC)
            mujoco.mj_forward(model, data)
            for timer in data.timer:
                timer.duration, timer.number = 0.0, 0
            its = []
            t0 = time.perf_counter()
            for _ in range(args.steps):
                mujoco.mj_step(model, data)
                its.append(int(data.solver_niter[0]))
            times[name].append((time.perf_counter() - t0) / args.steps)
            iterations[name].append(float(np.mean(its)))
            if k == 0:
                for stage in STAGES:
                    timer = data.timer[getattr(mujoco.mjtTimer, f"mjTIMER_{stage}")]
                    stage_ms[stage].append(timer.duration / args.steps * 1e3)

    base = statistics.median(times[next(iter(VARIANTS))])
    cfg = settled.spec.config
    lines = [
        "## Physics step: where the time goes",
        "",
        f"- command: `MUJOCO_GL=egl .venv/bin/python bench/bench_physics.py --scene "
        f"{args.scene} --seed {args.seed} --steps {args.steps} --repeats {args.repeats}`",
        f"- machine: {platform.machine()}, {cpu_model()}, {os.cpu_count()} cores; "
        f"mujoco {mujoco.__version__}",
        f"- date: {datetime.now(UTC).strftime('%Y-%m-%d')}",
        f"- scene: preset {cfg.preset}, {cfg.n_cables} cables x {cfg.segments} segments, "
        f"nv {model.nv}, timestep {cfg.timestep * 1e3:g} ms; after {args.steps} steps "
        f"{data.ncon} contacts, {data.nefc} constraint rows",
        "",
        "| variant | median [ms/step] | ratio to Newton 1e-6 | mean solver iterations |",
        "|---|---:|---:|---:|",
    ]
    probe = mujoco.MjOption()
    for name, setter in VARIANTS.items():
        setter(probe)
        mark = " (the preset's)" if (probe.solver, probe.tolerance) == shipped else ""
        med = statistics.median(times[name])
        lines.append(f"| {name}{mark} | {med * 1e3:.2f} | {med / base:.2f} | "
                     f"{statistics.median(iterations[name]):.1f} |")
    lines += ["", "Newton 1e-6, median per stage (MuJoCo timers; POS_* are part of "
              "POSITION):", "", "| stage | [ms/step] | share |", "|---|---:|---:|"]
    for stage in STAGES:
        med = statistics.median(stage_ms[stage])
        lines.append(f"| {stage.lower()} | {med:.2f} | {med / (base * 1e3):.0%} |")
    lines.append("")
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
