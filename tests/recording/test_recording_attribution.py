"""Attribution names the failing leaf, its reason, evidence and chain, and recovered failures."""

from __future__ import annotations

import py_trees
from run_doubles import NoopCell, Scripted, fallback, seq

from bt_cable.nodes.decorators import Invert, Retry, Timeout
from bt_cable.recording.attribution import format_attribution
from bt_cable.runner import Runner


def _run(root: py_trees.behaviour.Behaviour, **kwargs: float):
    return Runner(root, NoopCell(), **kwargs).run()


def test_failing_leaf_reason_evidence_and_chain() -> None:
    comb = Scripted("Comb", "RF", reason="prongs stuck", evidence={"fz": -16.5},
                    params={"depth": "4 cm", "direction": "right"})
    record = _run(seq("Task", Scripted("Insert", "S"), seq("Declutter", comb)))
    trace = record.attribution.failure
    assert trace is not None
    assert (trace.path, trace.node_type, trace.tick) == ("/Task/Declutter/Comb", "Scripted", 1)
    assert trace.time == 0.02
    assert trace.evidence == {"step": 2.0, "fz": -16.5}
    assert trace.params == {"depth": 0.04, "direction": "right"}
    assert [s.action for s in trace.chain] == ["failed", "failed"]
    assert trace.chain_text() == (
        "Scripted 'Comb' failed (prongs stuck (attempt 1)) -> sequence 'Declutter' failed "
        "-> sequence 'Task' failed")
    text = format_attribution(record.attribution)
    assert "failed: Scripted /Task/Declutter/Comb at 0.02 s (tick 1)" in text
    assert "depth=4 cm" in text and "fz=-16.5" in text


def test_retry_then_fallback_chain_and_recovered() -> None:
    comb = Scripted("Comb", "F", "RF", reason="prongs stuck")
    rotate = Scripted("Rotate", "RS")
    root = seq("Task", fallback("Declutter", Retry("RetryComb", comb, attempts=2), rotate))
    record = _run(root)
    assert record.outcome == "success"
    att = record.attribution
    assert att.failure is None
    # Attempt 1: retried, but the retry gave up later -> contributing, not recovered.
    assert [t.chain_text() for t in att.contributing] == [
        "Scripted 'Comb' failed (prongs stuck (attempt 1)) -> retry 'RetryComb' attempt 1/2 "
        "failed; retrying"]
    # Attempt 2: the retry gave up, the fallback moved on and Rotate succeeded -> recovered.
    assert len(att.recovered) == 1
    rec = att.recovered[0]
    assert rec.recovered and rec.handled_by == "/Task/Declutter"
    assert rec.chain_text() == (
        "Scripted 'Comb' failed (prongs stuck (attempt 2)) -> retry 'RetryComb' gave up after "
        "2/2 attempts -> fallback 'Declutter' tried next child 'Rotate'")
    assert "recovered:" in format_attribution(att)


def test_final_failure_after_fallback_lists_earlier_failure() -> None:
    root = fallback("Declutter", Scripted("Comb", "F", reason="no gap"),
                    Scripted("Escalate", "F", reason="operator aborted"))
    att = _run(root).attribution
    assert att.failure is not None and att.failure.path == "/Declutter/Escalate"
    assert att.failure.chain_text().endswith("fallback 'Declutter' failed: every child failed")
    assert [t.path for t in att.contributing] == ["/Declutter/Comb"]
    assert att.recovered == []


def test_timeout_is_the_origin_and_names_the_interrupted_leaf() -> None:
    root = seq("Task", Timeout("Limit", Scripted("Comb", "R"), duration=0.1))
    att = _run(root).attribution
    trace = att.failure
    assert trace is not None
    assert trace.path == "/Task/Limit" and trace.node_type == "timeout"
    assert trace.interrupted == ["/Task/Limit/Comb"]
    assert trace.reason == "timed out after 0.1 s"
    assert "stopped:  /Task/Limit/Comb" in format_attribution(att)


def test_invert_absorbs_failure() -> None:
    att = _run(seq("Task", Invert("Not", Scripted("Check", "F", reason="blocked")))).attribution
    assert att.outcome == "success"
    assert [t.chain[-1].action for t in att.recovered] == ["absorbed"]


def test_budget_attribution_lists_running_leaf() -> None:
    att = _run(seq("Task", Scripted("Comb", "R")), budget_s=0.1).attribution
    assert att.outcome == "budget" and att.failure is None
    text = format_attribution(att)
    assert "running at the end: /Task/Comb" in text
    assert "budget of 0.1 s spent" in text
