"""Progress lines: one per N trials when not a terminal, ETA, running rates per policy."""

from __future__ import annotations

import io

from bt_cable.eval.progress import Progress, format_duration
from bt_cable.eval.record import TrialKey, TrialRecord


def _rec(policy: str, cleared: bool | None, outcome: str = "success") -> TrialRecord:
    return TrialRecord(key=TrialKey("s", policy, "empty", "semi-chaotic", "small", 0),
                       policy=policy, outcome=outcome, cleared=cleared)


def test_plain_lines_every_n_trials_with_eta_and_rates() -> None:
    now = [0.0]
    stream = io.StringIO()
    progress = Progress(6, stream, previous=[_rec("p1", True)], every=2, tty=False,
                        clock=lambda: now[0])
    for i, record in enumerate([_rec("p1", False), _rec("p4", True), _rec("p4", None, "error"),
                                _rec("p4", True), _rec("p1", True)]):
        now[0] = 10.0 * (i + 1)
        progress.update(record)
    lines = stream.getvalue().splitlines()
    assert len(lines) == 3  # after new trials 2 and 4, and at the end
    assert lines[0].startswith("bt-eval: 3/6 (50%)  elapsed 0:20  ETA 0:30")
    assert "cleared: p1 1/2 50%, p4 1/1 100%" in lines[0]
    assert "1 error" in lines[1]
    assert lines[2].startswith("bt-eval: 6/6 (100%)") and "ETA 0:00" in lines[2]
    assert "p1 2/3 67%, p4 2/2 100%" in lines[2]


def test_terminal_mode_redraws_one_line() -> None:
    stream = io.StringIO()
    progress = Progress(2, stream, tty=True)
    progress.update(_rec("p1", True))
    progress.update(_rec("p1", False))
    progress.close()
    text = stream.getvalue()
    assert text.count("\r\x1b[K") == 2 and text.endswith("\n") and "[" + "#" * 24 + "]" in text


def test_format_duration() -> None:
    assert format_duration(59.6) == "1:00"
    assert format_duration(3725) == "1:02:05"
