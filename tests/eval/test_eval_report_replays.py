"""Kept trial runs (bt-eval run --keep-runs): the report links each trial to its replay."""

from __future__ import annotations

import re
from html.parser import HTMLParser
from pathlib import Path

import pytest
from test_eval_report import _record

from bt_cable.cli.bt_eval import main
from bt_cable.eval.record import TrialKey
from bt_cable.eval.store import ResultStore
from bt_cable.eval.sweep import RUNS_DIR, trial_run_folder
from bt_cable.view.run_data import load_run


class _Rows(HTMLParser):
    """The trial table: row id -> (hrefs of replay links, text of the row)."""

    def __init__(self) -> None:
        super().__init__()
        self.rows: dict[str, tuple[list[str], str]] = {}
        self._row: str | None = None

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        a = dict(attrs)
        if tag == "tr" and str(a.get("id", "")).startswith("trial-"):
            self._row = str(a["id"])
            self.rows[self._row] = ([], "")
        if tag == "a" and self._row is not None and a.get("class") == "replay":
            self.rows[self._row][0].append(str(a["href"]))

    def handle_endtag(self, tag: str) -> None:
        if tag == "tr":
            self._row = None

    def handle_data(self, data: str) -> None:
        if self._row is not None:
            links, text = self.rows[self._row]
            self.rows[self._row] = (links, text + data)


def test_kept_trials_link_to_their_replay(tmp_path: Path) -> None:
    with ResultStore(tmp_path / "eval.sqlite") as store:
        store.register_sweep("hand", {"settings": {}, "trees": {}}, {"seeds": [0, 1]})
        for seed in (0, 1):
            store.add(_record("a_empty", seed, True))
    kept = trial_run_folder(tmp_path / RUNS_DIR, TrialKey("hand", "a_empty", "empty",
                                                          "semi-chaotic", "small", 1))
    kept.mkdir(parents=True)
    (kept / "record.json").write_text("{}")
    (kept / "snapshot_final.svg").write_text("<svg/>")
    assert main(["report", str(tmp_path)]) == 0
    report = tmp_path / "report"
    page = _Rows()
    page.feed((report / "report.html").read_text())
    with_replay = {row: v for row, v in page.rows.items() if v[0]}
    assert list(with_replay) == ["trial-a_empty-empty-semi-chaotic-small-1"]
    [(links, text)] = with_replay.values()
    assert (report / links[0]).resolve() == (kept / "snapshot_final.svg").resolve()
    assert f"bt-view {kept}" in text
    assert "bt-view" not in page.rows["trial-a_empty-empty-semi-chaotic-small-0"][1]


@pytest.mark.sim
def test_a_kept_sweep_trial_replays_in_bt_view(tmp_path: Path) -> None:
    out = tmp_path / "sweep"
    assert main(["run", "--trees", "p4_empty", "--port-states", "empty", "--seeds", "7",
                 "--executor", "serial", "--keep-runs", "--out", str(out)]) == 0
    [folder] = [p for p in (out / RUNS_DIR).glob("*/*") if p.is_dir()]
    model = load_run(folder)  # what bt-view serves
    assert model and (folder / "ticks.jsonl").stat().st_size > 0
    assert main(["report", str(out), "--no-figures"]) == 0
    html = (out / "report" / "report.html").read_text()
    assert re.search(rf"<code>bt-view {re.escape(str(folder))}</code>", html)
