"""The adaptive trees against P1-P4 on the same scenes: paired clearance and McNemar's test.

Pairs every trial of the adaptive store with the Table II store's trials of the same
scene (port state, environment class, preset, seed): only scenes present in both count.
"Cleared" is the evaluation camera's verdict after the run (occlusion below o_th), for
the adaptive trees as for P1-P4. Run from the repository root:

    .venv/bin/python docs/results/adaptive/compare.py docs/results/adaptive/eval.sqlite \\
        docs/results/table2/eval.sqlite
"""

from __future__ import annotations

import statistics
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

from bt_cable.eval.record import SceneKey, TrialRecord
from bt_cable.eval.stats import mcnemar_exact, wilson_interval
from bt_cable.eval.store import ResultStore

Trials = Mapping[SceneKey, TrialRecord]


def load(folder: str) -> dict[str, dict[SceneKey, TrialRecord]]:
    """policy -> scene -> record of a result store (opened read-only)."""
    path = Path(folder)
    with ResultStore(path / "eval.sqlite" if path.is_dir() else path, readonly=True) as store:
        records = store.records()
    out: dict[str, dict[SceneKey, TrialRecord]] = {}
    for r in records:
        k = r.key
        out.setdefault(r.policy, {})[SceneKey(k.port_state, k.env_class, k.preset, k.seed)] = r
    return out


def in_tree_cleared(record: TrialRecord) -> bool | None:
    """The tree's own last IsPortClear verdict, or None when the tree has none."""
    in_tree = (record.result.get("clearance") or {}).get("in_tree") or {}
    return in_tree.get("cleared")


def pct(k: int, n: int) -> str:
    """'r % [lo, hi] (k/n)' with the 95 % Wilson interval."""
    lo, hi = wilson_interval(k, n)
    return f"{100 * k / max(n, 1):.1f} [{100 * lo:.1f}, {100 * hi:.1f}] ({k}/{n})"


def mean_time(trials: Trials, scenes: Sequence[SceneKey], cleared_only: bool) -> str:
    """Mean simulated time of the scenes' trials (of the cleared ones only) [s], or '-'."""
    times = [trials[s].sim_time for s in scenes if trials[s].cleared or not cleared_only]
    return f"{statistics.fmean(times):.1f}" if times else "-"


def compare(adaptive: Mapping[str, Trials], fixed: Mapping[str, Trials]) -> str:
    """Markdown tables: rates on the shared scenes, McNemar against each fixed policy."""
    lines = ["| port | policy | cleared | McNemar vs adaptive (b/c, p) | mean sim time [s] "
             "| time to clear [s] |", "|---|---|---|---|---|---|"]
    notes = []
    for port in ("empty", "occupied"):
        name = f"adaptive_{port}" if f"adaptive_{port}" in adaptive else "adaptive"
        a = {k: v for k, v in adaptive.get(name, {}).items() if k.port_state == port}
        shared = sorted(set(a).intersection(*(
            {k for k in fixed[p] if k.port_state == port} for p in ("p1", "p2", "p3", "p4")
            if p in fixed)))
        # A physics fault is not a measurement (docs/results.md): its scene is left out
        # of the pairing, and counted.
        faults = [s for s in shared if a[s].outcome == "fault"
                  or any(fixed[p][s].outcome == "fault" for p in fixed if s in fixed[p])]
        shared = [s for s in shared if s not in faults]
        if not shared:
            continue
        k = sum(bool(a[s].cleared) for s in shared)
        lines.append(f"| {port} | adaptive | {pct(k, len(shared))} | - | "
                     f"{mean_time(a, shared, False)} | {mean_time(a, shared, True)} |")
        for p in ("p1", "p2", "p3", "p4"):
            f = fixed.get(p, {})
            kf = sum(bool(f[s].cleared) for s in shared)
            b = sum(bool(a[s].cleared) and not f[s].cleared for s in shared)
            c = sum(bool(f[s].cleared) and not a[s].cleared for s in shared)
            lines.append(f"| {port} | {p} | {pct(kf, len(shared))} | {b}/{c}, "
                         f"p = {mcnemar_exact(b, c):.3f} | "
                         f"{mean_time(f, shared, False)} | {mean_time(f, shared, True)} |")
        verdicts = [(in_tree_cleared(a[s]), bool(a[s].cleared)) for s in shared
                    if in_tree_cleared(a[s]) is not None]
        disagree = sum(t != e for t, e in verdicts)
        notes.append(f"{port}: {len(shared)} shared scenes (seeds "
                     f"{shared[0].seed}-{shared[-1].seed}"
                     + (f", less {', '.join(str(s.seed) for s in faults)}: a physics fault"
                        if faults else "")
                     + f"); the tree's own last IsPortClear and the evaluation camera "
                     f"disagree on {disagree} of {len(verdicts)}")
    return "\n".join(lines + [""] + [f"- {n}" for n in notes])


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    print(compare(load(argv[0]), load(argv[1])))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
