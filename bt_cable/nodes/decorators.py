"""Decorator node types (retry, timeout, repeat, invert, force_*, guard), registered in REGISTRY.

py_trees' own Retry spends a tick per failed attempt and its Timeout reads wall time;
these restart in the same tick and read the backend clock.
"""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import py_trees

from bt_cable.control_types import ControlNodeType, Slot, SlotKind
from bt_cable.errors import BackendError, ParameterError
from bt_cable.leaf import Leaf
from bt_cable.node_meta import meta_of
from bt_cable.params import Dimension, Kind, Param
from bt_cable.registry import REGISTRY, Category, Registry
from bt_cable.robots.interface import Clock

Behaviour = py_trees.behaviour.Behaviour
Status = py_trees.common.Status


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


class Retry(py_trees.decorators.Decorator):
    """Re-run the child after a failure, up to `attempts` times, varying leaf parameters.

    Before attempt k >= 2 the overrides `vary[k - 2]` (the last entry for later
    attempts; none if `vary` is empty) are applied to the descendant leaves named by
    id; the child restarts in the same tick. Base parameters are restored when the
    retry ends (success, exhaustion or interruption).

    Attributes:
        attempt: The current (or last) attempt, 1-based.
        history: The failed attempts of the current (or last) activation.
    """

    def __init__(
        self,
        name: str,
        child: Behaviour,
        attempts: int,
        vary: Sequence[Mapping[str, Any]] = (),
    ) -> None:
        super().__init__(name=name, child=child)
        if isinstance(attempts, bool) or not isinstance(attempts, int) or attempts < 1:
            raise ParameterError(f"retry '{name}': attempts must be an integer >= 1, got "
                                 f"{attempts!r}")
        self.attempts = attempts
        self.vary: list[dict[str, Any]] = [dict(entry) for entry in vary]
        for entry in self.vary:
            for key in entry:
                _split_key(key)
        self.attempt = 1
        self.history: list[AttemptRecord] = []
        self._targets: dict[str, list[Leaf]] | None = None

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


class Timeout(py_trees.decorators.Decorator):
    """Fail (stopping the child) once the child has run `duration` [s] of backend time.

    The clock is `robot.clock`, bound in `setup(robot=cell)`.
    """

    def __init__(self, name: str, child: Behaviour, duration: float) -> None:
        super().__init__(name=name, child=child)
        if isinstance(duration, bool) or not isinstance(duration, int | float) or duration < 0:
            raise ParameterError(f"timeout '{name}': duration must be >= 0 s, got {duration!r}")
        self.duration = float(duration)
        self._clock: Clock | None = None
        self.started_at = 0.0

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


class Repeat(py_trees.decorators.Decorator):
    """Run the child `count` times in a row (restarting in the same tick); fail on a failure.

    Attributes:
        completed: Successful runs in the current (or last) activation.
    """

    def __init__(self, name: str, child: Behaviour, count: int) -> None:
        super().__init__(name=name, child=child)
        if isinstance(count, bool) or not isinstance(count, int) or count < 1:
            raise ParameterError(f"repeat '{name}': count must be an integer >= 1, got {count!r}")
        self.count = count
        self.completed = 0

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


class Invert(py_trees.decorators.Decorator):
    """SUCCESS becomes FAILURE and FAILURE becomes SUCCESS; RUNNING stays."""

    def __init__(self, name: str, child: Behaviour) -> None:
        super().__init__(name=name, child=child)

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.SUCCESS:
            self.feedback_message = f"'{self.decorated.name}' succeeded"
            return Status.FAILURE
        if status == Status.FAILURE:
            self.feedback_message = f"'{self.decorated.name}' failed"
            return Status.SUCCESS
        return status


class ForceSuccess(py_trees.decorators.Decorator):
    """FAILURE becomes SUCCESS; RUNNING stays."""

    def __init__(self, name: str, child: Behaviour) -> None:
        super().__init__(name=name, child=child)

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.FAILURE:
            self.feedback_message = f"ignored failure: {self.decorated.feedback_message}"
            return Status.SUCCESS
        return status


class ForceFailure(py_trees.decorators.Decorator):
    """SUCCESS becomes FAILURE; RUNNING stays."""

    def __init__(self, name: str, child: Behaviour) -> None:
        super().__init__(name=name, child=child)

    def update(self) -> Status:
        status = self.decorated.status
        if status == Status.SUCCESS:
            self.feedback_message = f"'{self.decorated.name}' succeeded (forced failure)"
            return Status.FAILURE
        return status


# -- guard ----------------------------------------------------------------------------------


class Guard(py_trees.composites.Composite):
    """Tick `condition` every tick; tick `child` only while it succeeds, else FAILURE.

    A condition that fails (or is still running) interrupts a running child.
    """

    def __init__(self, name: str, condition: Behaviour, child: Behaviour) -> None:
        super().__init__(name=name, children=[condition, child])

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


# -- factories and declarations -------------------------------------------------------------


def make_retry(name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Retry:
    return Retry(name, children[0], attempts=params["attempts"], vary=params.get("vary", ()))


def make_timeout(name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Timeout:
    return Timeout(name, children[0], duration=params["duration"])


def make_repeat(name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Repeat:
    return Repeat(name, children[0], count=params["count"])


def make_invert(name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Invert:
    return Invert(name, children[0])


def make_force_success(
    name: str, params: Mapping[str, Any], children: Sequence[Behaviour]
) -> ForceSuccess:
    return ForceSuccess(name, children[0])


def make_force_failure(
    name: str, params: Mapping[str, Any], children: Sequence[Behaviour]
) -> ForceFailure:
    return ForceFailure(name, children[0])


def make_guard(name: str, params: Mapping[str, Any], children: Sequence[Behaviour]) -> Guard:
    return Guard(name, children[0], children[1])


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


def _decorator(
    name: str, doc: str, params: tuple[Param, ...], factory: Any,
    slots: tuple[Slot, ...] = (CHILD,),
) -> ControlNodeType:
    count = sum(1 for slot in slots if slot.kind is SlotKind.NODE)
    return ControlNodeType(
        name=name, category=Category.DECORATOR, doc=doc, params=params,
        min_children=count, max_children=count, factory=factory, slots=slots,
    )


NODE_TYPES: tuple[ControlNodeType, ...] = (
    _decorator(
        "retry", "Re-run the child after a failure, varying leaf parameters per attempt.",
        (Param("attempts", "Total attempts, the first included.", kind=Kind.INT, default=3,
               minimum=1),),
        make_retry, slots=(CHILD, VARY),
    ),
    _decorator(
        "timeout", "Fail, stopping the child, after a duration of backend (sim) time.",
        (Param("duration", "Longest time the child may run.", dimension=Dimension.TIME,
               minimum=0.0),),
        make_timeout,
    ),
    _decorator(
        "repeat", "Run the child a number of times in a row; fail on its first failure.",
        (Param("count", "Successful runs needed.", kind=Kind.INT, minimum=1),),
        make_repeat,
    ),
    _decorator("invert", "Swap the child's success and failure.", (), make_invert),
    _decorator("force_success", "Report success when the child fails.", (), make_force_success),
    _decorator("force_failure", "Report failure when the child succeeds.", (), make_force_failure),
    _decorator(
        "guard", "Tick the child only while the condition succeeds; else fail.", (), make_guard,
        slots=(CONDITION, CHILD),
    ),
)


def register(registry: Registry) -> None:
    """Add the decorator node types to `registry`."""
    for node_type in NODE_TYPES:
        registry.add(node_type)


register(REGISTRY)
