"""EscalateToOperator: ask a human what to do, without blocking the tree."""

from __future__ import annotations

from typing import Any

from bt_cable.leaf import Leaf, Status
from bt_cable.leaves.common import seconds
from bt_cable.operator import (
    ALL_DECISIONS,
    AutoOperator,
    Decision,
    Operator,
    OperatorAnswer,
    PendingDecision,
)
from bt_cable.params import TIME, Kind, Param
from bt_cable.registry import register_node


@register_node("EscalateToOperator")
class EscalateToOperator(Leaf):
    """Ask the operator to abort, retry or continue; succeed only on continue.

    The operator comes from `setup(robot=..., operator=...)` (default: an AutoOperator
    that answers `abort`). The question is polled once per tick; after `timeout` on
    the backend clock the `default` decision is taken. `retry` and `abort` fail with
    the decision as the reason, so an enclosing retry or fallback decides what follows.
    """

    PARAMS = (
        Param("question", kind=Kind.STRING,
              default="The port is not clear. Clear it by hand and continue, retry, or abort?",
              doc="what to ask, one line"),
        Param("timeout", unit=TIME, default=120.0, min=1.0, max=3600.0,
              doc="how long to wait for an answer [s]"),
        Param("default", choices=tuple(d.value for d in ALL_DECISIONS), default="abort",
              doc="decision taken when nobody answers in time"),
    )

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name, params)
        self._operator: Operator | None = None
        self._pending: PendingDecision | None = None
        self.answer: OperatorAnswer | None = None
        self.decision: Decision | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        operator = kwargs.get("operator")
        self._operator = operator if operator is not None else AutoOperator(Decision.ABORT)

    @property
    def operator(self) -> Operator:
        if self._operator is None:
            self._operator = AutoOperator(Decision.ABORT)
        return self._operator

    def start(self) -> Status:
        self.answer = None
        self.decision = None
        self._pending = self.operator.ask(self.params["question"], ALL_DECISIONS,
                                          self.params["timeout"], node=self.node_path)
        return Status.RUNNING

    def step(self) -> Status:
        assert self._pending is not None  # set by start()
        answer = self._pending.poll()
        if answer is not None:
            self._pending = None
            return self._finish(answer.decision, f"operator {answer.operator} chose "
                                f"{answer.decision.value}", answer)
        if self.elapsed() >= self.params["timeout"]:
            self._pending.cancel()
            self._pending = None
            decision = Decision.parse(self.params["default"])
            return self._finish(decision, f"no operator answer within "
                                f"{seconds(self.params['timeout'])}; default "
                                f"{decision.value}", None)
        return Status.RUNNING

    def _finish(self, decision: Decision, reason: str,
                answer: OperatorAnswer | None) -> Status:
        self.decision = decision
        self.answer = answer
        evidence = {"waited": self.elapsed(), "timed_out": 0.0 if answer else 1.0}
        if answer is not None and answer.note:
            reason += f" ({answer.note})"
        if decision is Decision.CONTINUE:
            return self.succeed(reason, **evidence)
        return self.fail(reason, **evidence)

    def halt(self) -> None:
        if self._pending is not None:
            self._pending.cancel()
            self._pending = None
