"""TerminalOperator: answers read on a thread, re-prompts, timeouts on the backend clock."""

from __future__ import annotations

import io
import time
from typing import TextIO

from fake_cell import FakeClock

from bt_cable.operator import ALL_DECISIONS, Decision, OperatorAnswer, PendingDecision
from bt_cable.operator_channels import TerminalOperator, parse_answer


def wait_for(pending: PendingDecision, limit: float = 2.0) -> OperatorAnswer | None:
    """Poll like a ticking leaf (never blocking) until answered or `limit` [s wall] passes."""
    deadline = time.monotonic() + limit
    while time.monotonic() < deadline:
        answer = pending.poll()
        if answer is not None:
            return answer
        time.sleep(0.005)
    return None


def test_answer_typed_on_stdin_resolves_without_blocking(
        stdin_pipe: tuple[TextIO, TextIO], stdout: io.StringIO) -> None:
    reader, writer = stdin_pipe
    operator = TerminalOperator(reader, stdout, FakeClock())
    pending = operator.request("Port blocked. Continue?", ALL_DECISIONS, 30.0)
    assert pending.poll() is None  # nothing typed yet: returns at once
    assert "[operator] Port blocked. Continue?" in stdout.getvalue()
    assert "continue (c)" in stdout.getvalue() and "within 30 s" in stdout.getvalue()
    writer.write("c\n")
    answer = wait_for(pending)
    assert answer == OperatorAnswer(Decision.CONTINUE, operator="terminal")
    assert "-> continue" in stdout.getvalue()


def test_bad_answer_reprompts_then_accepts_full_name(
        stdin_pipe: tuple[TextIO, TextIO], stdout: io.StringIO) -> None:
    reader, writer = stdin_pipe
    operator = TerminalOperator(reader, stdout, FakeClock())
    pending = operator.request("Proceed?", (Decision.CONTINUE, Decision.ABORT), 30.0)
    writer.write("retry\n")  # not an option here
    writer.write("ABORT\n")
    answer = wait_for(pending)
    assert answer is not None and answer.decision is Decision.ABORT
    out = stdout.getvalue()
    assert "not an answer: 'retry'" in out
    assert out.count("[operator] Proceed?") == 2  # asked again after the bad answer


def test_timeout_on_the_backend_clock_takes_the_default(
        stdin_pipe: tuple[TextIO, TextIO], stdout: io.StringIO) -> None:
    reader, _ = stdin_pipe
    clock = FakeClock()
    operator = TerminalOperator(reader, stdout, clock, default="abort")
    pending = operator.request("Continue?", ALL_DECISIONS, 5.0)
    clock.time = 4.9
    assert pending.poll() is None
    clock.time = 5.0
    answer = pending.poll()
    assert answer is not None
    assert answer.decision is Decision.ABORT and answer.timed_out
    assert "no answer within 5 s; default abort" in stdout.getvalue()


def test_timeout_without_default_withdraws_and_ignores_late_answers(
        stdin_pipe: tuple[TextIO, TextIO], stdout: io.StringIO) -> None:
    reader, writer = stdin_pipe
    clock = FakeClock()
    operator = TerminalOperator(reader, stdout, clock)
    first = operator.request("First?", ALL_DECISIONS, 1.0)
    clock.time = 1.0
    assert first.poll() is None
    assert "question withdrawn" in stdout.getvalue()
    second = operator.request("Second?", ALL_DECISIONS, 10.0)
    writer.write("r\n")
    answer = wait_for(second)
    assert answer is not None and answer.decision is Decision.RETRY
    assert first.poll() is None  # the late answer went to the open question


def test_questions_are_answered_oldest_first_and_cancel_moves_on(
        stdin_pipe: tuple[TextIO, TextIO], stdout: io.StringIO) -> None:
    reader, writer = stdin_pipe
    operator = TerminalOperator(reader, stdout, FakeClock())
    first = operator.request("First?", ALL_DECISIONS, 30.0)
    second = operator.request("Second?", ALL_DECISIONS, 30.0)
    assert "Second?" not in stdout.getvalue()  # one question at a time
    first.cancel()
    assert "[operator] Second?" in stdout.getvalue()
    writer.write("a\n")
    answer = wait_for(second)
    assert answer is not None and answer.decision is Decision.ABORT
    assert first.poll() is None


def test_parse_answer() -> None:
    options = (Decision.CONTINUE, Decision.ABORT)
    assert parse_answer(" C \n", options) is Decision.CONTINUE
    assert parse_answer("abort", options) is Decision.ABORT
    assert parse_answer("r", options) is None
    assert parse_answer("", options) is None
