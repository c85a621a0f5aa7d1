"""Table IV (paper VI-D) from the bt-eval store: success rates with 95 % Wilson intervals.

Run from the repository root:

    .venv/bin/python docs/results/table4/table4.py docs/results/table4/store/eval.sqlite

For the full task it also splits the rate as the paper does: "parting" is the share of
trials whose decluttering ended with the port clear (the insertion started), and
"insertion given clear" the share of those in which the transceiver was seated (the
tree succeeded, or failed only afterwards: releasing the module, retracting the gripper
or closing the withdrawn chopstick).
"""

from __future__ import annotations

import sqlite3
import sys
from collections import Counter

from bt_cable.eval.stats import wilson_interval


def rate(k: int, n: int) -> str:
    """'k/n = r % [lo, hi]'."""
    lo, hi = wilson_interval(k, n)
    return f"{k}/{n} = {100.0 * k / max(n, 1):.2f} % [{100 * lo:.1f}, {100 * hi:.1f}]"


def main(db: str) -> None:
    con = sqlite3.connect(db)
    sweeps = [r[0] for r in con.execute("SELECT DISTINCT sweep FROM trials ORDER BY sweep")]
    for sweep in sweeps:
        rows = con.execute(
            "SELECT env_class, seed, outcome, failed_path, failed_reason, sim_time "
            "FROM trials WHERE sweep = ? ORDER BY env_class, seed", (sweep,)).fetchall()
        n = len(rows)
        ok = sum(r[2] == "success" for r in rows)
        print(f"{sweep}: {rate(ok, n)}, mean {sum(r[5] for r in rows) / n:.1f} s simulated")
        for env in sorted({r[0] for r in rows}):
            sub = [r for r in rows if r[0] == env]
            print(f"  {env}: {rate(sum(r[2] == 'success' for r in sub), len(sub))}")
        if "full_task" in sweep:
            def after_declutter(path: str | None) -> bool:
                return path is not None and ("InsertTransceiverFSM" in path
                                             or path.endswith("/CloseOutside"))

            def after_seating(path: str | None) -> bool:
                return path is not None and (path.endswith(("/ReleaseTransceiver",
                                                            "/CloseOutside"))
                                             or path == "/FullTask/InsertTransceiverFSM/"
                                                        "RetractGripper")
            started = [r for r in rows if r[2] == "success" or after_declutter(r[3])]
            seated = [r for r in rows if r[2] == "success" or after_seating(r[3])]
            print(f"  parting (port clear, insertion started): {rate(len(started), n)}")
            print(f"  insertion given clear: {rate(len(seated), len(started))}")
            print(f"  transceiver seated: {rate(len(seated), n)}")
        failures = Counter((r[3], r[4] or "") for r in rows if r[2] != "success")
        for (path, reason), count in failures.most_common():
            print(f"  {count} x {path}: {reason}")


if __name__ == "__main__":
    main(sys.argv[1])
