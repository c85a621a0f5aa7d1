"""What the inextensible cables cost: a physics step with the stiff edge constraint of the
scene against MuJoCo's default one, from the same settled state.

Usage (from the repository root):

    MUJOCO_GL=egl .venv/bin/python bench/bench_edge_constraint.py [--scene default]
        [--seed 1000] [--steps 250] [--repeats 5] [--out bench/results/edge_constraint.md]

The scene's cables keep their edge lengths with a constraint of time constant two physics
steps and impedance 0.99-0.999 (docs/fidelity.md, "Cable length"); MuJoCo's default is
20 ms and 0.9-0.95. Both variants alternate within each repeat, each starting from the
settled state; medians are reported with the ratio to the default (the baseline, run in
the same process). The largest edge strain after the steps is reported beside the time.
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
from bt_cable.sim.backend import SETTLED_STATE_SPEC, settle_scene
from bt_cable.sim.scene.cell import build

DEFAULT_SOLREF = (0.02, 1.0)
DEFAULT_SOLIMP = (0.9, 0.95, 0.001, 0.5, 2.0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scene", default="default")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--steps", type=int, default=250)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()

    settled = settle_scene(BackendOptions(seed=args.seed, scene=args.scene))
    model, data = build(settled.spec)
    edges = np.flatnonzero(model.eq_type == mujoco.mjtEq.mjEQ_FLEX)
    variants = {
        "MuJoCo default (20 ms, 0.9-0.95)": (np.array(DEFAULT_SOLREF), np.array(DEFAULT_SOLIMP)),
        "scene (2 steps, 0.99-0.999)": (model.eq_solref[edges].copy(),
                                        model.eq_solimp[edges].copy()),
    }
    free = np.flatnonzero(model.flexedge_rigid == 0)
    times: dict[str, list[float]] = {name: [] for name in variants}
    strain: dict[str, float] = {}
    for _ in range(args.repeats):
        for name, (solref, solimp) in variants.items():
            model.eq_solref[edges] = solref
            model.eq_solimp[edges] = solimp
            mujoco.mj_setState(model, data, settled.state, SETTLED_STATE_SPEC)
            t0 = time.perf_counter()
            for _ in range(args.steps):
                mujoco.mj_step(model, data)
            times[name].append((time.perf_counter() - t0) / args.steps)
            strain[name] = float(np.max(data.flexedge_length[free]
                                        / model.flexedge_length0[free]))

    base = statistics.median(next(iter(times.values())))
    lines = [
        "## Inextensible cables: cost of the stiff edge constraint",
        "",
        f"- command: `MUJOCO_GL=egl .venv/bin/python bench/bench_edge_constraint.py --scene "
        f"{args.scene} --seed {args.seed} --steps {args.steps} --repeats {args.repeats}`",
        f"- machine: {platform.machine()}, {cpu_model()}, {os.cpu_count()} cores; "
        f"mujoco {mujoco.__version__}",
        f"- date: {datetime.now(UTC).strftime('%Y-%m-%d')}",
        f"- scene: preset {args.scene}, nv {model.nv}, {edges.size} cables, "
        f"{free.size} free edges",
        "",
        "| edge constraint | median [ms/step] | ratio to the default | largest strain after |",
        "|---|---:|---:|---:|",
    ]
    for name, samples in times.items():
        med = statistics.median(samples)
        lines.append(f"| {name} | {med * 1e3:.2f} | {med / base:.3f} | {strain[name]:.3f} |")
    lines.append("")
    text = "\n".join(lines)
    print(text)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)


if __name__ == "__main__":
    main()
