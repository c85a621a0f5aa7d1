"""The report's numbers, recomputed from a hand-built store, and the files it writes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bt_cable.cli.bt_eval import main
from bt_cable.eval.record import TrialKey, TrialRecord
from bt_cable.eval.store import ResultStore

A_CLEARED = set(range(8))   # policy a clears seeds 0-7 of 10
B_CLEARED = {0, 1, 8}       # policy b clears 0, 1 and 8


def _record(tree: str, seed: int, cleared: bool | None, **kw: object) -> TrialRecord:
    after = None if cleared is None else (0.0 if cleared else 0.05)
    return TrialRecord(
        key=TrialKey("hand", tree, "empty", "semi-chaotic", "small", seed),
        policy=tree.removesuffix("_empty"), outcome=str(kw.pop("outcome", "success")),
        cleared=cleared, cleared_before=False if cleared is not None else None,
        occlusion_before=0.4 if cleared is not None else None, occlusion_after=after,
        threshold=0.01, density_before=[[1.0, 0.0]],
        density_after=None if after is None else [[after, 0.0]], **kw)  # type: ignore[arg-type]


@pytest.fixture()
def run(tmp_path: Path) -> Path:
    with ResultStore(tmp_path / "eval.sqlite") as store:
        store.register_sweep("hand", {"settings": {}, "trees": {}}, {"seeds": list(range(11))})
        for seed in range(10):
            store.add(_record("a_empty", seed, seed in A_CLEARED))
            b_ok = seed in B_CLEARED
            store.add(_record("b_empty", seed, b_ok, outcome="success" if b_ok else "failure",
                              failed_path=None if b_ok else "/B/Comb",
                              failed_type=None if b_ok else "Comb",
                              failed_reason=None if b_ok else "comb stalled"))
        store.add(_record("a_empty", 10, None, outcome="error", reason="RuntimeError: boom"))
    return tmp_path


def test_report_numbers_match_hand_computation(run: Path, capsys: pytest.CaptureFixture[str]
                                               ) -> None:
    assert main(["report", str(run), "--max-threshold", "0.1"]) == 0
    data = json.loads((run / "report" / "report.json").read_text())
    rates = {r["policy"]: r for r in data["rates"]}
    a, b = rates["a"], rates["b"]
    assert (a["trials"], a["measured"], a["cleared"], a["unmeasured"]) == (11, 10, 8, 1)
    assert (a["low"], a["high"]) == (pytest.approx(0.4902, abs=2e-4),
                                     pytest.approx(0.9433, abs=2e-4))
    assert (b["cleared"], b["rate"]) == (3, 0.3)
    assert a["mean_after"] == pytest.approx(0.01)  # 2 of 10 at 0.05
    [pair] = data["pairs"]
    assert (pair["both"], pair["first_only"], pair["second_only"], pair["neither"]) == \
        (2, 6, 1, 1)
    assert pair["p_value"] == pytest.approx(0.125)  # 2 * (1 + 7) / 2**7
    thresholds = data["thresholds"]
    curve = data["curves"]["small/semi-chaotic/empty/a"]
    assert curve[thresholds.index(0.0)] == 0.0
    assert curve[thresholds.index(0.01)] == 0.8
    assert curve[thresholds.index(0.0525)] == 1.0
    assert data["heatmaps"]["small/semi-chaotic/empty/before"] == [[1.0, 0.0]]
    assert data["heatmaps"]["small/semi-chaotic/empty/a"][0][0] == pytest.approx(0.01)
    failures = {(f["policy"], f["path"]): f for f in data["failures"]}
    assert failures[("b", "/B/Comb")]["count"] == 7
    assert failures[("b", "/B/Comb")]["reasons"] == [["comb stalled", 7]]
    assert failures[("a", "(error)")]["reasons"] == [["RuntimeError: boom", 1]]
    md = (run / "report" / "report.md").read_text()
    assert "| a | 80.0 [49.0, 94.3] (8/10) |" in md
    assert "| small | semi-chaotic | empty | a | b | 10 | 2 | 6 | 1 | 1 | 0.125 |" in md
    page = (run / "report" / "report.html").read_text()
    assert "<td>80.0 [49.0, 94.3] (8/10)</td>" in page
    for name in ("rates_small_semichaotic.png", "threshold_small_semichaotic.png",
                 "heatmaps_small_semichaotic.png"):
        png = run / "report" / name
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert f"({name})" in md and f"src='{name}'" in page
    assert "report of 21 trials" in capsys.readouterr().out


def test_report_and_status_errors(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["report", str(tmp_path)]) == 2
    assert "no result store" in capsys.readouterr().err
    assert main(["run", "--out", str(tmp_path)]) == 2
    assert "no trees" in capsys.readouterr().err
    assert main(["run", "--trees", "p1_empty", "--seeds", "x", "--out", str(tmp_path)]) == 2
    assert "seeds: expected START:STOP" in capsys.readouterr().err


def test_status_lists_sweeps(run: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["status", str(run)]) == 0
    assert ("hand: 21 trials recorded (error 1, failure 7, success 13); 2 trees, 11 seeds of 11"
            in capsys.readouterr().out)
