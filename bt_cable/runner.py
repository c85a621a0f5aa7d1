"""The runner: ticks a tree on the backend's clock until it finishes, and records the run."""

from __future__ import annotations

import logging
import signal
import threading
import time as wall_clock
import traceback
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import FrameType, TracebackType
from typing import Any

import py_trees

from bt_cable.errors import ConfigurationError
from bt_cable.recording.attribution import attribute
from bt_cable.recording.recorder import Recorder
from bt_cable.recording.run_record import NodeOutcome, RunError, RunRecord
from bt_cable.recording.snapshot import TickTracker
from bt_cable.recording.tick_log import TickEvent
from bt_cable.robots.interface import Cell

log = logging.getLogger(__name__)
Status = py_trees.common.Status

OUTCOMES = ("success", "failure", "budget", "fault", "error", "interrupted")
DEFAULT_BUDGET_S = 300.0
#: Signals that stop a run as Ctrl-C does (under `stop_signals`).
STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP)


class StopSignal(KeyboardInterrupt):
    """A stop signal (SIGTERM, SIGHUP) raised into the run, handled as Ctrl-C is.

    Attributes:
        signum: The signal number.
    """

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def name(self) -> str:
        return signal.Signals(self.signum).name


class _StopRequests:
    """Stop signals received, and whether a runner's tick loop may be interrupted now.

    Signal handlers run in the main thread between bytecodes. While a Runner ticks
    (`armed`), the first stop signal raises StopSignal there, so the run ends as after
    Ctrl-C: the tree stops, `cell.safe_stop()` runs and the run folder is completed.
    Outside the tick loop (backend start, clearance images, writing results) a signal is
    only recorded; the next tick loop ends at once, and `requested` tells the CLI not to
    start another run. A second signal while stopping is recorded, never raised.
    """

    def __init__(self) -> None:
        self.received: list[int] = []
        self.armed = False

    def handle(self, signum: int, frame: FrameType | None) -> None:
        self.received.append(signum)
        if self.armed:
            self.armed = False
            raise StopSignal(signum)

    @property
    def requested(self) -> StopSignal | None:
        return StopSignal(self.received[0]) if self.received else None


_REQUESTS = _StopRequests()


@contextmanager
def stop_signals(signals: Sequence[int] = STOP_SIGNALS) -> Iterator[None]:
    """Handle `signals` like Ctrl-C while the block runs (main thread only; a no-op in
    other threads), then restore the previous handlers and forget what was received."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = {s: signal.signal(s, _REQUESTS.handle) for s in signals}
    try:
        yield
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
        _REQUESTS.received.clear()
        _REQUESTS.armed = False


def stop_requested() -> StopSignal | None:
    """The first stop signal received under `stop_signals`, or None."""
    return _REQUESTS.requested


@contextmanager
def _interruptible() -> Iterator[None]:
    """Let a stop signal raise StopSignal inside the block (at once if one is pending)."""
    pending = _REQUESTS.requested
    if pending is not None:
        raise pending
    _REQUESTS.armed = True
    try:
        yield
    finally:
        _REQUESTS.armed = False


class Runner:
    """Ticks a built tree against a cell on the backend clock.

    Each iteration checks `cell.health()`, ticks the tree once (recording every visit),
    and lets `1 / tick_rate_hz` of backend time pass with `cell.advance`. The run ends
    when the root succeeds or fails, the budget of backend time is spent, the cell
    reports a fault, an exception escapes from the tree or the backend, the user
    presses Ctrl-C, or (under `stop_signals`) SIGTERM or SIGHUP arrives. Whatever the
    ending, the tree is stopped, `cell.safe_stop()` is called and the recorder's
    `finish` receives the record; `run()` never raises for these endings.

    Args:
        root: The built tree's root behaviour (not yet set up).
        cell: The backend.
        tick_rate_hz: Ticks per second of backend time [Hz].
        budget_s: Most backend time the run may take [s].
        recorder: Receives the run as it happens (a RunFolder, a progress printer).
        operator: Passed to every node's `setup(robot=cell, operator=operator)`.
    """

    def __init__(self, root: py_trees.behaviour.Behaviour, cell: Cell, *,
                 tick_rate_hz: float = 50.0, budget_s: float = DEFAULT_BUDGET_S,
                 recorder: Recorder | None = None, operator: Any = None) -> None:
        if not tick_rate_hz > 0:
            raise ConfigurationError(f"tick rate must be positive [Hz]; got {tick_rate_hz}")
        if not budget_s > 0:
            raise ConfigurationError(f"budget must be positive [s]; got {budget_s}")
        self.root = root
        self.cell = cell
        self.tick_rate_hz = float(tick_rate_hz)
        self.dt = 1.0 / self.tick_rate_hz
        self.budget_s = float(budget_s)
        self.recorder = recorder
        self.operator = operator
        self.tracker = TickTracker(root)
        self.events: list[TickEvent] = []
        self.ticks = 0

    def run(self) -> RunRecord:
        """Set up the tree, tick it to the end, and return what happened."""
        tracker, cell = self.tracker, self.cell
        wall_start = wall_clock.perf_counter()
        outcome, reason = "error", ""
        error: RunError | None = None
        t_start = _safe_now(cell)
        try:
            if self.recorder is not None:
                self.recorder.start(tracker)
            with _interruptible():
                self._setup()
                log.info("ticking %r at %g Hz, budget %g s backend time, from t = %.3f s",
                         self.root.name, self.tick_rate_hz, self.budget_s, t_start)
                outcome, reason = self._loop(t_start + self.budget_s - 1e-9)
        except StopSignal as stop:
            outcome, reason = "interrupted", f"interrupted by {stop.name}"
        except KeyboardInterrupt:
            outcome, reason = "interrupted", "interrupted by the user (Ctrl-C)"
        except Exception as exc:
            node = _raising_node(exc.__traceback__)
            if node is not None:
                tracker.mark_error(node, f"{type(exc).__name__}: {exc}")
            path = tracker.state_of(node).info.path if node is not None else None
            error = RunError(path, f"{type(exc).__name__}: {exc}", traceback.format_exc())
            outcome = "error"
            reason = f"{path}: {error.message}" if path else error.message
            log.debug("exception raised in %s:\n%s", path or "the backend", error.traceback)
        running = [p for p in tracker.running_leaves() if error is None or p != error.path]
        stop_errors = self._stop()
        duration = _safe_now(cell) - t_start
        note = reason if outcome in ("fault", "interrupted", "budget") else ""
        if error is not None:
            note = error.message
        record = RunRecord(
            outcome=outcome, reason=reason, duration_s=duration, ticks=self.ticks,
            wall_s=wall_clock.perf_counter() - wall_start, tick_rate_hz=self.tick_rate_hz,
            budget_s=self.budget_s,
            nodes={s.info.path: NodeOutcome(s.status.name, s.successes, s.failures)
                   for s in tracker.states()},
            attribution=attribute(self.events, tracker.index, outcome, running=running,
                                  note=note, error_path=error.path if error else None),
            error=error, events=len(self.events), stop_errors=stop_errors,
        )
        log.info("run ended: %s%s after %d ticks, %.3f s backend time, %.3f s wall",
                 outcome, f" ({reason})" if reason else "", self.ticks, duration, record.wall_s)
        if self.recorder is not None:
            self.recorder.finish(record)
        return record

    def _loop(self, deadline: float) -> tuple[str, str]:
        """Tick until the tree ends, the cell faults or `deadline` passes: (outcome, reason)."""
        tracker, cell, root, recorder = self.tracker, self.cell, self.root, self.recorder
        visit, events = tracker.run, self.events
        while True:
            fault = cell.health()
            if fault is not None:
                log.info("cell fault at tick %d: %s (%s) %s", self.ticks, fault.reason,
                         getattr(fault.kind, "value", fault.kind), fault.evidence)
                return "fault", fault.reason
            now = cell.clock.now()
            if now > deadline:
                return "budget", f"budget of {self.budget_s:g} s spent"
            tracker.begin(self.ticks, now)
            try:
                for node in root.tick():
                    visit(node)
            finally:
                tracker.finalise()
                events.extend(tracker.events)
                self.ticks += 1
                if recorder is not None:
                    recorder.tick(tracker.tick, now, tracker.events)
            status = root.status
            if status is Status.SUCCESS:
                return "success", ""
            if status is Status.FAILURE:
                return "failure", _root_reason(tracker)
            cell.advance(self.dt)

    def _setup(self) -> None:
        """Call `setup(robot=cell, operator=...)` on every node (py_trees does not recurse)."""
        nodes = 0
        for node in self.root.iterate():
            node.setup(robot=self.cell, operator=self.operator)
            nodes += 1
        log.debug("set up %d nodes of %r", nodes, self.root.name)

    def _stop(self) -> list[str]:
        """Stop a still-running tree (leaves halt) and the cell; collect, never raise."""
        problems: list[str] = []
        if self.root.status is Status.RUNNING:
            try:
                self.root.stop(Status.INVALID)
            except Exception as exc:
                problems.append(f"stopping the tree: {type(exc).__name__}: {exc}")
        try:
            self.cell.safe_stop()
        except Exception as exc:
            problems.append(f"cell.safe_stop(): {type(exc).__name__}: {exc}")
        for problem in problems:  # the summary prints them; logged for the record
            log.debug("while stopping: %s", problem)
        return problems


def _safe_now(cell: Cell) -> float:
    try:
        return float(cell.clock.now())
    except Exception:
        return 0.0


def _root_reason(tracker: TickTracker) -> str:
    state = tracker.state_of(tracker.index.root.behaviour)
    return state.reason or state.feedback or "the root failed"


def _raising_node(tb: TracebackType | None) -> Any:
    """The deepest behaviour of the tree on the traceback (the node that raised), or None."""
    found = None
    while tb is not None:
        candidate = tb.tb_frame.f_locals.get("self")
        if isinstance(candidate, py_trees.behaviour.Behaviour):
            found = candidate
        tb = tb.tb_next
    return found
