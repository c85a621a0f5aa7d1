"""Physics cost of the shipped default scene per sim second, against today's reference.

Usage (from the repository root):

    MUJOCO_GL=egl .venv/bin/python bench/bench_throughput.py [--quick] [--seed 1000]
        [--tree p4_empty] [--sim-time 12] [--repeats 5] [--out bench/results/throughput.md]

The shipped configuration is whatever `SceneConfig(preset="default")` resolves to now
(cables, their discretisation, solver and timestep from `PRESETS` and the scene code), so
the ratio stays true when the scene changes. The reference is the configuration the
throughput work started from: Newton, 4 ms, 25 uniform segments per cable; the script
refuses to run if the scene code no longer builds uniform 25-edge cables for it.

A trial of `--tree` runs once under the shipped configuration for `--sim-time` [s] of sim
time with every control logged (`bt_cable.sim.fidelity.record`); its controls (they drive
only the arms and tools) are then replayed on the same seed's scene settled under each
configuration, alternating between the two in this process, `--repeats` times. Cost: wall
time of `mj_step` per second of sim time, median over the repeats. The last line printed is
the ratio shipped / reference. `--quick` (about 2-3 minutes on a loaded 2-core machine):
3 s of sim time, 3 repeats, the two alternating in ABBA order.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import sys
from datetime import UTC, datetime
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco
from machine import cpu_model

from bt_cable.backends import BackendOptions
from bt_cable.sim import fidelity
from bt_cable.sim.fidelity import PhysicsConfig
from bt_cable.sim.scene import compile_scene

REFERENCE_SEGMENTS = 25
"""Edges per cable of the reference scene."""
UNIFORM_RATIO = 1.5
"""Largest longest/shortest rest edge length within a cable that still counts as uniform
(the arc-length resampling gives about 1.2)."""
REFERENCE = PhysicsConfig("reference: newton 4 ms, 25 uniform", "newton", 0.004)


def check_uniform(model: mujoco.MjModel, edges: int) -> None:
    """Raise SystemExit(2) unless every flex has `edges` edges of near-equal rest length."""
    for f in range(model.nflex):
        a, n = int(model.flex_edgeadr[f]), int(model.flex_edgenum[f])
        lengths = model.flexedge_length0[a:a + n]
        if n != edges or float(lengths.max() / lengths.min()) > UNIFORM_RATIO:
            print(f"bench_throughput: error: the reference scene's cable {f} has {n} edges "
                  f"from {lengths.min() * 1e3:.1f} to {lengths.max() * 1e3:.1f} mm; the "
                  f"reference needs {edges} uniform edges: make `reference_options` ask the "
                  "scene code for them", file=sys.stderr)
            raise SystemExit(2)


def reference_options(seed: int) -> BackendOptions:
    """The reference scene: the default preset with 25 edges per cable."""
    return BackendOptions(seed=seed, scene="default", segments=REFERENCE_SEGMENTS)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="3 s of sim time, 3 repeats")
    parser.add_argument("--seed", type=int, default=1000)
    parser.add_argument("--tree", default="p4_empty")
    parser.add_argument("--sim-time", type=float, default=12.0, help="[s]")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args(argv)
    if args.quick:
        args.sim_time, args.repeats = 3.0, 3
    if not (args.sim_time > 0 and args.repeats >= 1):
        print("bench_throughput: error: --sim-time must be > 0 and --repeats >= 1",
              file=sys.stderr)
        return 2
    shipped = fidelity.shipped_config()
    shipped_options = BackendOptions(seed=args.seed, scene="default")
    ref_options = reference_options(args.seed)
    try:
        tree = fidelity.tree_task(args.tree)
    except Exception as exc:
        print(f"bench_throughput: error: --tree {args.tree}: {exc}", file=sys.stderr)
        return 2
    rec = fidelity.record(shipped_options, tree, config=shipped, budget_s=args.sim_time)
    scenes = {"shipped": (shipped, rec.settled),
              "reference": (REFERENCE, fidelity.settle_under(ref_options, REFERENCE))}
    ref_model = compile_scene(scenes["reference"][1].spec)
    check_uniform(ref_model, REFERENCE_SEGMENTS)
    ship_model = compile_scene(rec.settled.spec)
    cost: dict[str, list[float]] = {k: [] for k in scenes}
    order = list(scenes.items())
    for r in range(args.repeats):
        # Alternate which goes first (ABBA...), so that drift and warm-up cancel.
        for name, (config, settled) in order if r % 2 == 0 else order[::-1]:
            trace = fidelity.replay(rec, config, settled=settled)
            cost[name].append(trace.cost_per_sim_s)
            print(f"{name}: {trace.cost_per_sim_s:.3f} s/s", file=sys.stderr, flush=True)
    med = {k: statistics.median(v) for k, v in cost.items()}
    ratio = med["shipped"] / med["reference"]
    edges = [int(n) for n in ship_model.flex_edgenum]
    lines = [
        "## Physics cost per sim second: shipped default scene vs reference", "",
        f"- command: `python bench/bench_throughput.py{' --quick' if args.quick else ''} "
        f"--seed {args.seed} --tree {args.tree} --sim-time {args.sim_time:g} --repeats "
        f"{args.repeats}`",
        f"- date: {datetime.now(UTC).isoformat(timespec='seconds')}",
        f"- machine: {platform.machine()}, {cpu_model()}, {os.cpu_count()} cores, "
        f"mujoco {mujoco.__version__}; load average {os.getloadavg()[0]:.1f} at the end "
        "(shared: read the ratio)",
        f"- controls: {args.tree} on seed {args.seed}, "
        f"{rec.end_time - float(rec.times[0]):.1f} s of sim time, "
        "recorded under the shipped configuration, replayed on both scenes",
        f"- shipped: {shipped.solver}, {shipped.timestep * 1e3:g} ms, "
        f"{ship_model.nflex} cables, {min(edges)}-{max(edges)} edges per cable, "
        f"nv {ship_model.nv}",
        f"- reference: newton, 4 ms, {ref_model.nflex} cables x {REFERENCE_SEGMENTS} "
        f"uniform edges, nv {ref_model.nv}", "",
        "| configuration | median cost [s wall / s sim] | runs |", "|---|---:|---|",
        *(f"| {k} | {med[k]:.3f} | {', '.join(f'{x:.3f}' for x in v)} |"
          for k, v in cost.items()), "",
        f"Ratio shipped / reference: **{ratio:.3f}**", ""]
    text = "\n".join(lines)
    if args.out is not None:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(text)
    print(text)
    print(f"{ratio:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
