"""Benchmark: per-step time and path accuracy of DiffIK (each solver) against pink.

Every method drives the `tcp` frame of the same Pinocchio UR5e model along the same
Cartesian reference (a 5 cm circle with a vertical wobble and a tool roll, 2 ms steps),
integrating its own joint steps (q <- q + dq) from the same start. Timed per step, in the
same process, interleaved over repetitions:

- DiffIK: `step(q, target)` plus `q + dq`.
- pink: `set_target` + `solve_ik` + `integrate_inplace` (which refreshes kinematics).

Run: `.venv/bin/python bench/bench_ik.py` (writes bench/results/ik.md).
"""

from __future__ import annotations

import argparse
import datetime
import gc
import platform
import sys
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from machine import cpu_model

from bt_cable.robots.ik import DiffIK
from bt_cable.robots.pose import Pose, rotation_about
from bt_cable.robots.ur5e.pin_model import build_pinocchio_model

Array = npt.NDArray[np.float64]

DT = 0.002  # [s]
DAMPING = 1e-6
Q0 = np.array([0.3, -1.9, 1.9, -1.6, -1.57, 0.2])  # [rad], well inside limits
RADIUS = 0.05  # [m]
PERIOD = 4.0  # [s]


@dataclass
class RunResult:
    """One method over the path once."""

    step_us: Array
    pos_err: Array  # [m]
    rot_err: Array  # [rad]


def reference_path(model: pin.Model, steps: int) -> list[Pose]:
    """Reference tcp poses at t = k * DT, k = 1..steps."""
    data = model.createData()
    fid = model.getFrameId("tcp")
    pin.framesForwardKinematics(model, data, Q0)
    start = Pose(data.oMf[fid].rotation, data.oMf[fid].translation)
    out = []
    w = 2.0 * np.pi / PERIOD
    for k in range(1, steps + 1):
        t = k * DT
        offset = np.array([RADIUS * (np.cos(w * t) - 1.0), RADIUS * np.sin(w * t),
                           0.02 * np.sin(2.0 * w * t)])
        rot = start.rotation @ rotation_about([0.0, 0.0, 1.0], 0.3 * np.sin(w * t))
        out.append(Pose(rot, start.translation + offset))
    return out


def _errors(model: pin.Model, qs: list[Array], refs: list[Pose]) -> tuple[Array, Array]:
    data = model.createData()
    fid = model.getFrameId("tcp")
    pe, re = [], []
    for q, ref in zip(qs, refs, strict=True):
        pin.framesForwardKinematics(model, data, q)
        m = data.oMf[fid]
        dp, dr = Pose(m.rotation, m.translation).error_to(ref)
        pe.append(dp)
        re.append(dr)
    return np.array(pe), np.array(re)


def run_diffik(model: pin.Model, refs: list[Pose], solver: str) -> RunResult:
    """DiffIK with `solver` over the path."""
    ik = DiffIK(model, frame="tcp", solver=solver, dt=DT, gain=1.0, damping=DAMPING)
    q = Q0.copy()
    times = np.empty(len(refs))
    qs = []
    clock = time.perf_counter
    for k, target in enumerate(refs):
        t0 = clock()
        q = q + ik.step(q, target)
        times[k] = clock() - t0
        qs.append(q)
    pe, re = _errors(model, qs, refs)
    return RunResult(times * 1e6, pe, re)


def run_pink(model: pin.Model, refs: list[Pose], solver: str) -> RunResult:
    """pink (FrameTask, default configuration and velocity limits) over the path."""
    import pink

    targets = [pin.SE3(p.rotation, p.translation) for p in refs]
    configuration = pink.Configuration(model, model.createData(), Q0.copy())
    task = pink.FrameTask("tcp", position_cost=1.0, orientation_cost=1.0, gain=1.0)
    times = np.empty(len(refs))
    qs = []
    clock = time.perf_counter
    for k, target in enumerate(targets):
        t0 = clock()
        task.set_target(target)
        velocity = pink.solve_ik(configuration, [task], DT, solver=solver, damping=DAMPING)
        configuration.integrate_inplace(velocity, DT)
        times[k] = clock() - t0
        qs.append(configuration.q.copy())
    pe, re = _errors(model, qs, refs)
    return RunResult(times * 1e6, pe, re)


def build_parser() -> argparse.ArgumentParser:
    """Command-line options."""
    p = argparse.ArgumentParser(prog="bench_ik", description=__doc__.splitlines()[0])
    p.add_argument("--steps", type=int, default=3000, help="steps per run (>= 2000)")
    p.add_argument("--reps", type=int, default=3, help="interleaved repetitions")
    p.add_argument("--solvers", default="daqp,osqp,qpsolvers:daqp",
                   help="DiffIK solvers, comma separated")
    p.add_argument("--pink-solver", default="daqp", help="QP solver pink uses")
    p.add_argument("--out", type=Path, default=Path(__file__).parent / "results" / "ik.md",
                   help="markdown report to write ('-' for none)")
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run the benchmark, print the report and write it."""
    args = build_parser().parse_args(argv)
    if args.steps < 2000:
        print("bench_ik: error: --steps must be >= 2000", file=sys.stderr)
        return 2
    model = build_pinocchio_model(pose_tool0_tcp=Pose.from_translation([0.0, 0.0, 0.15]))
    refs = reference_path(model, args.steps)
    methods: dict[str, Callable[[], RunResult]] = {}
    for s in [x.strip() for x in args.solvers.split(",") if x.strip()]:
        methods[f"DiffIK {s}"] = lambda s=s: run_diffik(model, refs, s)  # type: ignore[misc]
    pink_name = f"pink {args.pink_solver}"
    methods[pink_name] = lambda: run_pink(model, refs, args.pink_solver)

    results: dict[str, list[RunResult]] = {name: [] for name in methods}
    for fn in methods.values():  # warm-up (imports, allocations)
        fn()
    gc_was = gc.isenabled()
    gc.disable()
    try:
        for _ in range(args.reps):
            for name, fn in methods.items():
                results[name].append(fn())
    finally:
        if gc_was:
            gc.enable()

    pink_median = float(np.median(np.concatenate([r.step_us for r in results[pink_name]])))
    command = " ".join([Path(sys.executable).name, *sys.argv]) if argv is None else \
        "bench_ik " + " ".join(argv)
    lines = [
        "# Differential IK: per-step time and path accuracy",
        "",
        f"- command: `{command}`",
        f"- machine: {platform.platform()}, CPU {cpu_model()}, Python {platform.python_version()}",
        f"- date: {datetime.datetime.now(datetime.UTC).strftime('%Y-%m-%d %H:%M UTC')}",
        f"- libraries: pinocchio {pin.__version__}, {_versions()}",
        f"- path: UR5e `tcp` (0.15 m past tool0), {RADIUS * 100:.0f} cm circle + 2 cm wobble "
        f"+ 0.3 rad roll, period {PERIOD:.0f} s; dt {DT * 1e3:.0f} ms; {args.steps} steps x "
        f"{args.reps} interleaved reps; gain 1, damping {DAMPING:g}, joint position and "
        "velocity limits on",
        "",
        "| method | median step [us] | p90 [us] | speed-up vs pink | max pos err [mm] "
        "| mean pos err [mm] | max rot err [mrad] |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, runs in results.items():
        t = np.concatenate([r.step_us for r in runs])
        pe = np.concatenate([r.pos_err for r in runs])
        re = np.concatenate([r.rot_err for r in runs])
        med = float(np.median(t))
        lines.append(
            f"| {name} | {med:.1f} | {np.percentile(t, 90):.1f} | {pink_median / med:.2f}x "
            f"| {pe.max() * 1e3:.2e} | {pe.mean() * 1e3:.2e} | {re.max() * 1e3:.2e} |")
    lines.append("")
    lines.append("Errors: tcp pose after each step vs the reference pose for that step.")
    report = "\n".join(lines) + "\n"
    print(report)
    if str(args.out) != "-":
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(report)
    return 0


def _versions() -> str:
    from importlib.metadata import version

    return ", ".join(f"{p} {version(p)}" for p in ("pin-pink", "qpsolvers", "daqp", "osqp"))


if __name__ == "__main__":
    raise SystemExit(main())
