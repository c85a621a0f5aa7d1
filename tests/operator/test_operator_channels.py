"""make_operator, script files, AutoOperator fallback and the audit log."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from fake_cell import FakeCell, FakeClock, run_leaf

from bt_cable.errors import ConfigurationError
from bt_cable.leaf import Status
from bt_cable.leaves import EscalateToOperator
from bt_cable.operator import ALL_DECISIONS, AutoOperator, Decision, OperatorError, ScriptedOperator
from bt_cable.operator_channels import (
    AuditedOperator,
    TerminalOperator,
    default_operator_spec,
    make_operator,
)


@pytest.mark.parametrize("decision", ["abort", "retry", "continue"])
def test_auto_channels(decision: str) -> None:
    operator = make_operator(f"auto-{decision}")
    assert isinstance(operator, AutoOperator) and operator.channel == f"auto-{decision}"
    answer = operator.request("?", ALL_DECISIONS, 1.0).poll()
    assert answer is not None and answer.decision is Decision(decision)


def test_auto_retry_declines_a_yes_no_question() -> None:
    answer = AutoOperator("retry").request("?", (Decision.CONTINUE, Decision.ABORT), 1.0).poll()
    assert answer is not None and answer.decision is Decision.ABORT


def test_terminal_channel() -> None:
    assert isinstance(make_operator("terminal", clock=FakeClock()), TerminalOperator)


@pytest.mark.parametrize("text", ["- continue\n- none\n- abort\n",
                                  "# answers\ncontinue\nnone\nabort\n"])
def test_script_channel_yaml_list_or_words(tmp_path: Path, text: str) -> None:
    script = tmp_path / "answers.txt"
    script.write_text(text)
    operator = make_operator(f"script:{script}")
    assert isinstance(operator, ScriptedOperator) and operator.remaining == 3
    assert operator.request("1", ALL_DECISIONS, 1.0).poll().decision is Decision.CONTINUE
    assert operator.request("2", ALL_DECISIONS, 1.0).poll() is None
    assert operator.request("3", ALL_DECISIONS, 1.0).poll().decision is Decision.ABORT
    with pytest.raises(OperatorError, match="no answer left"):
        operator.request("4", ALL_DECISIONS, 1.0)


@pytest.mark.parametrize(("spec", "message"), [
    ("bogus", "unknown operator 'bogus'; expected one of terminal, auto-abort, auto-retry, "
              "auto-continue, script:FILE"),
    ("auto-maybe", "unknown operator 'auto-maybe'"),
    ("script:", "needs a file"),
    ("script:/no/such/file.yaml", "cannot read the operator script"),
])
def test_make_operator_errors_name_the_choices(spec: str, message: str) -> None:
    with pytest.raises(ConfigurationError, match=message.replace("(", r"\(")):
        make_operator(spec)


def test_script_with_a_bad_entry_names_it(tmp_path: Path) -> None:
    script = tmp_path / "answers.yaml"
    script.write_text("[continue, maybe]\n")
    with pytest.raises(ConfigurationError, match=r"answer 2: 'maybe' is not one of abort"):
        make_operator(f"script:{script}")
    script.write_text("{a: 1}\n")
    with pytest.raises(ConfigurationError, match="expected a list of answers"):
        make_operator(f"script:{script}")


def test_default_spec_is_auto_abort_without_a_tty(tmp_path: Path) -> None:
    with open(tmp_path / "in.txt", "w+") as not_a_tty:
        spec, note = default_operator_spec(not_a_tty)
    assert spec == "auto-abort" and "not a terminal" in note


def read_audit(path: Path) -> list[dict[str, object]]:
    return [json.loads(line) for line in path.read_text().splitlines()]


def test_audit_logs_one_request_and_one_decision_each(tmp_path: Path) -> None:
    cell = FakeCell()
    path = tmp_path / "run" / "operator_audit.jsonl"
    operator = AuditedOperator(ScriptedOperator(["retry", None], polls_before_answer=2), path,
                               clock=cell.clock)
    answered = EscalateToOperator("Escalate", {"question": "Stuck?"})
    answered.setup(robot=cell, operator=operator)
    assert run_leaf(answered, cell, dt=0.5) == Status.FAILURE
    lines = read_audit(path)  # flushed per line: readable while the file is open
    assert [line["event"] for line in lines] == ["request", "decision"]
    request, decision = lines
    assert request["question"] == "Stuck?" and request["options"] == ["abort", "retry",
                                                                      "continue"]
    assert request["channel"] == "script" and request["timeout"] == 120.0
    assert request["time"] == 0.0 and isinstance(request["wall_time"], str)
    assert decision["id"] == request["id"] == 1
    assert decision["answer"] == "retry" and decision["operator"] == "scripted"
    assert decision["timed_out"] is False and decision["waited"] == pytest.approx(1.0)

    unanswered = EscalateToOperator("Escalate", {"question": "Still?", "timeout": "2 s"})
    unanswered.setup(robot=cell, operator=operator)
    assert run_leaf(unanswered, cell, dt=0.5) == Status.FAILURE
    lines = read_audit(path)
    assert len(lines) == 4
    timed_out = lines[3]
    assert timed_out["id"] == 2 and timed_out["answer"] is None
    assert timed_out["timed_out"] is True and timed_out["waited"] == pytest.approx(2.0)
    operator.close()
    assert len(read_audit(path)) == 4  # nothing was left open


def test_audit_close_logs_open_questions_and_channel_errors(tmp_path: Path) -> None:
    path = tmp_path / "audit.jsonl"
    operator = AuditedOperator(ScriptedOperator([None]), path)
    operator.ask("Open?", ALL_DECISIONS, 10.0, node="/Tree/Escalate")
    with pytest.raises(OperatorError):
        operator.ask("One too many?", ALL_DECISIONS, 10.0)
    operator.close()
    lines = read_audit(path)
    assert [(line["event"], line["id"]) for line in lines] == [
        ("request", 1), ("request", 2), ("decision", 2), ("decision", 1)]
    assert "no answer left" in str(lines[2]["error"])
    assert lines[0]["node"] == "/Tree/Escalate" and lines[0]["time"] is None
    assert lines[3]["note"] == "run ended before a decision" and lines[3]["answer"] is None
