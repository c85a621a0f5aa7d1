"""The recorder interface the runner calls: start, every tick, finish."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Protocol

from bt_cable.recording.snapshot import TickTracker
from bt_cable.recording.tick_log import TickEvent

if TYPE_CHECKING:
    from bt_cable.recording.run_record import RunRecord


class Recorder(Protocol):
    """Receives a run as it happens. Implementations must not raise on ordinary input."""

    def start(self, tracker: TickTracker) -> None:
        """Before the first tick; `tracker` holds the tree index and live node states."""

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        """After every tick (events may be empty); time is the backend clock [s]."""

    def finish(self, record: RunRecord) -> None:
        """After the run, whatever its outcome (also after an interrupt or an error)."""


class Recorders:
    """Several recorders called in order, as one."""

    def __init__(self, *recorders: Recorder) -> None:
        self.recorders = recorders

    def start(self, tracker: TickTracker) -> None:
        for recorder in self.recorders:
            recorder.start(tracker)

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        for recorder in self.recorders:
            recorder.tick(tick, time, events)

    def finish(self, record: RunRecord) -> None:
        for recorder in self.recorders:
            recorder.finish(record)
