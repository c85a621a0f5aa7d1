"""`bt-eval report`: Markdown, HTML and JSON reports with figures, from a run's store."""

from __future__ import annotations

import html
import json
import os
import re
from dataclasses import dataclass, replace
from pathlib import Path
from urllib.parse import quote

from bt_cable.errors import ConfigurationError
from bt_cable.eval.plots import conditions, plot_heatmaps, plot_rates, plot_thresholds
from bt_cable.eval.record import TrialKey
from bt_cable.eval.store import STORE_FILE, ResultStore
from bt_cable.eval.summary import Summary, TrialRow, summarize
from bt_cable.eval.sweep import RUNS_DIR, trial_run_folder

REPORT_DIR = "report"
FAILURE_TITLE = "Failure attribution"


@dataclass(frozen=True)
class ReportFiles:
    """What `write_report` wrote."""

    markdown: Path
    html: Path
    json: Path
    figures: list[Path]


def load_summary(run: Path, sweep: str | None = None, max_threshold: float = 0.10) -> Summary:
    """Summarize a sweep of the run folder's store (its only sweep when `sweep` is None).

    Raises:
        ConfigurationError: No store, no such sweep, or several sweeps and none named.
    """
    path = run / STORE_FILE if run.is_dir() else run
    if not path.is_file():
        raise ConfigurationError(f"no result store at {path} (run `bt-eval run` first)")
    with ResultStore(path, readonly=True) as store:
        names = store.sweeps()
        if sweep is None:
            if len(names) != 1:
                raise ConfigurationError(
                    f"{path} holds {len(names)} sweeps ({', '.join(names) or 'none'}); "
                    "name one with --sweep")
            sweep = names[0]
        store.sweep_spec(sweep)
        records = store.records(sweep)
    summary = summarize(records, sweep=sweep, max_threshold=max_threshold)
    runs_dir = (run if run.is_dir() else run.parent) / RUNS_DIR
    summary.trial_rows = [replace(t, replay=_replay(runs_dir, sweep, t))
                          for t in summary.trial_rows]
    return summary


def _replay(runs_dir: Path, sweep: str, t: TrialRow) -> str | None:
    """The trial's kept run folder, when it holds a finished run (record.json)."""
    key = TrialKey(sweep, t.tree, t.port_state, t.env_class, t.preset, t.seed)
    folder = trial_run_folder(runs_dir, key)
    return str(folder) if (folder / "record.json").is_file() else None


def write_report(summary: Summary, folder: Path, *, figures: bool = True) -> ReportFiles:
    """Write report.md, report.html, report.json and the PNG figures into `folder`."""
    folder.mkdir(parents=True, exist_ok=True)
    images: list[Path] = []
    if figures and summary.rates:
        images = [*plot_rates(summary, folder), *plot_thresholds(summary, folder),
                  *plot_heatmaps(summary, folder)]
    sections = _sections(summary, [p.name for p in images])
    md = folder / "report.md"
    md.write_text(_markdown(summary, sections))
    page = folder / "report.html"
    page.write_text(_html(summary, sections, folder))
    data = folder / "report.json"
    data.write_text(json.dumps(summary.to_dict(), indent=1) + "\n")
    return ReportFiles(md, page, data, images)


# A section: title, text, table header, table rows, images.
Section = tuple[str, str, list[str], list[list[str]], list[str]]


def _pct(x: float) -> str:
    return f"{100 * x:.1f}"


def _sections(s: Summary, images: list[str]) -> list[Section]:
    out: list[Section] = []
    th = f"{100 * s.threshold:g}%" if s.threshold is not None else "as stored"
    for preset, env in conditions(s):
        rows = [r for r in s.rates if r.preset == preset and r.env_class == env]
        ports = sorted({r.port_state for r in rows})
        table = []
        for policy in sorted({r.policy for r in rows}):
            line = [policy]
            for port in ports:
                r = next((x for x in rows if x.policy == policy and x.port_state == port), None)
                line.append("—" if r is None or not r.measured else
                            f"{_pct(r.rate)} [{_pct(r.low)}, {_pct(r.high)}] "
                            f"({r.cleared}/{r.measured})")
            table.append(line)
        out.append((f"Clearance rate [%] — {preset}, {env}",
                    f"Share of trials whose clearance region is occluded below o_th = {th} "
                    "after the policy, with 95% Wilson score intervals (cleared/measured).",
                    ["policy", *ports], table, []))
    detail = [[r.preset, r.env_class, r.port_state, r.policy, r.tree, str(r.trials),
               str(r.measured), str(r.cleared), _pct(r.rate), f"{_pct(r.low)}–{_pct(r.high)}",
               str(r.cleared_before),
               _pct(r.mean_before) if r.mean_before is not None else "—",
               _pct(r.mean_after) if r.mean_after is not None else "—",
               ", ".join(f"{k} {v}" for k, v in r.outcomes.items())] for r in s.rates]
    out.append(("Per tree", "Trials, measured trials (clearance measured before and after; "
                "worker errors and physics faults are not), cleared, rate [%], 95% CI [%], "
                "scenes already clear before the policy, mean occlusion before/after [%], "
                "tree outcomes.",
                ["preset", "class", "port", "policy", "tree", "trials", "measured", "cleared",
                 "rate", "95% CI", "clear before", "occl. before", "occl. after", "outcomes"],
                detail, []))
    pairs = [[p.preset, p.env_class, p.port_state, p.first, p.second, str(p.pairs),
              str(p.both), str(p.first_only), str(p.second_only), str(p.neither),
              f"{p.p_value:.4g}"] for p in s.pairs]
    out.append(("Paired comparisons (McNemar exact)",
                "Policies on the same scenes (same seed, port state, class and preset). "
                "A only / B only are the discordant pairs; p is the two-sided exact McNemar "
                "test on them (no correction for multiple comparisons).",
                ["preset", "class", "port", "A", "B", "pairs", "both", "A only", "B only",
                 "neither", "p"], pairs, []))
    out.append(("Occlusion-threshold sensitivity (Fig. 7)",
                f"Clearance rate recomputed from the stored occlusion fractions for o_th from "
                f"0 to {100 * s.thresholds[-1]:g}%.", [], [],
                [i for i in images if i.startswith("threshold_")]))
    out.append(("Clearance rates and occlusion (Fig. 10a)", "", [], [],
                [i for i in images if i.startswith("rates_")]))
    out.append(("Cable pixel density in the clearance region (Fig. 10b)",
                "Mean over trials of the share of cable pixels in each cell of the region's "
                "bounding box; 'before' averages each scene once.", [], [],
                [i for i in images if i.startswith("heatmaps_")]))
    failures = [[f.policy, f.port_state, f.path, f.node_type, str(f.count),
                 "; ".join(f"{reason} ({n})" for reason, n in f.reasons)] for f in s.failures]
    out.append((FAILURE_TITLE,
                "Leaf each failed trial is attributed to (or the outcome for budget, fault "
                "and error), how often, and the most common reasons.",
                ["policy", "port", "leaf", "type", "count", "reasons"], failures, []))
    return out


def _markdown(s: Summary, sections: list[Section]) -> str:
    lines = [f"# bt-eval report: {s.sweep}", "", f"{s.trials} trials.", ""]
    for title, text, header, rows, images in sections:
        lines += [f"## {title}", ""]
        if text:
            lines += [text, ""]
        if header:
            if rows:
                lines.append("| " + " | ".join(header) + " |")
                lines.append("|" + "---|" * len(header))
                lines += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |"
                          for row in rows]
            else:
                lines.append("(none)")
            lines.append("")
        lines += [f"![{title}]({image})" for image in images]
        if images:
            lines.append("")
    return "\n".join(lines)


def _html(s: Summary, sections: list[Section], folder: Path) -> str:
    e = html.escape
    parts = ["<!DOCTYPE html><html><head><meta charset='utf-8'>",
             f"<title>bt-eval report: {e(s.sweep)}</title><style>",
             "body{font-family:sans-serif;margin:2em;max-width:80em}"
             "table{border-collapse:collapse;margin:1em 0}"
             "td,th{border:1px solid #ccc;padding:3px 8px;text-align:left}"
             "th{background:#f0f0f0}img{max-width:100%}",
             "</style></head><body>", f"<h1>bt-eval report: {e(s.sweep)}</h1>",
             f"<p>{s.trials} trials.</p>"]
    for title, text, header, rows, images in sections:
        parts.append(f"<h2>{e(title)}</h2>")
        if text:
            parts.append(f"<p>{e(text)}</p>")
        if header and title == FAILURE_TITLE and rows:
            parts += _failures_html(s, header, rows)
        elif header:
            if rows:
                parts.append("<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in header)
                             + "</tr>")
                parts += ["<tr>" + "".join(f"<td>{e(c)}</td>" for c in row) + "</tr>"
                          for row in rows]
                parts.append("</table>")
            else:
                parts.append("<p>(none)</p>")
        parts += [f"<img src='{e(i)}' alt='{e(title)}'>" for i in images]
    parts += _trials_html(s, folder)
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def trial_anchor(trial: str) -> str:
    """The HTML id of a trial's row in the report's trial table."""
    return "trial-" + re.sub(r"[^A-Za-z0-9_.-]", "-", trial)


def _failures_html(s: Summary, header: list[str], rows: list[list[str]]) -> list[str]:
    """The failure table, each count linking to the list of the trials behind it."""
    e = html.escape
    count_col = header.index("count")
    parts = ["<table><tr>" + "".join(f"<th>{e(h)}</th>" for h in header) + "</tr>"]
    for i, row in enumerate(rows):
        cells = [f"<a href='#fail-{i}'>{e(c)}</a>" if j == count_col else e(c)
                 for j, c in enumerate(row)]
        parts.append("<tr>" + "".join(f"<td>{c}</td>" for c in cells) + "</tr>")
    parts.append("</table><ul class='behind'>")
    for i, failure in enumerate(s.failures):
        links = ", ".join(f"<a href='#{trial_anchor(t)}'>{e(t)}</a>" for t in failure.trials)
        parts.append(f"<li id='fail-{i}'>{e(failure.policy)} {e(failure.port_state)} "
                     f"{e(failure.path)}: {links}</li>")
    parts.append("</ul>")
    return parts


def _replay_cell(t: TrialRow, folder: Path) -> str:
    """A kept trial's replay: its snapshot (linked from the report folder `folder`) and
    the bt-view command; "—" when the sweep kept no run folder for it."""
    if t.replay is None:
        return "—"
    e = html.escape
    snapshot = Path(os.path.relpath(Path(t.replay) / "snapshot_final.svg", folder)).as_posix()
    return (f"<a class='replay' href='{e(quote(snapshot))}'>snapshot</a> "
            f"<code>bt-view {e(t.replay)}</code>")


def _trials_html(s: Summary, folder: Path) -> list[str]:
    """Every trial, one row each, that the failure counts link to, with its replay."""
    e = html.escape
    if not s.trial_rows:
        return []
    parts = ["<h2>Trials</h2>",
             "<p>Every trial of the sweep (tree/port/class/preset/seed), its outcome, whether "
             "the region was clear after it, and the leaf its failure is attributed to.</p>",
             "<table><tr><th>trial</th><th>policy</th><th>outcome</th><th>cleared</th>"
             "<th>failed leaf</th><th>reason</th><th>replay</th></tr>"]
    for t in s.trial_rows:
        cleared = "—" if t.cleared is None else ("yes" if t.cleared else "no")
        parts.append(f"<tr id='{trial_anchor(t.id)}'><td>{e(t.id)}</td><td>{e(t.policy)}</td>"
                     f"<td>{e(t.outcome)}</td><td>{cleared}</td>"
                     f"<td>{e(t.failed_path or '')}</td><td>{e(t.reason)}</td>"
                     f"<td>{_replay_cell(t, folder)}</td></tr>")
    parts.append("</table>")
    return parts
