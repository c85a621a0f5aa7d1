"""Decorator node types (retry, timeout, repeat, invert, force_*, guard), registered in REGISTRY.

py_trees' own Retry spends a tick per failed attempt, its Timeout reads wall time and its
Repeat spends a tick per run: these restart in the same tick and read the backend clock.
invert, force_success and force_failure are py_trees' Inverter, FailureIsSuccess and
SuccessIsFailure (same statuses), saying in their feedback which child they overrode.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import py_trees

from bt_cable.errors import BackendError, ParameterError
from bt_cable.leaf import Leaf
from bt_cable.node_meta import meta_of
from bt_cable.params import TIME, Kind, Param
from bt_cable.registry import DeclaredNode, Slot, SlotKind, register_node
from bt_cable.robots.interface import Clock

Behaviour = py_trees.behaviour.Behaviour
Status = py_trees.common.Status


CHILD = Slot("child", SlotKind.NODE, "The decorated node.")
VARY = Slot(
    "vary",
    SlotKind.VARY,
    "Per retry, overrides {'<id>.<param>': value} for descendant leaves (attempt 2, 3, ...; "
    "the last entry applies to later attempts).",
    required=False,
)
CONDITION = Slot(
    "condition", SlotKind.NODE, "Checked every tick; the child runs while it succeeds."
)


def _checked(node_type: str, name: str, param: Param, value: Any) -> Any:
    """`value` parsed against `param`, for a node built by hand (a tree's values are
    parsed by the loader already, and pass unchanged)."""
    try:
        return param.parse(value)
    except ParameterError as error:
        raise ParameterError(f"{node_type} '{name}': parameter '{param.name}': "
                             f"{error}") from None


# -- retry ----------------------------------------------------------------------------------


@dataclass(frozen=True)
class AttemptRecord:
    """One failed attempt of a Retry, kept for failure attribution.

    Attributes:
        attempt: 1-based attempt number.
        overrides: The `vary` overrides in force {"<id>.<param>": SI value} ({} for base).
        reason: Why it failed (the failing leaf's reason, else the child's feedback).
        failed_path: Tree path (or name) of the deepest behaviour that failed, if found.
        time: Backend time the failing leaf finished [s], if known.
    """

    attempt: int
    overrides: dict[str, Any] = field(default_factory=dict)
    reason: str = ""
    failed_path: str | None = None
    time: float | None = None


def _split_key(key: str) -> tuple[str, str]:
    node_id, dot, param = key.rpartition(".")
    if not dot or not node_id or not param:
        raise ParameterError(f"vary key {key!r} must be '<id>.<param>'")
    return node_id, param


@register_node("retry")
class Retry(py_trees.decorators.Decorator, DeclaredNode):
    """Re-run the child after a failure, varying leaf parameters per attempt.

    Up to `attempts` times in all. Before attempt k >= 2 the overrides `vary[k - 2]`
    (the last entry for later attempts; none if `vary` is empty) are applied to the
    descendant leaves named by id; the child restarts in the same tick. Base parameters
    are restored when the retry ends (success, exhaustion or interruption).

    Attributes:
        attempt: The current (or last) attempt, 1-based.
        history: The failed attempts of the current (or last) activation.
    """

    PARAMS = (Param("attempts", kind=Kind.INT, default=3, min=1,
                    doc="Total attempts, the first included."),)
    SLOTS = (CHILD, VARY)

    def __init__(
        self,
        name: str,
        child: Behaviour,
        attempts: int = 3,
        vary: Sequence[Mapping[str, Any]] = (),
    ) -> None:
        super().__init__(name=name, child=child)
        self.attempts: int = _checked("retry", name, self.PARAMS[0], attempts)
        self.vary: list[dict[str, Any]] = [dict(entry) for entry in vary]
        for entry in self.vary:
            for key in entry:
                _split_key(key)
        self.attempt = 1
        self.history: list[AttemptRecord] = []
        self._targets: dict[str, list[Leaf]] | None = None

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Retry:
        return cls(name, children[0], attempts=params["attempts"], vary=params.get("vary", ()))

    def overrides_for(self, attempt: int) -> dict[str, Any]:
        """The `vary` overrides in force during `attempt` (1-based)."""
        if attempt <= 1 or not self.vary:
            return {}
        return dict(self.vary[min(attempt - 2, len(self.vary) - 1)])

    def _leaves_by_id(self) -> dict[str, list[Leaf]]:
        if self._targets is None:
            wanted = {_split_key(key)[0] for entry in self.vary for key in entry}
            found: dict[str, list[Leaf]] = {}
            for node in self.decorated.iterate():
                meta = meta_of(node)
                if isinstance(node, Leaf) and meta is not None and meta.node_id in wanted:
                    found.setdefault(meta.node_id, []).append(node)
            missing = sorted(wanted - set(found))
            if missing:
                raise ParameterError(
                    f"retry '{self.name}': vary names id(s) {', '.join(missing)} but no leaf "
                    "below it has that id"
                )
            self._targets = found
        return self._targets

    def _apply(self, attempt: int) -> None:
        if not self.vary:
            return
        per_id: dict[str, dict[str, Any]] = {}
        for key, value in self.overrides_for(attempt).items():
            node_id, param = _split_key(key)
            per_id.setdefault(node_id, {})[param] = value
        for node_id, leaves in self._leaves_by_id().items():
            for leaf in leaves:
                try:
                    leaf.set_overrides(per_id.get(node_id, {}))
                except KeyError as error:
                    raise ParameterError(f"retry '{self.name}': {error.args[0]}") from None

    def _record(self) -> AttemptRecord:
        failed = [
            node for node in self.decorated.iterate()
            if not node.children and node.status == Status.FAILURE
        ]
        if failed:
            def finished(node: Behaviour) -> float:
                outcome = getattr(node, "outcome", None)
                return outcome.time if outcome is not None else float("-inf")

            culprit = max(reversed(failed), key=finished)
            meta = meta_of(culprit)
            outcome = getattr(culprit, "outcome", None)
            reason = outcome.reason if outcome is not None else culprit.feedback_message
            return AttemptRecord(
                attempt=self.attempt,
                overrides=self.overrides_for(self.attempt),
                reason=reason or self.decorated.feedback_message,
                failed_path=meta.path if meta is not None else culprit.name,
                time=outcome.time if outcome is not None else None,
            )
        return AttemptRecord(
            attempt=self.attempt,
            overrides=self.overrides_for(self.attempt),
            reason=self.decorated.feedback_message,
        )

    def initialise(self) -> None:
        self.attempt = 1
        self.history = []
        self.feedback_message = ""
        self._apply(1)

    def tick(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        while True:
            yield from self.decorated.tick()
            if self.decorated.status != Status.FAILURE:
                break
            self.history.append(self._record())
            if self.attempt >= self.attempts:
                break
            self.attempt += 1
            self._apply(self.attempt)
        status = self.decorated.status
        if status == Status.SUCCESS:
            self.feedback_message = f"succeeded on attempt {self.attempt} of {self.attempts}"
        elif status == Status.FAILURE:
            last = self.history[-1].reason if self.history else ""
            self.feedback_message = f"failed all {self.attempts} attempt(s); last: {last}"
        else:
            status = Status.RUNNING
            self.feedback_message = f"attempt {self.attempt} of {self.attempts} running"
        if status != Status.RUNNING:
            self.stop(status)
        self.status = status
        yield self

    def update(self) -> Status:
        """Unused: tick() decides the status (py_trees requires the method)."""
        return self.status

    def terminate(self, new_status: Status) -> None:
        if new_status != Status.RUNNING and self.vary and self._targets is not None:
            for leaves in self._targets.values():
                for leaf in leaves:
                    leaf.set_overrides({})


# -- timeout --------------------------------------------------------------------------------


@register_node("timeout")
class Timeout(py_trees.decorators.Decorator, DeclaredNode):
    """Fail, stopping the child, after a duration of backend (sim) time.

    The child may run `duration` [s]; the clock is `robot.clock`, bound in
    `setup(robot=cell)`.
    """

    PARAMS = (Param("duration", unit=TIME, min=0.0, doc="Longest time the child may run."),)
    SLOTS = (CHILD,)

    def __init__(self, name: str, child: Behaviour, duration: float) -> None:
        super().__init__(name=name, child=child)
        self.duration: float = _checked("timeout", name, self.PARAMS[0], duration)
        self._clock: Clock | None = None
        self.started_at = 0.0

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any],
              children: Sequence[Behaviour]) -> Timeout:
        return cls(name, children[0], duration=params["duration"])

    def setup(self, **kwargs: Any) -> None:
        clock = getattr(kwargs.get("robot"), "clock", None)
        if clock is None:
            raise BackendError(f"timeout '{self.name}': setup() needs robot=<Cell> (its clock)")
        self._clock = clock

    def now(self) -> float:
        if self._clock is None:
            raise BackendError(f"timeout '{self.name}': used before setup(robot=...)")
        return self._clock.now()

    def elapsed(self) -> float:
        """Backend time since this activation started [s]."""
        return self.now() - self.started_at

    def initialise(self) -> None:
        self.started_at = self.now()
        self.feedback_message = ""

    def update(self) -> Status:
        """Unused: tick() decides the status (py_trees requires the method)."""
        return self.status

    def _expire(self) -> None:
        if self.decorated.status != Status.INVALID:
            self.decorated.stop(Status.INVALID)
        self.feedback_message = f"timed out after {self.duration:g} s"
        self.stop(Status.FAILURE)

    def tick(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        elif self.elapsed() >= self.duration:
            self._expire()
            yield self
            return
        yield from self.decorated.tick()
        status = self.decorated.status
        if status == Status.RUNNING and self.elapsed() >= self.duration:
            self._expire()
            yield self
            return
        if status not in (Status.SUCCESS, Status.FAILURE):
            status = Status.RUNNING
        if status != Status.RUNNING:
            self.stop(status)
        self.status = status
        yield self


# -- repeat, invert, force_* ----------------------------------------------------------------


@register_node("repeat")
class Repeat(py_trees.decorators.Decorator, DeclaredNode):
    """Run the child a number of times in a row; fail on its first failure.

    The child runs `count` times, restarting in the same tick.

    Attributes:
        completed: Successful runs in the current (or last) activation.
    """

    PARAMS = (Param("count", kind=Kind.INT, min=1, doc="Successful runs needed."),)
    SLOTS = (CHILD,)

    def __init__(self, name: str, child: Behaviour, count: int) -> None:
        super().__init__(name=name, child=child)
        self.count: int = _checked("repeat", name, self.PARAMS[0], count)
        self.completed = 0

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Repeat:
        return cls(name, children[0], count=params["count"])

    def initialise(self) -> None:
        self.completed = 0
        self.feedback_message = ""

    def update(self) -> Status:
        """Unused: tick() decides the status (py_trees requires the method)."""
        return self.status

    def tick(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            self.initialise()
        while True:
            yield from self.decorated.tick()
            if self.decorated.status != Status.SUCCESS:
                break
            self.completed += 1
            if self.completed >= self.count:
                break
        child_status = self.decorated.status
        if child_status == Status.SUCCESS:
            status = Status.SUCCESS
        elif child_status == Status.FAILURE:
            status = Status.FAILURE
        else:
            status = Status.RUNNING
        self.feedback_message = f"{self.completed} of {self.count} runs succeeded"
        if status != Status.RUNNING:
            self.stop(status)
        self.status = status
        yield self


class _OneChild(DeclaredNode):
    """A decorator declared with one child and no parameters."""

    SLOTS = (CHILD,)

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any],
              children: Sequence[Behaviour]) -> Any:
        return cls(name, children[0])  # type: ignore[call-arg]


@register_node("invert")
class Invert(py_trees.decorators.Inverter, _OneChild):
    """Swap the child's success and failure.

    py_trees' Inverter; its feedback names the child: "'Comb' succeeded".
    """

    def update(self) -> Status:
        status = super().update()
        if self.decorated.status == Status.SUCCESS:
            self.feedback_message = f"'{self.decorated.name}' succeeded"
        elif self.decorated.status == Status.FAILURE:
            self.feedback_message = f"'{self.decorated.name}' failed"
        return status


@register_node("force_success")
class ForceSuccess(py_trees.decorators.FailureIsSuccess, _OneChild):
    """Report success when the child fails.

    py_trees' FailureIsSuccess; its feedback keeps the failure: "ignored failure: ...".
    """

    def update(self) -> Status:
        status = super().update()
        if self.decorated.status == Status.FAILURE:
            self.feedback_message = f"ignored failure: {self.decorated.feedback_message}"
        return status


@register_node("force_failure")
class ForceFailure(py_trees.decorators.SuccessIsFailure, _OneChild):
    """Report failure when the child succeeds.

    py_trees' SuccessIsFailure; its feedback names the child.
    """

    def update(self) -> Status:
        status = super().update()
        if self.decorated.status == Status.SUCCESS:
            self.feedback_message = f"'{self.decorated.name}' succeeded (forced failure)"
        return status


# -- guard ----------------------------------------------------------------------------------


@register_node("guard")
class Guard(py_trees.composites.Composite, DeclaredNode):
    """Tick the child only while the condition succeeds; else fail.

    `condition` is ticked every tick; a condition that fails (or is still running)
    interrupts a running child.
    """

    SLOTS = (CONDITION, CHILD)

    def __init__(self, name: str, condition: Behaviour, child: Behaviour) -> None:
        super().__init__(name=name, children=[condition, child])

    @classmethod
    def build(cls, name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Guard:
        return cls(name, children[0], children[1])

    @property
    def condition(self) -> Behaviour:
        return self.children[0]

    @property
    def child(self) -> Behaviour:
        return self.children[1]

    def tick(self) -> Iterator[Behaviour]:
        if self.status != Status.RUNNING:
            for node in self.children:
                if node.status != Status.INVALID:
                    node.stop(Status.INVALID)
            self.initialise()
        self.current_child = self.condition
        yield from self.condition.tick()
        if self.condition.status == Status.SUCCESS:
            self.current_child = self.child
            yield from self.child.tick()
            status = self.child.status
            self.feedback_message = ""
            if status not in (Status.SUCCESS, Status.FAILURE):
                status = Status.RUNNING
        else:
            interrupted = self.child.status == Status.RUNNING
            if interrupted:
                self.child.stop(Status.INVALID)
            if self.condition.status == Status.RUNNING:
                self.condition.stop(Status.INVALID)
            self.feedback_message = f"condition '{self.condition.name}' did not succeed" + (
                f"; stopped '{self.child.name}'" if interrupted else ""
            )
            status = Status.FAILURE
        if status != Status.RUNNING:
            self.stop(status)
        self.status = status
        yield self


NODES: tuple[type[DeclaredNode], ...] = (Retry, Timeout, Repeat, Invert, ForceSuccess,
                                         ForceFailure, Guard)
