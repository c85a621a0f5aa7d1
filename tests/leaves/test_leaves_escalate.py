"""EscalateToOperator and the operator interface (bt_cable/operator.py)."""

from __future__ import annotations

import threading

import pytest
from fake_cell import FakeCell, run_leaf

from bt_cable.leaf import Status
from bt_cable.leaves import EscalateToOperator
from bt_cable.operator import (
    ALL_DECISIONS,
    AutoOperator,
    Decision,
    OperatorAnswer,
    OperatorError,
    PendingDecision,
    ScriptedOperator,
)


def escalate(cell: FakeCell, operator: object = None, **params: object) -> EscalateToOperator:
    leaf = EscalateToOperator("Escalate", params)
    leaf.setup(robot=cell, operator=operator)
    return leaf


def test_without_an_operator_the_answer_is_abort(cell: FakeCell) -> None:
    leaf = escalate(cell)
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "operator auto chose abort"
    assert leaf.decision is Decision.ABORT


def test_continue_succeeds_and_retry_fails(cell: FakeCell) -> None:
    operator = ScriptedOperator(["continue", "retry"])
    leaf = escalate(cell, operator, question="Cable caught. Continue?")
    leaf.tick_once()
    assert leaf.status == Status.SUCCESS
    assert leaf.outcome.reason == "operator scripted chose continue"
    leaf.tick_once()
    assert leaf.status == Status.FAILURE
    assert leaf.outcome.reason == "operator scripted chose retry"
    assert operator.questions == ["Cable caught. Continue?"] * 2


def test_waits_without_blocking_until_the_answer(cell: FakeCell) -> None:
    leaf = escalate(cell, ScriptedOperator(["continue"], polls_before_answer=3))
    statuses = []
    for _ in range(5):
        leaf.tick_once()
        statuses.append(leaf.status)
        if leaf.status != Status.RUNNING:
            break
        cell.advance(0.5)
    assert statuses == [Status.RUNNING] * 3 + [Status.SUCCESS]
    assert leaf.outcome.evidence["waited"] == pytest.approx(1.5)


@pytest.mark.parametrize(("default", "status"), [("continue", Status.SUCCESS),
                                                 ("abort", Status.FAILURE)])
def test_timeout_on_the_backend_clock_takes_the_default(cell: FakeCell, default: str,
                                                        status: Status) -> None:
    leaf = escalate(cell, ScriptedOperator([None]), timeout="5 s", default=default)
    assert run_leaf(leaf, cell, dt=0.1) == status
    assert cell.clock.now() == pytest.approx(5.0, abs=0.11)
    assert leaf.outcome.reason == f"no operator answer within 5.0 s; default {default}"
    assert leaf.outcome.evidence["timed_out"] == 1.0


def test_interruption_withdraws_the_question(cell: FakeCell) -> None:
    leaf = escalate(cell, ScriptedOperator([None]))
    leaf.tick_once()
    pending = leaf._pending
    assert pending is not None
    leaf.stop(Status.INVALID)
    assert pending.cancelled


def test_operator_from_another_thread() -> None:
    pending = PendingDecision("q", ALL_DECISIONS)
    worker = threading.Thread(
        target=lambda: pending.resolve(OperatorAnswer(Decision.CONTINUE, "alice", "fixed")))
    worker.start()
    worker.join()
    answer = pending.poll()
    assert answer is not None and answer.operator == "alice" and answer.note == "fixed"


def test_note_is_part_of_the_reason(cell: FakeCell) -> None:
    class Alice(AutoOperator):
        def request(self, question, options, timeout):  # type: ignore[no-untyped-def]
            p = PendingDecision(question, options)
            p.resolve(OperatorAnswer(Decision.ABORT, "alice", "connector damaged"))
            return p

    leaf = escalate(cell, Alice())
    leaf.tick_once()
    assert leaf.outcome.reason == "operator alice chose abort (connector damaged)"


def test_operator_errors_are_clear() -> None:
    with pytest.raises(OperatorError, match="expected one of abort, retry, continue"):
        AutoOperator("maybe")
    scripted = ScriptedOperator(["abort"])
    scripted.request("q1", ALL_DECISIONS, 1.0)
    with pytest.raises(OperatorError, match="no answer left for 'q2'"):
        scripted.request("q2", ALL_DECISIONS, 1.0)
    with pytest.raises(OperatorError, match="not an option"):
        ScriptedOperator(["retry"]).request("q", (Decision.ABORT,), 1.0)
    pending = PendingDecision("q", (Decision.ABORT,))
    with pytest.raises(OperatorError, match="not an option"):
        pending.resolve(OperatorAnswer(Decision.CONTINUE, "x"))


def test_cancelled_question_ignores_late_answers() -> None:
    pending = PendingDecision("q", ALL_DECISIONS)
    pending.cancel()
    pending.resolve(OperatorAnswer(Decision.CONTINUE, "late"))
    assert pending.poll() is None
