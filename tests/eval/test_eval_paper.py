"""Our Table II beside the paper's, from a report JSON (bt_cable/eval/paper.py)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from bt_cable.eval.paper import main, occlusion_markdown, rate_at, table2_markdown


def rate(policy: str, port: str, cleared: int, measured: int, low: float, high: float,
         before: float, after: float) -> dict[str, object]:
    return {"policy": policy, "tree": f"{policy}_{port}", "port_state": port,
            "env_class": "semi-chaotic", "preset": "default", "trials": measured,
            "measured": measured, "cleared": cleared, "rate": cleared / measured,
            "low": low, "high": high, "mean_before": before, "mean_after": after}


REPORT = {
    "rates": [rate("p2", "empty", 3, 4, 0.3, 0.95, 0.6, 0.1),
              rate("p1", "occupied", 0, 4, 0.0, 0.49, 0.5, 0.45),
              {**rate("p9", "empty", 1, 1, 0.0, 1.0, 0.1, 0.0), "policy": "mine"}],
    "thresholds": [0.0, 0.01, 0.05, 0.1],
    "curves": {"default/semi-chaotic/empty/p2": [0.0, 0.75, 0.75, 1.0],
               "default/semi-chaotic/occupied/p1": [0.0, 0.0, 0.25, 0.5]},
}


def test_rates_sit_beside_the_papers_and_missing_cells_say_so() -> None:
    text = table2_markdown(REPORT)
    assert "| P2 | 75.0 [30.0, 95.0] (3/4) | 90.6 | — | 87.4 |" in text
    assert "| P1 | — | 93.8 | 0.0 [0.0, 49.0] (0/4) | 76.8 |" in text
    assert "mine" not in text  # not one of the paper's policies


def test_looser_thresholds_are_read_off_the_stored_curves() -> None:
    text = occlusion_markdown(REPORT)
    lines = text.splitlines()
    assert lines[2] == "| P2 | empty | 60.0 % | 10.0 % | 75 % (3/4) | 100 % (4/4) |"
    assert lines[3] == "| P1 | occupied | 50.0 % | 45.0 % | 25 % (1/4) | 50 % (2/4) |"
    with pytest.raises(KeyError, match=r"threshold 0\.2 is not on the stored curves"):
        rate_at(REPORT, "default/semi-chaotic/empty/p2", 0.2)


def test_command_line_prints_both_tables_and_reports_a_bad_file(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "report.json"
    path.write_text(json.dumps(REPORT))
    assert main([str(path)]) == 0
    out = capsys.readouterr().out
    assert out.count("| policy |") == 2
    assert main([str(tmp_path / "missing.json")]) == 2
    err = capsys.readouterr().err
    assert "missing.json: FileNotFoundError" in err and "Traceback" not in err
