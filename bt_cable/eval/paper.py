"""Our clearance rates beside the paper's Table II, from a `bt-eval report` JSON.

    python -m bt_cable.eval.paper RUN/report/report.json [--preset default]

prints the two Markdown tables that docs/results.md shows for a Table II sweep: the
rates at the report's threshold with Wilson intervals beside the paper's, and per tree
the mean occlusion before and after with the rates at looser thresholds (read off the
stored threshold curves, no rerun).
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from bt_cable.task import PORT_STATES

#: Paper Table II, clearance rate [%] over 500 simulated scenes: policy -> port state.
PAPER_TABLE2: dict[str, dict[str, float]] = {
    "p1": {"empty": 93.8, "occupied": 76.8},
    "p2": {"empty": 90.6, "occupied": 87.4},
    "p3": {"empty": 90.8, "occupied": 83.4},
    "p4": {"empty": 93.8, "occupied": 85.6},
}


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def _rows(report: Mapping[str, Any], preset: str, env_class: str) -> list[dict[str, Any]]:
    return [r for r in report["rates"] if r["preset"] == preset and r["env_class"] == env_class
            and r["policy"] in PAPER_TABLE2]


def table2_markdown(report: Mapping[str, Any], preset: str = "default",
                    env_class: str = "semi-chaotic") -> str:
    """Ours at the report's threshold (rate [Wilson 95 %] (cleared/measured)) beside the
    paper's, per policy and port state; "—" where the sweep has no such trials."""
    rows = _rows(report, preset, env_class)
    lines = ["| policy | empty: ours | empty: paper | occupied: ours | occupied: paper |",
             "|---|---|---|---|---|"]
    for policy in sorted(PAPER_TABLE2):
        cells = [policy.upper()]
        for port in PORT_STATES:
            r = next((x for x in rows if x["policy"] == policy and x["port_state"] == port),
                     None)
            cells.append("—" if r is None or not r["measured"] else
                         f"{_pct(r['rate'])} [{_pct(r['low'])}, {_pct(r['high'])}] "
                         f"({r['cleared']}/{r['measured']})")
            cells.append(f"{PAPER_TABLE2[policy][port]:.1f}")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def rate_at(report: Mapping[str, Any], key: str, threshold: float) -> float:
    """The stored threshold curve of condition `key` at `threshold`.

    Raises:
        KeyError: No curve for `key`, or `threshold` is not one of the curve's points.
    """
    thresholds: Sequence[float] = report["thresholds"]
    for i, t in enumerate(thresholds):
        if abs(t - threshold) < 1e-9:
            return float(report["curves"][key][i])
    raise KeyError(f"threshold {threshold} is not on the stored curves "
                   f"({thresholds[0]}..{thresholds[-1]})")


def occlusion_markdown(report: Mapping[str, Any], preset: str = "default",
                       env_class: str = "semi-chaotic",
                       looser: Sequence[float] = (0.05, 0.10)) -> str:
    """Per tree: mean occlusion before and after, and the rates at looser thresholds."""
    header = ["policy", "port", "mean occlusion before", "after",
              *(f"at o_th {100 * t:g} %" for t in looser)]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    rows = sorted(_rows(report, preset, env_class),
                  key=lambda r: (PORT_STATES.index(r["port_state"]), r["policy"]))
    for r in rows:
        key = f"{preset}/{env_class}/{r['port_state']}/{r['policy']}"
        n = r["measured"]
        cells = [r["policy"].upper(), r["port_state"],
                 f"{_pct(r['mean_before'])} %" if r["mean_before"] is not None else "—",
                 f"{_pct(r['mean_after'])} %" if r["mean_after"] is not None else "—"]
        for t in looser:
            rate = rate_at(report, key, t)
            cells.append(f"{100 * rate:.0f} % ({round(rate * n)}/{n})")
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    """Print both tables for a report JSON; 2 on a missing or unreadable file."""
    parser = argparse.ArgumentParser(prog="python -m bt_cable.eval.paper",
                                     description="Our Table II beside the paper's.")
    parser.add_argument("report", type=Path, help="report.json written by bt-eval report")
    parser.add_argument("--preset", default="default")
    parser.add_argument("--env-class", default="semi-chaotic")
    args = parser.parse_args(argv)
    try:
        report = json.loads(args.report.read_text())
        text = (table2_markdown(report, args.preset, args.env_class) + "\n"
                + occlusion_markdown(report, args.preset, args.env_class))
    except (OSError, ValueError, KeyError) as exc:
        print(f"{parser.prog}: error: {args.report}: {type(exc).__name__}: {exc}",
              file=sys.stderr)
        return 2
    sys.stdout.write(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
