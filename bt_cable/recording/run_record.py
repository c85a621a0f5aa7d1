"""What one run of a tree came to: its outcome, per-node counts and attribution."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any

from bt_cable.recording.attribution import Attribution
from bt_cable.recording.tick_log import jsonable


@dataclass
class NodeOutcome:
    """How one node fared over a run.

    Attributes:
        status: Its last known status ("SUCCESS", "FAILURE", "RUNNING", "INVALID").
        successes: Activations that ended in SUCCESS.
        failures: Activations that ended in FAILURE.
    """

    status: str
    successes: int = 0
    failures: int = 0


@dataclass
class RunError:
    """An exception that ended a run.

    Attributes:
        path: Tree path of the node it escaped from, or None (backend, runner).
        message: "ExceptionType: message".
        traceback: The formatted traceback.
    """

    path: str | None
    message: str
    traceback: str


@dataclass
class RunRecord:
    """What happened in one run.

    Attributes:
        outcome: success | failure | budget | fault | error | interrupted.
        reason: One line on why (the fault, the error, the budget), "" on success.
        duration_s: Backend time from the first tick to the end [s].
        ticks: Ticks performed.
        wall_s: Wall-clock time of the run [s].
        tick_rate_hz: Tick rate [Hz].
        budget_s: Backend-time budget [s].
        nodes: Tree path -> NodeOutcome.
        attribution: What the outcome is attributed to.
        error: The exception for outcome "error", else None.
        events: Number of tick events recorded.
        stop_errors: Problems while stopping the tree or the cell at the end.
    """

    outcome: str
    reason: str
    duration_s: float
    ticks: int
    wall_s: float
    tick_rate_hz: float
    budget_s: float
    nodes: dict[str, NodeOutcome]
    attribution: Attribution
    error: RunError | None = None
    events: int = 0
    stop_errors: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        """True when the tree succeeded."""
        return self.outcome == "success"

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        data: dict[str, Any] = {
            "outcome": self.outcome, "reason": self.reason,
            "duration_s": self.duration_s, "ticks": self.ticks, "wall_s": self.wall_s,
            "tick_rate_hz": self.tick_rate_hz, "budget_s": self.budget_s,
            "events": self.events,
            "nodes": {p: asdict(n) for p, n in self.nodes.items()},
            "attribution": self.attribution.to_dict(),
            "error": asdict(self.error) if self.error is not None else None,
            "stop_errors": list(self.stop_errors),
        }
        return jsonable(data)
