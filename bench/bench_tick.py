"""Tick cost of the runner [us]: bare py_trees tick vs. Runner with recording off and on.

Usage (from the repository root):

    .venv/bin/python bench/bench_tick.py [--tree trees/full_task.yaml] [--ticks 2000]
        [--repeats 5] [--out bench/results/tick.md]

Without --tree, trees/full_task.yaml is used when it exists and the FakeCell test double
(tests/support/fake_cell.py) can drive it; otherwise a synthetic 40-node tree whose
every node is visited on every tick (memory-less sequences in a parallel, under retry
and timeout decorators) is ticked against a no-op cell.

A tick's cost is the wall time from the end of one `cell.advance` to the start of the
next: health check, clock read, the tree's tick, and (runner) status tracking and
recording. The backend's own `advance` is not counted. The bare baseline does the same
health check and clock read around `for _ in root.tick(): pass`, in the same process.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import tempfile
import time
from collections.abc import Callable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import py_trees

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "tests" / "support"))

from machine import cpu_model  # noqa: E402

from bt_cable.leaf import Leaf, Status  # noqa: E402
from bt_cable.recording.run_folder import RunFolder  # noqa: E402
from bt_cable.robots.interface import Cell, Clock, Fault, PortInfo  # noqa: E402
from bt_cable.robots.pose import Pose  # noqa: E402
from bt_cable.runner import Runner  # noqa: E402

TARGET_US = 200.0


# -- a no-op cell and leaves for the synthetic tree ----------------------------------------
class _Clock(Clock):
    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t


class NoopCell(Cell):
    """A cell that only keeps time."""

    def __init__(self) -> None:
        self.clock = _Clock()

    def target_port(self) -> PortInfo:
        return PortInfo(Pose.identity(), 0.014, 0.009, False)

    def advance(self, dt: float) -> None:
        self.clock.t += dt

    def health(self) -> Fault | None:
        return None

    def safe_stop(self) -> None:
        pass


class Spin(Leaf):
    """Runs forever, measuring something every tick."""

    NODE_TYPE = "Spin"

    def step(self) -> Status:
        self.measure(progress=self.elapsed())
        return Status.RUNNING


class Pass(Leaf):
    """Succeeds at once (re-run every tick by a memory-less sequence)."""

    NODE_TYPE = "Pass"

    def step(self) -> Status:
        return self.succeed("ok")


def synthetic_tree() -> py_trees.behaviour.Behaviour:
    """40 nodes, all visited every tick."""
    from bt_cable.nodes.decorators import Retry, Timeout

    branches: list[py_trees.behaviour.Behaviour] = []
    for b in range(5):
        leaves: list[py_trees.behaviour.Behaviour] = [Pass(f"Pass{b}.{i}") for i in range(5)]
        leaves.append(Spin(f"Spin{b}"))
        branch: py_trees.behaviour.Behaviour = py_trees.composites.Sequence(
            f"Branch{b}", memory=False, children=leaves)
        if b in (0, 1):
            branch = Retry(f"Retry{b}", branch, attempts=3)
        elif b in (2, 3):
            branch = Timeout(f"Timeout{b}", branch, duration=1e9)
        branches.append(branch)
    root = py_trees.composites.Parallel(
        "Root", policy=py_trees.common.ParallelPolicy.SuccessOnAll(synchronise=False),
        children=branches)
    assert sum(1 for _ in root.iterate()) == 40
    return root


# -- timing -------------------------------------------------------------------------------
class TimedCell(Cell):
    """Delegates to a cell and stamps each `advance` call [ns]."""

    def __init__(self, inner: Cell) -> None:
        self.inner = inner
        self.clock = inner.clock
        for name in ("chopstick_arm", "chopstick", "gripper_arm", "gripper", "camera"):
            if hasattr(inner, name):
                setattr(self, name, getattr(inner, name))
        self.enter: list[int] = []
        self.leave: list[int] = []

    def target_port(self) -> PortInfo:
        return self.inner.target_port()

    def advance(self, dt: float) -> None:
        self.enter.append(time.perf_counter_ns())
        self.inner.advance(dt)
        self.leave.append(time.perf_counter_ns())

    def health(self) -> Fault | None:
        return self.inner.health()

    def safe_stop(self) -> None:
        self.inner.safe_stop()

    def costs_us(self) -> list[float]:
        """Per-tick cost, skipping the first tick (it includes setup)."""
        return [(e - s) / 1e3 for s, e in zip(self.leave[:-1], self.enter[1:], strict=True)]


def bare(root: py_trees.behaviour.Behaviour, cell: Cell, ticks: int,
         dt: float) -> tuple[list[float], float]:
    """Per-tick costs [us] (first dropped) and mean visits per tick."""
    for node in root.iterate():
        node.setup(robot=cell, operator=None)
    costs = []
    visits = 0
    for _ in range(ticks):
        t0 = time.perf_counter_ns()
        cell.health()
        cell.clock.now()
        for _node in root.tick():
            visits += 1
        costs.append((time.perf_counter_ns() - t0) / 1e3)
        if root.status is not Status.RUNNING:
            break
        cell.advance(dt)
    return costs[1:], visits / max(len(costs), 1)


def runner(root: py_trees.behaviour.Behaviour, cell: Cell, ticks: int, dt: float,
           recording: bool) -> list[float]:
    timed = TimedCell(cell)
    with tempfile.TemporaryDirectory() as tmp:
        recorder = RunFolder(Path(tmp) / "run") if recording else None
        Runner(root, timed, tick_rate_hz=1.0 / dt, budget_s=ticks * dt,
               recorder=recorder).run()
    return timed.costs_us()


def load_full_task(path: Path) -> tuple[Callable[[], Any], Callable[[], Cell], str] | None:
    try:
        from fake_cell import FakeCell  # type: ignore[import-not-found]

        from bt_cable.language.builder import build_tree
        from bt_cable.language.loader import load_tree
    except ImportError as exc:
        print(f"note: {path} not used ({exc}); using the synthetic tree", file=sys.stderr)
        return None
    spec = load_tree(path)
    return (lambda: build_tree(spec)), FakeCell, f"{path.relative_to(REPO)} on FakeCell"


def measure(make_tree: Callable[[], Any], make_cell: Callable[[], Cell], label: str,
            ticks: int, repeats: int) -> list[str]:
    """Markdown section for one tree: the three modes, interleaved over the repeats."""
    dt = 0.02
    results: dict[str, list[float]] = {"bare": [], "runner, recording off": [],
                                       "runner, recording on": []}
    visits = 0.0
    nodes = sum(1 for _ in make_tree().iterate())
    for _ in range(repeats):  # interleave modes so drift hits all of them alike
        for mode in results:
            tree, cell = make_tree(), make_cell()
            if mode == "bare":
                costs, visits = bare(tree, cell, ticks, dt)
            else:
                costs = runner(tree, cell, ticks, dt, recording=mode.endswith("on"))
            results[mode].extend(costs)
    base = statistics.median(results["bare"])
    lines = [
        f"## {label}",
        "",
        f"{nodes} nodes, {visits:.1f} visits per tick on average; up to {ticks} ticks "
        f"(the run ends when the tree does) x {repeats} repeats per mode.",
        "",
        "| mode | median [us] | p90 [us] | ratio to bare | ticks |",
        "|---|---|---|---|---|",
    ]
    for mode, costs in results.items():
        med = statistics.median(costs)
        p90 = statistics.quantiles(costs, n=10)[-1]
        lines.append(f"| {mode} | {med:.1f} | {p90:.1f} | {med / base:.2f} | {len(costs)} |")
    on = statistics.median(results["runner, recording on"])
    verdict = "meets" if on < TARGET_US else "MISSES"
    lines += ["", f"Runner with recording {verdict} the {TARGET_US:.0f} us target "
              f"(median {on:.1f} us, {on - base:+.1f} us over bare py_trees).", ""]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", type=Path, help="tree file (default trees/full_task.yaml)")
    parser.add_argument("--ticks", type=int, default=2000, help="ticks per repeat")
    parser.add_argument("--repeats", type=int, default=5, help="repeats per mode")
    parser.add_argument("--out", type=Path, default=REPO / "bench" / "results" / "tick.md")
    args = parser.parse_args(argv)

    sections: list[str] = []
    tree_path = args.tree or REPO / "trees" / "full_task.yaml"
    source = load_full_task(tree_path.resolve()) if tree_path.exists() else None
    if source is not None:
        sections += measure(*source, args.ticks, args.repeats)
    sections += measure(synthetic_tree, NoopCell,
                        "synthetic 40-node tree (every node visited every tick), no-op cell",
                        args.ticks, args.repeats)
    command = "python bench/bench_tick.py " + " ".join(argv if argv is not None else sys.argv[1:])
    text = "\n".join([
        "# Tick cost",
        "",
        f"- command: `{command.strip()}`",
        f"- date: {datetime.now(UTC).isoformat(timespec='seconds')}",
        f"- machine: {platform.platform()}, {cpu_model()}, Python {platform.python_version()}",
        "- a tick's cost: end of one `cell.advance` to the start of the next (health check,",
        "  clock, tree tick, status tracking, recording); the backend's `advance` is not",
        "  counted. Bare: the same health check and clock read around",
        "  `for _ in root.tick(): pass`, same process. First tick of each run dropped.",
        "  Medians, since the machine is shared.",
        "",
        *sections,
    ])
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
