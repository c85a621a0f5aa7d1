"""The live view's recorder: hands each tick's events to a viewer thread, nothing more.

Threads. The runner calls `LiveView.tick` on the tick thread; it only puts the tick's
event list (a fresh list every tick, never changed afterwards) on a queue, so a viewer,
open or not, costs the run one `put` per tick with events. Nobody waits on that queue:
a daemon thread ("bt-view feed") wakes every FEED_PERIOD_S of wall time and drains it, so
a `put` never hands the GIL to another thread (a blocking `get` would, at every tick with
events; measured in bench/bench_view.py). The feed thread turns the batches into
JSON-ready mappings, picks up the
camera images and operator lines the run folder gained meanwhile, and publishes them to
the `LiveFeed`. HTTP handler threads read the feed: each server-sent-events client waits
on the feed's condition and sends the batches it has not sent yet. Only the feed thread
writes the feed; every read and write holds its lock.
"""

from __future__ import annotations

import queue
import threading
import time as time_module
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bt_cable.operator_channels import AUDIT_FILE
from bt_cable.recording.render_svg import render_svg
from bt_cable.recording.snapshot import TickTracker
from bt_cable.recording.tick_log import TickEvent
from bt_cable.view.run_data import (
    RunFiles,
    image_entries,
    model_from,
    node_params,
    read_audit,
)

if TYPE_CHECKING:
    from bt_cable.recording.run_record import RunRecord

HEARTBEAT_TICKS = 25  # a tick without events still reports the clock every this many ticks
FEED_PERIOD_S = 0.1  # the feed thread drains the queue this often [s of wall time]
_END = object()


class LiveFeed:
    """What a live run has published so far: batches of events, and its end.

    Attributes:
        svg: The tree drawn before the first tick ("" until the run starts).
        batches: Published batches, in order; a client resumes after its last one.
        record: record.json's content once the run has finished, else None.
    """

    def __init__(self, folder: Path, title: str) -> None:
        self.folder = Path(folder)
        self.title = title
        self.svg = ""
        self.batches: list[dict[str, Any]] = []
        self.events: list[dict[str, Any]] = []
        self.audit: list[dict[str, Any]] = []
        self.images: list[str] = []
        self.record: dict[str, Any] | None = None
        self.clients = 0
        self.cond = threading.Condition()

    def model(self) -> dict[str, Any]:
        """The page's model of the run so far, and the number of batches it includes."""
        with self.cond:
            record = dict(self.record) if self.record is not None else {
                "outcome": "running", "finished": False, "run": {"tree_name": self.title}}
            files = RunFiles(self.folder, record, list(self.events), list(self.audit),
                             list(self.images))
            model = model_from(files, live=True)
            model["seq"] = len(self.batches)
        return model

    def set_svg(self, svg: str) -> None:
        """Store the tree's drawing (once, before the first tick) and wake waiting pages."""
        with self.cond:
            self.svg = svg
            self.cond.notify_all()

    def wait_svg(self, timeout: float) -> str:
        """The tree's drawing, waiting up to `timeout` [s] for the run to start ("" if not)."""
        with self.cond:
            self.cond.wait_for(lambda: bool(self.svg), timeout=timeout)
            return self.svg

    def publish(self, batch: dict[str, Any]) -> None:
        """Add one batch and wake the clients (feed thread only)."""
        with self.cond:
            self.events.extend(batch.get("events", ()))
            self.audit.extend(batch.get("audit", ()))
            self.images.extend(i["file"] for i in batch.get("images", ()))
            self.batches.append(batch)
            self.cond.notify_all()

    def finish(self, record: dict[str, Any]) -> None:
        """Mark the run finished (feed thread only)."""
        with self.cond:
            self.record = record
            self.cond.notify_all()

    def wait_after(self, seq: int, timeout: float) -> tuple[list[dict[str, Any]], bool]:
        """Batches after the first `seq`, waiting up to `timeout` [s] for one; and finished."""
        with self.cond:
            self.cond.wait_for(lambda: len(self.batches) > seq or self.record is not None,
                               timeout=timeout)
            return self.batches[seq:], self.record is not None

    def client_connected(self, delta: int) -> None:
        """Count a server-sent-events client in (+1) or out (-1)."""
        with self.cond:
            self.clients += delta
            self.cond.notify_all()

    def wait_no_clients(self, timeout: float) -> bool:
        """Block until no page follows the run (they leave after the end); False on timeout."""
        with self.cond:
            return self.cond.wait_for(lambda: self.clients == 0, timeout=timeout)

    def wait_for_client(self, timeout: float | None = None) -> bool:
        """Block until a page is following the run; False on timeout [s]."""
        with self.cond:
            return self.cond.wait_for(lambda: self.clients > 0, timeout=timeout)


class LiveView:
    """A Recorder that feeds a live viewer page (see the module docstring).

    Args:
        folder: The run folder (images and the operator audit are picked up from it).
        title: The tree's name.
        wait_for_client: Before the first tick, wait until a page follows the run.
    """

    def __init__(self, folder: Path, title: str, *, wait_for_client: bool = False) -> None:
        self.feed = LiveFeed(folder, title)
        self.wait_for_client = wait_for_client
        self._queue: queue.SimpleQueue[Any] = queue.SimpleQueue()
        self._thread = threading.Thread(target=self._pump, name="bt-view feed", daemon=True)
        self._audit_size = 0
        self._audit_lines = 0
        self._image_names: set[str] = set()
        self._tick_time: dict[int, float] = {}
        self._t_start: float | None = None
        self.feed_cpu_s = 0.0  # CPU time of the feed thread, once the run has ended [s]

    # -- Recorder (tick thread) ------------------------------------------------------------
    def start(self, tracker: TickTracker) -> None:
        """Draw the tree once, before the first tick; start the feed thread."""
        self.feed.set_svg(render_svg(tracker.snapshot(self.feed.title)))
        self._thread.start()
        if self.wait_for_client:
            while not self.feed.wait_for_client(timeout=0.5):
                pass  # Ctrl-C interrupts between waits

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        """Enqueue the tick's events (and, every few ticks, the clock); nothing else."""
        if events:
            self._queue.put((tick, time, events))
        elif tick % HEARTBEAT_TICKS == 0:
            self._queue.put((tick, time, ()))

    def finish(self, record: RunRecord) -> None:
        """Enqueue the record; the feed thread publishes it after the last batch."""
        self._queue.put((_END, record))

    def close(self, timeout: float = 5.0) -> None:
        """Wait (up to `timeout` [s] each) for the feed thread to publish everything queued
        and for the pages following the run to receive its end."""
        if self._thread.is_alive():
            self._thread.join(timeout)
        if self.feed.record is not None:
            self.feed.wait_no_clients(timeout)

    # -- feed thread -----------------------------------------------------------------------
    def _pump(self) -> None:
        while True:
            time_module.sleep(FEED_PERIOD_S)
            while True:
                try:
                    item = self._queue.get_nowait()
                except queue.Empty:
                    break
                if item[0] is _END:
                    self._finish(item[1])
                    self.feed_cpu_s = time_module.thread_time()
                    return
                self._publish(*item)

    def _publish(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        dicts = [e.to_dict() for e in events]
        if self._t_start is None:
            self._t_start = time
        self._tick_time[tick] = time
        batch: dict[str, Any] = {"tick": tick, "t": time, "events": dicts}
        if dicts:
            batch["nodes"] = {path: node for path, node in node_params(dicts).items()
                              if node["param_text"]}
            batch["audit"] = self._new_audit()
            batch["images"] = self._new_images(dicts, time)
        self.feed.publish(batch)

    def _finish(self, record: RunRecord) -> None:
        data = record.to_dict()
        data["finished"] = True
        data["run"] = {"tree_name": self.feed.title}
        audit, images = self._new_audit(), self._new_images([], None)
        if audit or images:
            self.feed.publish({"tick": record.ticks, "t": None, "events": [], "audit": audit,
                               "images": images})
        self.feed.finish(data)

    def _new_audit(self) -> list[dict[str, Any]]:
        path = self.feed.folder / AUDIT_FILE
        try:
            size = path.stat().st_size
        except OSError:
            return []
        if size == self._audit_size:
            return []
        self._audit_size = size
        lines = read_audit(path)
        new = lines[self._audit_lines:]
        self._audit_lines = len(lines)
        return new

    def _new_images(self, events: list[dict[str, Any]], time: float | None) -> list[dict[str, Any]]:
        folder = self.feed.folder
        names = [str(p.relative_to(folder)) for p in sorted(folder.glob("images/*.png"))]
        names += [str(p.relative_to(folder)) for p in sorted(folder.glob("clearance_*.png"))]
        new = [n for n in names if n not in self._image_names]
        if not new:
            return []
        self._image_names.update(new)
        t_start = self._t_start if self._t_start is not None else 0.0
        t_end = time if time is not None else max(self._tick_time.values(), default=t_start)
        return image_entries(new, [*self.feed.events, *events], t_start, t_end)
