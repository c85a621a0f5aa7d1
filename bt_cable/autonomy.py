"""Autonomy levels (in the spirit of FlexBE): which leaves ask the operator before acting."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from enum import Enum, IntEnum
from typing import Any, Protocol, runtime_checkable

import py_trees

from bt_cable.errors import ConfigurationError
from bt_cable.operator import AutoOperator, Decision, Operator, PendingDecision
from bt_cable.params import Kind, Param


class AutonomyLevel(IntEnum):
    """How much the tree may do on its own; higher is more autonomous."""

    OFF = 0  # every acting leaf asks first
    LOW = 1
    HIGH = 2
    FULL = 3  # nothing asks

    @staticmethod
    def parse(value: str | int | AutonomyLevel) -> AutonomyLevel:
        """A level from its name (`off`, `low`, `high`, `full`); ConfigurationError otherwise."""
        if isinstance(value, AutonomyLevel):
            return value
        try:
            return AutonomyLevel[str(value).strip().upper()]
        except KeyError:
            choices = ", ".join(level.name.lower() for level in AutonomyLevel)
            raise ConfigurationError(
                f"unknown autonomy level {value!r}; expected one of {choices}") from None


AUTONOMY_CHOICES = tuple(level.name.lower() for level in AutonomyLevel)

#: Per leaf type, the level from which it acts without confirmation. OFF: never asks
#: (checks, the operator escalation itself); HIGH: motions of the chopstick arm and the
#: gripper arm; FULL: the force-guided insertion states and letting go of the module.
LEAF_LEVELS: dict[str, AutonomyLevel] = {
    "IsPortClear": AutonomyLevel.OFF,
    "EscalateToOperator": AutonomyLevel.OFF,
    "RecoverArm": AutonomyLevel.OFF,  # asks its own question, naming the fault
    "MoveToPort": AutonomyLevel.HIGH,
    "Insert": AutonomyLevel.HIGH,
    "Rotate": AutonomyLevel.HIGH,
    "Comb": AutonomyLevel.HIGH,
    "Withdraw": AutonomyLevel.HIGH,
    "Open": AutonomyLevel.HIGH,
    "Close": AutonomyLevel.HIGH,
    "MoveToPreInsert": AutonomyLevel.HIGH,
    "ViewPort": AutonomyLevel.HIGH,
    "RetractGripper": AutonomyLevel.HIGH,
    "Approach": AutonomyLevel.FULL,
    "Search": AutonomyLevel.FULL,
    "Align": AutonomyLevel.FULL,
    "InsertTransceiver": AutonomyLevel.FULL,
    "ReleaseTransceiver": AutonomyLevel.FULL,
}
#: Level of a leaf type not in LEAF_LEVELS (and without an `AUTONOMY` class attribute).
DEFAULT_LEAF_LEVEL = AutonomyLevel.HIGH
CONFIRM_OPTIONS = (Decision.CONTINUE, Decision.ABORT)
DEFAULT_CONFIRM_TIMEOUT = 120.0  # [s, backend clock]


class ConfirmState(Enum):
    """Where a confirmation stands."""

    WAITING = "waiting"
    GRANTED = "granted"
    DECLINED = "declined"
    TIMED_OUT = "timed_out"


@dataclass(frozen=True)
class AutonomyPolicy:
    """The run's autonomy level, with optional per-type overrides.

    Args:
        level: The run's level.
        levels: Overrides of LEAF_LEVELS per leaf type.
        timeout: How long a leaf waits for a confirmation [s, backend clock]; then it
            fails ("no operator confirmation ...").
    """

    level: AutonomyLevel
    levels: Mapping[str, AutonomyLevel] = field(default_factory=dict)
    timeout: float = DEFAULT_CONFIRM_TIMEOUT

    @staticmethod
    def parse(value: str | AutonomyLevel | AutonomyPolicy) -> AutonomyPolicy:
        """A policy from a level name (`--autonomy high`) or an existing policy."""
        if isinstance(value, AutonomyPolicy):
            return value
        return AutonomyPolicy(AutonomyLevel.parse(value))

    def required(self, leaf: Any) -> AutonomyLevel:
        """The level from which `leaf` (an instance or class) acts without asking."""
        cls = leaf if isinstance(leaf, type) else type(leaf)
        node_type = getattr(cls, "NODE_TYPE", "") or cls.__name__
        if node_type in self.levels:
            return AutonomyLevel.parse(self.levels[node_type])
        declared = getattr(cls, "AUTONOMY", None)
        if declared is not None:
            return AutonomyLevel.parse(declared)
        return LEAF_LEVELS.get(node_type, DEFAULT_LEAF_LEVEL)

    def needs_confirmation(self, leaf: Any) -> bool:
        """True when `leaf` must ask before acting at this policy's level."""
        return self.level < self.required(leaf)

    def confirm(self, leaf: Any, operator: Operator | None) -> Confirmation | None:
        """Ask `operator` whether `leaf` may go ahead; None when it needs no confirmation.

        Without an operator, an AutoOperator answers abort (nothing acts unconfirmed).
        """
        if not self.needs_confirmation(leaf):
            return None
        asker = operator if operator is not None else AutoOperator(Decision.ABORT)
        meta = getattr(leaf, "bt_meta", None)
        node = str(getattr(meta, "path", "") or "")
        pending = asker.ask(confirmation_question(leaf), CONFIRM_OPTIONS, self.timeout,
                            node=node)
        return Confirmation(pending, self.timeout)


class Confirmation:
    """One open "proceed?" question of a leaf, polled once per tick."""

    def __init__(self, pending: PendingDecision, timeout: float) -> None:
        self.pending = pending
        self.timeout = timeout
        self.reason = ""

    def poll(self, waited: float) -> ConfirmState:
        """The state after `waited` [s] on the backend clock; sets `reason` when final."""
        answer = self.pending.poll()
        if answer is not None:
            if answer.decision is Decision.CONTINUE:
                return ConfirmState.GRANTED
            self.reason = "operator declined"
            if answer.note:
                self.reason += f" ({answer.note})"
            return ConfirmState.DECLINED
        if waited >= self.timeout:
            self.pending.cancel()
            self.reason = f"no operator confirmation within {self.timeout:g} s"
            return ConfirmState.TIMED_OUT
        return ConfirmState.WAITING

    def cancel(self) -> None:
        self.pending.cancel()


def confirmation_question(leaf: Any) -> str:
    """'About to Insert (/Declutter/Insert) with depth=0.06 m, speed=0.02 m/s: proceed?'."""
    node_type = getattr(leaf, "NODE_TYPE", "") or type(leaf).__name__
    meta = getattr(leaf, "bt_meta", None)
    where = str(getattr(meta, "path", "") or getattr(leaf, "name", ""))
    label = f"{node_type} ({where})" if where and where != node_type else node_type
    params: Mapping[str, Any] = getattr(leaf, "params", {}) or {}
    declared = {p.name: p for p in getattr(leaf, "PARAMS", ())}
    shown = ", ".join(_format_param(name, value, declared.get(name))
                      for name, value in params.items())
    return f"About to {label}" + (f" with {shown}" if shown else "") + ": proceed?"


def _format_param(name: str, value: Any, param: Param | None) -> str:
    if isinstance(value, float):
        unit = param.unit if param is not None and param.kind is Kind.QUANTITY else ""
        return f"{name}={value:.4g}" + (f" {unit}" if unit and unit != "1" else "")
    return f"{name}={value}"


@runtime_checkable
class ConfirmsFirst(Protocol):
    """A node that can ask before acting: every `bt_cable.leaf.Leaf` (which imports this
    module, so the policy reaches leaves by this method, not by their class)."""

    def set_autonomy(self, policy: AutonomyPolicy | str | None) -> None:
        """Ask the operator before acting when `policy` requires it (None: never ask)."""


def apply_autonomy(root: py_trees.behaviour.Behaviour, policy: AutonomyPolicy | str) -> int:
    """Give every leaf of a built tree the policy; returns how many leaves will ask.

    Same effect as `setup(..., autonomy=policy)`, for callers (bt-run) whose runner
    calls `setup` without it; later `setup` calls without `autonomy=` keep it.
    """
    resolved = AutonomyPolicy.parse(policy)
    asking = 0
    for node in root.iterate():
        if isinstance(node, ConfirmsFirst):
            node.set_autonomy(resolved)
            asking += resolved.needs_confirmation(node)
    return asking
