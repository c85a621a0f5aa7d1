"""What was visited during a tick, and snapshots of the tree built from it.

py_trees resets children interrupted by a Timeout or a Parallel to INVALID before the
tick returns, and a retry may visit a child twice in one tick (FAILURE, then RUNNING
again). So statuses are taken as each node is yielded by the tick (the visitor), not
read from the tree afterwards.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass, field
from typing import Any

import py_trees

from bt_cable.recording.nodes import NodeInfo, TreeIndex
from bt_cable.recording.tick_log import TickEvent, jsonable

Status = py_trees.common.Status
_RUNNING = Status.RUNNING
_SUCCESS = Status.SUCCESS
_FAILURE = Status.FAILURE
_INVALID = Status.INVALID


class NodeState:
    """Last known state of one node, updated as the node is visited.

    Attributes:
        info: Static info of the node.
        status: Status at its last visit (INVALID if never visited).
        tick: Tick of its last visit (-1 if never).
        visits: Statuses of every visit during tick `tick`, in order.
        interrupted: Stopped by a parent while running, after its last visit.
        successes: Number of activations that ended in SUCCESS.
        failures: Number of activations that ended in FAILURE.
        feedback: Feedback message at its last status change.
        reason: Reason of its last finished activation (leaves: the outcome's reason).
        evidence: Evidence of its last finished activation [SI].
        last_failure: (tick, time [s], reason) of its last FAILURE, or None.
        error: Message of an exception raised inside this node, or None.
        params: Effective parameters at its last status change [SI], or None.
        inputs: Parameters read from other leaves' outputs then (see TickEvent.inputs).
        outputs: What it wrote when it last succeeded.
    """

    __slots__ = ("error", "evidence", "failures", "feedback", "info", "inputs",
                 "interrupted", "last_failure", "outputs", "params", "reason", "status",
                 "successes", "tick", "visits")

    def __init__(self, info: NodeInfo) -> None:
        self.info = info
        self.status: Status = _INVALID
        self.tick = -1
        self.visits: list[Status] = []
        self.interrupted = False
        self.successes = 0
        self.failures = 0
        self.feedback = ""
        self.reason: str | None = None
        self.evidence: dict[str, float] = {}
        self.last_failure: tuple[int, float, str] | None = None
        self.error: str | None = None
        self.params: dict[str, Any] | None = None
        self.inputs: dict[str, dict[str, Any]] = {}
        self.outputs: dict[str, Any] = {}


def _reason_of(behaviour: Any) -> str | None:
    """What `_event` would record as the reason of a finished activation."""
    outcome = getattr(behaviour, "outcome", None)
    if outcome is not None:
        return str(outcome.reason)
    return str(behaviour.feedback_message or "") or None


class TickTracker(py_trees.visitors.VisitorBase):
    """A py_trees visitor that records every visit and turns status changes into events.

    Use it as the runner does: `begin(tick, time)`, then `run(node)` for every node the
    root's `tick()` yields, then `finalise()`; the tick's events are in `events`. It also
    works as a visitor of `py_trees.trees.BehaviourTree` (call `begin` in a pre-tick
    handler).
    """

    def __init__(self, root: py_trees.behaviour.Behaviour) -> None:
        super().__init__(full=False)
        self.index = TreeIndex(root)
        self._states: dict[int, NodeState] = {}
        for info in self.index:
            self._states[id(info.behaviour)] = NodeState(info)
        self._running: dict[int, NodeState] = {}
        self.tick = -1
        self.time = 0.0
        self.events: list[TickEvent] = []

    # -- visitor protocol ---------------------------------------------------------------
    def begin(self, tick: int, time: float) -> None:
        """Start tick number `tick` at backend time `time` [s]."""
        self.tick = tick
        self.time = time
        self.events = []

    def initialise(self) -> None:
        """py_trees hook before a tick: clears the events (if `begin` was not called)."""
        if self.events:
            self.events = []

    def run(self, behaviour: py_trees.behaviour.Behaviour) -> None:
        """Record one visit: the behaviour has just been ticked and set its status."""
        key = id(behaviour)
        state = self._states.get(key)
        if state is None:
            state = self._states[key] = NodeState(self.index.get(behaviour))
        status = behaviour.status
        old = _INVALID if state.interrupted else state.status
        new_tick = state.tick != self.tick
        if new_tick:
            state.tick = self.tick
            state.visits = [status]
        else:
            state.visits.append(status)
        state.interrupted = False
        state.status = status
        if status is _RUNNING:
            self._running[key] = state
            if old is _RUNNING:
                return
        else:
            self._running.pop(key, None)
            if status is _SUCCESS:
                state.successes += 1
                # A node re-run every tick (memory-less sequence, guard condition) that
                # succeeds again for the same reason is counted, not logged again.
                if old is _SUCCESS and new_tick and _reason_of(behaviour) == state.reason:
                    return
            elif status is _FAILURE:
                state.failures += 1
        self.events.append(self._event(state, old, status, interrupted=False))

    def finalise(self) -> None:
        """py_trees hook after a tick: notice running nodes that a parent stopped."""
        stopped = None
        for key, state in self._running.items():
            if state.info.behaviour.status is not _RUNNING:
                if stopped is None:
                    stopped = []
                stopped.append(key)
        if stopped is None:
            return
        for key in stopped:
            state = self._running.pop(key)
            live = state.info.behaviour.status
            state.interrupted = live is _INVALID
            if not state.interrupted:
                state.status = live
            self.events.append(self._event(state, _RUNNING, live, interrupted=state.interrupted))

    def _event(self, state: NodeState, old: Status, new: Status, *,
               interrupted: bool) -> TickEvent:
        info = state.info
        behaviour: Any = info.behaviour
        feedback = str(behaviour.feedback_message or "")
        event = TickEvent(self.tick, self.time, info.path, info.node_type, old.name, new.name,
                          feedback, interrupted)
        terminal = new is _SUCCESS or new is _FAILURE
        if info.has_outcome:
            event.measurements = dict(behaviour.measurements)
            event.params = state.params = info.params
            inputs = getattr(behaviour, "inputs", {})
            event.inputs = state.inputs = {k: v.to_dict() for k, v in inputs.items()}
            written = getattr(behaviour, "written", {})
            if new is _SUCCESS and written:
                event.outputs = state.outputs = dict(written)
            outcome = behaviour.outcome
            if terminal and outcome is not None:
                event.reason = str(outcome.reason)
                event.evidence = dict(outcome.evidence)
        state.feedback = feedback
        if terminal:
            state.reason = event.reason if event.reason is not None else (feedback or None)
            state.evidence = event.evidence
            if new is _FAILURE:
                state.last_failure = (self.tick, self.time, state.reason or "")
        return event

    # -- queries ------------------------------------------------------------------------
    def state(self, path: str) -> NodeState:
        """State of the node at `path` (KeyError if there is none)."""
        return self._states[id(self.index.by_path[path].behaviour)]

    def state_of(self, behaviour: py_trees.behaviour.Behaviour) -> NodeState:
        """State of `behaviour`."""
        state = self._states.get(id(behaviour))
        if state is None:
            state = self._states[id(behaviour)] = NodeState(self.index.get(behaviour))
        return state

    def states(self) -> Iterator[NodeState]:
        """Every node's state, parents before children."""
        for info in self.index:
            yield self._states[id(info.behaviour)]

    def running_leaves(self) -> list[str]:
        """Paths of leaves whose last visit left them RUNNING."""
        return [s.info.path for s in self._running.values() if s.info.is_leaf]

    def mark_error(self, behaviour: py_trees.behaviour.Behaviour | None, message: str) -> None:
        """Note that an exception escaped from `behaviour` (shown in snapshots)."""
        if behaviour is not None:
            self.state_of(behaviour).error = message

    def snapshot(self, title: str = "") -> Snapshot:
        """The tree as of the last tick (see Snapshot)."""
        return Snapshot(self.tick, self.time, self._snapshot_node(self.index.root), title)

    def _snapshot_node(self, info: NodeInfo) -> SnapshotNode:
        state = self._states[id(info.behaviour)]
        visited = state.tick == self.tick and self.tick >= 0
        status = state.status.name
        if state.error is not None:
            status = "ERROR"
        reason = state.reason
        if state.error is not None:
            reason = state.error
        elif state.status is _RUNNING:
            reason = None
        failed_earlier = None
        if state.last_failure is not None and state.status is not _FAILURE:
            tick, time, why = state.last_failure
            failed_earlier = f"failed at {time:.2f} s (tick {tick}): {why}".rstrip(": ")
        params = state.params if state.params is not None else info.params
        feedback = state.feedback
        if visited and state.status is _RUNNING:
            feedback = str(info.behaviour.feedback_message or "")
        return SnapshotNode(
            path=info.path, node_type=info.node_type, category=info.category, name=info.name,
            status=status, visited=visited, params=jsonable(params),
            param_text=info.param_text(params, state.inputs, long=False),
            outputs=jsonable(state.outputs), feedback=feedback, reason=reason,
            evidence=dict(state.evidence) if state.status is not _RUNNING else {},
            interrupted=state.interrupted, failed_earlier=failed_earlier,
            visits=[s.name for s in state.visits] if visited else [],
            successes=state.successes, failures=state.failures,
            children=[self._snapshot_node(c) for c in info.children],
        )


@dataclass
class SnapshotNode:
    """One node of a snapshot.

    Attributes:
        path: Tree path.
        node_type: Tree-language type ("Comb", "retry").
        category: "leaf", "composite" or "decorator".
        name: Display name.
        status: "SUCCESS", "FAILURE", "RUNNING", "INVALID" (never visited) or "ERROR"
            (an exception escaped from it).
        visited: Visited in the snapshot's tick; unvisited nodes show their last known
            status, greyed.
        params: Effective parameters [SI].
        param_text: Parameters as "name=value" in display units ("(from id.key)" after
            those read from another leaf's output).
        outputs: What the leaf wrote when it last succeeded [SI].
        feedback: Feedback message.
        reason: Why it finished (failure cause or success summary), or None.
        evidence: Measured values supporting the reason [SI].
        interrupted: Stopped by a parent while running.
        failed_earlier: A failure of this node that was recovered (retry, fallback), or None.
        visits: Statuses of each visit in the snapshot's tick.
        successes: Activations ended in SUCCESS so far.
        failures: Activations ended in FAILURE so far.
        children: Child nodes.
    """

    path: str
    node_type: str
    category: str
    name: str
    status: str
    visited: bool
    params: dict[str, Any] = field(default_factory=dict)
    param_text: list[str] = field(default_factory=list)
    outputs: dict[str, Any] = field(default_factory=dict)
    feedback: str = ""
    reason: str | None = None
    evidence: dict[str, float] = field(default_factory=dict)
    interrupted: bool = False
    failed_earlier: str | None = None
    visits: list[str] = field(default_factory=list)
    successes: int = 0
    failures: int = 0
    children: list[SnapshotNode] = field(default_factory=list)

    def walk(self) -> Iterator[SnapshotNode]:
        """This node and its descendants, depth first."""
        yield self
        for child in self.children:
            yield from child.walk()

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready nested mapping."""
        return {
            "path": self.path, "type": self.node_type, "category": self.category,
            "name": self.name, "status": self.status, "visited": self.visited,
            "params": self.params, "outputs": self.outputs, "feedback": self.feedback,
            "reason": self.reason,
            "evidence": jsonable(self.evidence), "interrupted": self.interrupted,
            "failed_earlier": self.failed_earlier, "visits": self.visits,
            "successes": self.successes, "failures": self.failures,
            "children": [c.to_dict() for c in self.children],
        }


@dataclass
class Snapshot:
    """The tree after one tick: structure, statuses, parameters and reasons.

    Attributes:
        tick: Tick the snapshot was taken after (-1 before the first tick).
        time: Backend time of that tick [s].
        root: The root node.
        title: Caption for renderers (tree name, outcome).
    """

    tick: int
    time: float
    root: SnapshotNode
    title: str = ""

    def walk(self) -> Iterator[SnapshotNode]:
        """Every node, depth first."""
        return self.root.walk()

    def find(self, path: str) -> SnapshotNode:
        """The node at `path`; KeyError if absent."""
        for node in self.walk():
            if node.path == path:
                return node
        raise KeyError(path)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        return {"tick": self.tick, "time": self.time, "title": self.title,
                "root": self.root.to_dict()}
