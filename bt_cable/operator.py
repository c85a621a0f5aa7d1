"""Asking a human operator for a decision without blocking the tree."""

from __future__ import annotations

import abc
import threading
from collections.abc import Sequence
from dataclasses import dataclass
from enum import Enum

from bt_cable.errors import BtCableError


class OperatorError(BtCableError):
    """An operator was asked something it cannot answer, or answered out of its options."""


class Decision(Enum):
    """What an operator can decide when the tree escalates."""

    ABORT = "abort"  # give up: the escalating node fails
    RETRY = "retry"  # try again: the escalating node fails so an enclosing retry repeats
    CONTINUE = "continue"  # carry on (e.g. the operator fixed it): the node succeeds

    @staticmethod
    def parse(value: str | Decision) -> Decision:
        """A Decision from its name; raises OperatorError naming the valid choices."""
        if isinstance(value, Decision):
            return value
        try:
            return Decision(value)
        except ValueError:
            choices = ", ".join(d.value for d in Decision)
            raise OperatorError(f"unknown decision {value!r}; expected one of {choices}") from None


#: Every decision, in the order shown to an operator.
ALL_DECISIONS: tuple[Decision, ...] = (Decision.ABORT, Decision.RETRY, Decision.CONTINUE)


@dataclass(frozen=True)
class OperatorAnswer:
    """An operator's answer.

    Attributes:
        decision: What was decided.
        operator: Who answered ("scripted", "auto", a user name).
        note: Free text from the operator.
        timed_out: True when the channel took a default because nobody answered in time.
    """

    decision: Decision
    operator: str
    note: str = ""
    timed_out: bool = False


class PendingDecision:
    """A question put to an operator; polled by the asking leaf, resolved by the operator.

    Thread-safe: a terminal or network operator may resolve it from another thread.
    """

    def __init__(self, question: str, options: Sequence[Decision]) -> None:
        self.question = question
        self.options: tuple[Decision, ...] = tuple(options)
        self._lock = threading.Lock()
        self._answer: OperatorAnswer | None = None
        self._cancelled = False

    def resolve(self, answer: OperatorAnswer) -> None:
        """Give the answer (ignored once cancelled); raises OperatorError if not an option."""
        if answer.decision not in self.options:
            choices = ", ".join(d.value for d in self.options)
            raise OperatorError(
                f"answer {answer.decision.value!r} is not an option for {self.question!r}; "
                f"expected one of {choices}"
            )
        with self._lock:
            if not self._cancelled and self._answer is None:
                self._answer = answer

    def poll(self) -> OperatorAnswer | None:
        """The answer if given, else None (never blocks)."""
        with self._lock:
            return self._answer

    def cancel(self) -> None:
        """Withdraw the question (timed out or the leaf was interrupted)."""
        with self._lock:
            self._cancelled = True

    @property
    def cancelled(self) -> bool:
        with self._lock:
            return self._cancelled


class Operator(abc.ABC):
    """Someone (or something) that answers escalations.

    Attributes:
        channel: Which kind of channel this is ("auto-abort", "script", "terminal"),
            written to the audit log.
    """

    channel: str = "operator"

    def ask(self, question: str, options: Sequence[Decision], timeout: float, *,
            node: str = "") -> PendingDecision:
        """`request`, telling channels that care (the audit log) which node asks.

        Args:
            question: What to ask, one line.
            options: The decisions the operator may choose from.
            timeout: How long the leaf will wait [s, backend clock].
            node: Tree path of the asking node, "" if unknown.
        """
        return self.request(question, options, timeout)

    @abc.abstractmethod
    def request(self, question: str, options: Sequence[Decision],
                timeout: float) -> PendingDecision:
        """Ask `question`; return at once with a PendingDecision to poll.

        Args:
            question: What to ask, one line.
            options: The decisions the operator may choose from.
            timeout: How long the leaf will wait [s, backend clock]; informative.
        """


class AutoOperator(Operator):
    """Answers every question at once with the same decision (unattended runs, tests).

    When that decision is not among a question's options, it answers abort (or the
    first option if abort is not one either).
    """

    def __init__(self, decision: str | Decision = Decision.ABORT) -> None:
        self.decision = Decision.parse(decision)
        self.channel = f"auto-{self.decision.value}"

    def request(self, question: str, options: Sequence[Decision],
                timeout: float) -> PendingDecision:
        pending = PendingDecision(question, options)
        decision = self.decision
        if decision not in pending.options:  # e.g. auto-retry asked to confirm a motion
            decision = Decision.ABORT if Decision.ABORT in pending.options else pending.options[0]
        pending.resolve(OperatorAnswer(decision, operator="auto"))
        return pending


class ScriptedOperator(Operator):
    """Answers questions from a script, one entry per request, in order.

    Args:
        answers: One entry per expected request: a decision (name or Decision), or
            None for a request that is never answered (to exercise timeouts).
        polls_before_answer: How many polls return None before the answer appears.

    Attributes:
        questions: Every question asked so far, in order.
    """

    def __init__(self, answers: Sequence[str | Decision | None],
                 polls_before_answer: int = 0) -> None:
        if polls_before_answer < 0:
            raise OperatorError(f"polls_before_answer must be >= 0, got {polls_before_answer}")
        self._answers = [None if a is None else Decision.parse(a) for a in answers]
        self._polls_before_answer = polls_before_answer
        self.questions: list[str] = []
        self.channel = "script"

    @property
    def remaining(self) -> int:
        """Answers not yet used."""
        return len(self._answers)

    def request(self, question: str, options: Sequence[Decision],
                timeout: float) -> PendingDecision:
        if not self._answers:
            raise OperatorError(
                f"ScriptedOperator has no answer left for {question!r} "
                f"({len(self.questions)} question(s) already answered)"
            )
        self.questions.append(question)
        decision = self._answers.pop(0)
        if decision is not None and decision not in options:
            choices = ", ".join(d.value for d in options)
            raise OperatorError(
                f"scripted answer {decision.value!r} is not an option for {question!r}; "
                f"expected one of {choices}"
            )
        return _ScriptedPending(question, options, decision, self._polls_before_answer)


class _ScriptedPending(PendingDecision):
    """A PendingDecision that resolves itself after a number of polls."""

    def __init__(self, question: str, options: Sequence[Decision],
                 decision: Decision | None, polls: int) -> None:
        super().__init__(question, options)
        self._decision = decision
        self._polls_left = polls

    def poll(self) -> OperatorAnswer | None:
        if self._decision is not None and not self.cancelled and super().poll() is None:
            if self._polls_left <= 0:
                self.resolve(OperatorAnswer(self._decision, operator="scripted"))
            else:
                self._polls_left -= 1
        return super().poll()
