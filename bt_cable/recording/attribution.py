"""Failure attribution: which leaf failed, why, and how the failure travelled up the tree."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

from bt_cable.recording.nodes import NodeInfo, TreeIndex, retry_attempts
from bt_cable.recording.tick_log import TickEvent, jsonable

_FALLBACK_TYPES = ("fallback", "selector")
_ABSORBING = {
    "invert": "inverted it into success",
    "force_success": "forced success",
}


@dataclass
class ChainStep:
    """How one ancestor reacted to a failure below it.

    Attributes:
        path: The ancestor's tree path.
        node_type: Its type ("retry", "fallback", "sequence", ...).
        action: "failed" (passed the failure up), "retried", "next_child" (fallback
            moved on), "absorbed" (invert, force_success, ...).
        text: Human-readable description.
    """

    path: str
    node_type: str
    action: str
    text: str


@dataclass
class FailureTrace:
    """One failure at its origin, and the chain it travelled through.

    Attributes:
        path: Tree path of the node where the failure arose (usually a leaf; a timeout
            or guard decorator when it failed its child).
        node_type: Its type.
        name: Its display name.
        params: Its effective parameters at the time [SI].
        param_text: The same as "name=value" in display units.
        reason: Why it failed.
        evidence: Measured values supporting the reason [SI].
        time: Backend time of the failure [s].
        tick: Tick of the failure.
        interrupted: Leaves a failing decorator stopped while they were running.
        chain: Ancestors' reactions, bottom-up, up to the root or to the node that
            handled the failure.
        handled_by: Path of the node that retried, moved past or absorbed the failure,
            or None when it reached the root.
        recovered: True when the handling node did not itself fail afterwards.
    """

    path: str
    node_type: str
    name: str
    params: dict[str, Any]
    param_text: list[str]
    reason: str
    evidence: dict[str, float]
    time: float
    tick: int
    interrupted: list[str] = field(default_factory=list)
    chain: list[ChainStep] = field(default_factory=list)
    handled_by: str | None = None
    recovered: bool = False

    @property
    def reached_root(self) -> bool:
        return self.handled_by is None

    def chain_text(self) -> str:
        """'Comb failed (reason) -> retry ... -> ...'."""
        head = f"{self.node_type} '{self.name}' failed ({self.reason})"
        return " -> ".join([head, *(step.text for step in self.chain)])


@dataclass
class Attribution:
    """What a run's outcome is attributed to.

    Attributes:
        outcome: The run's outcome (success, failure, budget, fault, error, interrupted).
        failure: The failure that ended the run (reached the root), or None.
        contributing: Earlier failures that were handled by a node that later failed
            anyway (e.g. retry attempts before the retry gave up), oldest first.
        recovered: Failures that a retry, fallback or decorator recovered from.
        running: Leaves still running when the run ended (budget, fault, interrupt).
        note: The fault or error message for those outcomes, else "".
        error_path: Node an exception escaped from (outcome "error"), or None.
    """

    outcome: str
    failure: FailureTrace | None = None
    contributing: list[FailureTrace] = field(default_factory=list)
    recovered: list[FailureTrace] = field(default_factory=list)
    running: list[str] = field(default_factory=list)
    note: str = ""
    error_path: str | None = None

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping."""
        data: dict[str, Any] = jsonable(asdict(self))
        for key, trace in (("failure", self.failure),):
            if trace is not None:
                data[key]["chain_text"] = trace.chain_text()
        return data


def attribute(events: Sequence[TickEvent], index: TreeIndex, outcome: str, *,
              running: Sequence[str] = (), note: str = "",
              error_path: str | None = None) -> Attribution:
    """Attribute a run's outcome from its tick events.

    Args:
        events: Every tick event of the run, in order.
        index: The tree's index (structure and types).
        outcome: The run's outcome.
        running: Leaves running at the end.
        note: Fault or error message.
        error_path: Node an exception escaped from.
    """
    traces = _traces(events, index)
    result = Attribution(outcome=outcome, running=list(running), note=note,
                         error_path=error_path)
    primary: FailureTrace | None = None
    if outcome == "failure":
        reaching = [t for t in traces if t.reached_root]
        primary = reaching[-1] if reaching else None
    result.failure = primary
    for trace in traces:
        if trace is primary:
            continue
        if trace.recovered:
            result.recovered.append(trace)
        else:
            result.contributing.append(trace)
    return result


def _traces(events: Sequence[TickEvent], index: TreeIndex) -> list[FailureTrace]:
    """Every failure origin in the run, with its chain."""
    by_tick: dict[int, list[int]] = {}
    for i, event in enumerate(events):
        by_tick.setdefault(event.tick, []).append(i)
    retry_failures: dict[str, int] = {}  # retry path -> child failures this activation
    traces: list[FailureTrace] = []
    pending: list[tuple[FailureTrace, int]] = []  # handled traces waiting for the handler
    for i, event in enumerate(events):
        info = index.by_path.get(event.path)
        if info is None:
            continue
        parent = info.parent
        if event.new == "FAILURE" and parent is not None and parent.node_type == "retry":
            retry_failures[parent.path] = retry_failures.get(parent.path, 0) + 1
        if event.new == "FAILURE" and _is_origin(i, events, by_tick[event.tick], info):
            trace = _trace(i, events, by_tick[event.tick], info, retry_failures)
            traces.append(trace)
            if trace.handled_by is not None:
                pending.append((trace, i))
        if event.new in ("SUCCESS", "FAILURE"):
            if info.node_type == "retry":
                retry_failures.pop(info.path, None)
            still = []
            for trace, at in pending:
                if trace.handled_by == event.path and i > at:
                    trace.recovered = event.new == "SUCCESS"
                else:
                    still.append((trace, at))
            pending = still
    for trace, _ in pending:  # handler never finished: the recovery is still going on
        trace.recovered = True
    return traces


def _is_origin(i: int, events: Sequence[TickEvent], tick_events: list[int],
               info: NodeInfo) -> bool:
    """True unless a direct child failed earlier in the same tick."""
    children = {c.path for c in info.children}
    return not any(j < i and events[j].new == "FAILURE" and events[j].path in children
                   for j in tick_events)


def _trace(i: int, events: Sequence[TickEvent], tick_events: list[int], info: NodeInfo,
           retry_failures: dict[str, int]) -> FailureTrace:
    event = events[i]
    subtree = {n.path for n in _descendants(info)}
    interrupted = [events[j].path for j in tick_events
                   if events[j].interrupted and events[j].path in subtree]
    reason = event.reason or event.feedback or (
        f"stopped {', '.join(interrupted)}" if interrupted else "failed")
    params = event.params or info.params
    trace = FailureTrace(
        path=info.path, node_type=info.node_type, name=info.name, params=jsonable(params),
        param_text=info.param_text(params, event.inputs),
        reason=reason, evidence=dict(event.evidence), time=event.time, tick=event.tick,
        interrupted=interrupted,
    )
    child, at = info, i
    for ancestor in info.ancestors():
        later = next((j for j in tick_events if j > at and events[j].path == ancestor.path), None)
        failed = later is not None and events[later].new == "FAILURE"
        kind = ancestor.node_type
        label = f"{kind} '{ancestor.name}'"
        if failed:
            assert later is not None
            if kind == "retry":
                n = retry_failures.get(ancestor.path, 0) + (1 if at > i else 0)
                text = f"{label} gave up after {_of(n, ancestor)} attempts"
            elif kind in _FALLBACK_TYPES:
                text = f"{label} failed: every child failed"
            else:
                text = f"{label} failed"
            trace.chain.append(ChainStep(ancestor.path, kind, "failed", text))
            child, at = ancestor, later
            continue
        if kind == "retry":
            n = retry_failures.get(ancestor.path, 0) + (1 if at > i else 0)
            action, text = "retried", f"{label} attempt {_of(n, ancestor)} failed; retrying"
        elif kind in _FALLBACK_TYPES:
            siblings = ancestor.children
            k = siblings.index(child) if child in siblings else -1
            nxt = siblings[k + 1].name if 0 <= k < len(siblings) - 1 else "?"
            action, text = "next_child", f"{label} tried next child '{nxt}'"
        elif kind in _ABSORBING:
            action, text = "absorbed", f"{label} {_ABSORBING[kind]}"
        else:
            action, text = "absorbed", f"{label} did not fail"
        trace.chain.append(ChainStep(ancestor.path, kind, action, text))
        trace.handled_by = ancestor.path
        break
    return trace


def _of(n: int, retry: NodeInfo) -> str:
    total = retry_attempts(retry)
    return f"{n}/{total}" if total is not None else str(n)


def _descendants(info: NodeInfo) -> list[NodeInfo]:
    out: list[NodeInfo] = []
    stack = list(info.children)
    while stack:
        node = stack.pop()
        out.append(node)
        stack.extend(node.children)
    return out


def format_attribution(attribution: Attribution, *, verbose: bool = True) -> str:
    """A few lines of text saying what the outcome is attributed to."""
    lines: list[str] = []
    trace = attribution.failure
    if trace is not None:
        lines.append(f"failed: {trace.node_type} {trace.path} at {trace.time:.2f} s "
                     f"(tick {trace.tick}): {trace.reason}")
        if trace.param_text:
            lines.append(f"  params:   {', '.join(trace.param_text)}")
        if trace.evidence:
            lines.append(f"  evidence: {_evidence(trace.evidence)}")
        if trace.interrupted:
            lines.append(f"  stopped:  {', '.join(trace.interrupted)}")
        lines.append(f"  chain:    {trace.chain_text()}")
    elif attribution.outcome == "failure":
        lines.append("failed: no failing node was recorded")
    if attribution.note:
        where = f" in {attribution.error_path}" if attribution.error_path else ""
        lines.append(f"{attribution.outcome}{where}: {attribution.note}")
    if attribution.running and attribution.outcome != "success":
        lines.append(f"running at the end: {', '.join(attribution.running)}")
    if verbose:
        for title, traces in (("before that", attribution.contributing),
                              ("recovered", attribution.recovered)):
            if traces:
                lines.append(f"{title}:")
                lines.extend(f"  {t.time:.2f} s: {t.chain_text()}"
                             + (f"  [{', '.join(t.param_text)}]" if t.param_text else "")
                             for t in traces)
    return "\n".join(lines)


def _evidence(evidence: dict[str, float]) -> str:
    return ", ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}"
                     for k, v in evidence.items())
