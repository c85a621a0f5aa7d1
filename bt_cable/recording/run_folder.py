"""The run folder: record.json, the tick log, snapshots and camera images of one run.

Layout::

    record.json            run record + tree, parameters, seed, backend options
    ticks.jsonl            one JSON line per node status change, flushed every tick
    snapshot_final.svg     the tree at the end, coloured by status
    snapshot_final.txt     the same as text
    snapshots/NNNN.svg     after every tick in which a leaf changed (--snapshots every-change)
    images/NNNN-<leaf>-*.png  camera frames and masks kept by IsPortClear-like leaves

Files other than the tick log are written to a temporary name and renamed, so a crash
never leaves one half-written; record.json is written at the start (outcome "running")
and again at the end, whatever the outcome.
"""

from __future__ import annotations

import json
import logging
import os
import re
from collections.abc import Mapping, Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import TYPE_CHECKING, Any

from bt_cable.errors import ConfigurationError
from bt_cable.recording.render_svg import render_svg
from bt_cable.recording.render_text import render_text
from bt_cable.recording.snapshot import Snapshot, TickTracker
from bt_cable.recording.tick_log import TickEvent, TickLogWriter, jsonable

if TYPE_CHECKING:
    from bt_cable.recording.run_record import RunRecord

log = logging.getLogger(__name__)
SNAPSHOT_MODES = ("every-change", "end", "none")
RECORD_FORMAT = 1


def write_atomic(path: Path, data: str | bytes, *, durable: bool = False) -> None:
    """Write `data` to a temporary file beside `path`, then rename it over `path`.

    Args:
        path: Destination.
        data: Text (written as UTF-8) or bytes.
        durable: fsync before renaming (survives a power cut, costs milliseconds).
    """
    path = Path(path)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    raw = data if isinstance(data, bytes) else data.encode("utf-8")
    with open(tmp, "wb") as file:
        file.write(raw)
        if durable:
            file.flush()
            os.fsync(file.fileno())
    os.replace(tmp, path)


class RunFolder:
    """A Recorder that writes one run's folder.

    Args:
        path: The folder; created if missing. It must not already hold a run.
        snapshots: "every-change", "end" (final snapshot only) or "none".
        metadata: Tree file, parameters, seed, backend options...: stored in record.json
            under "run".
        title: Caption of the rendered snapshots.

    Raises:
        ConfigurationError: Unknown snapshot mode, or the folder already holds a run.
    """

    def __init__(self, path: Path, *, snapshots: str = "end",
                 metadata: Mapping[str, Any] | None = None, title: str = "") -> None:
        if snapshots not in SNAPSHOT_MODES:
            raise ConfigurationError(
                f"snapshots must be one of {', '.join(SNAPSHOT_MODES)}; got {snapshots!r}"
            )
        self.path = Path(path)
        if (self.path / "record.json").exists():
            raise ConfigurationError(
                f"{self.path} already holds a run (record.json); choose another output folder"
            )
        if self.path.exists() and not self.path.is_dir():
            raise ConfigurationError(f"{self.path} exists and is not a folder")
        self.path.mkdir(parents=True, exist_ok=True)
        self.snapshots = snapshots
        self.metadata: dict[str, Any] = dict(metadata or {})
        self.title = title
        self.created_utc = datetime.now(UTC).isoformat(timespec="seconds")
        self.record_path = self.path / "record.json"
        self.ticks_path = self.path / "ticks.jsonl"
        self.svg_path = self.path / "snapshot_final.svg"
        self.text_path = self.path / "snapshot_final.txt"
        self.snapshot_paths: list[Path] = []
        self.image_paths: list[Path] = []
        self._tracker: TickTracker | None = None
        self._log: TickLogWriter | None = None
        self._saved_frames: dict[str, int] = {}
        self.problems: list[str] = []
        self.final_snapshot: Snapshot | None = None

    # -- Recorder ---------------------------------------------------------------------
    def start(self, tracker: TickTracker) -> None:
        """Open the tick log and write a provisional record.json."""
        self._tracker = tracker
        self._log = TickLogWriter(self.ticks_path)
        self._write_record(None)
        log.debug("recording to %s (snapshots: %s)", self.path, self.snapshots)

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        """Append the tick's events; save snapshots and camera images as configured."""
        if not events:
            return
        if self._log is not None:
            self._log.write(events)
        tracker = self._tracker
        if tracker is None:
            return
        leaf_changed = False
        for event in events:
            info = tracker.index.by_path.get(event.path)
            if info is None or not info.is_leaf:
                continue
            leaf_changed = True
            if event.new in ("SUCCESS", "FAILURE") and event.old != event.new:
                self._save_images(tick, event.path, info.name, info.behaviour)
        if leaf_changed and self.snapshots == "every-change":
            target = self.path / "snapshots" / f"{len(self.snapshot_paths) + 1:04d}.svg"
            target.parent.mkdir(exist_ok=True)
            title = f"{self.title} (tick {tick})" if self.title else f"tick {tick}"
            write_atomic(target, render_svg(tracker.snapshot(title)))
            self.snapshot_paths.append(target)
            log.debug("snapshot of tick %d: %s", tick, target)

    def finish(self, record: RunRecord) -> None:
        """Write the final snapshot and record.json; close the tick log."""
        if self._log is not None:
            self._log.close()
        if self._tracker is not None and self.snapshots != "none":
            title = f"{self.title}: {record.outcome}" if self.title else record.outcome
            snapshot = self._tracker.snapshot(title)
            self.final_snapshot = snapshot
            write_atomic(self.svg_path, render_svg(snapshot))
            write_atomic(self.text_path, render_text(snapshot))
        self._write_record(record)
        log.info("recorded the run in %s: %s", self.path, ", ".join(
            f"{key} {value}" for key, value in self.files().items() if isinstance(value, str)))

    # -- helpers ----------------------------------------------------------------------
    def files(self) -> dict[str, Any]:
        """Files of the run, relative to the folder."""
        files: dict[str, Any] = {"ticks": self.ticks_path.name}
        if self.svg_path.exists():
            files["snapshot_svg"] = self.svg_path.name
            files["snapshot_text"] = self.text_path.name
        if self.snapshot_paths:
            files["snapshots"] = [str(p.relative_to(self.path)) for p in self.snapshot_paths]
        if self.image_paths:
            files["images"] = [str(p.relative_to(self.path)) for p in self.image_paths]
        return files

    def _write_record(self, record: RunRecord | None) -> None:
        data: dict[str, Any] = {
            "format": RECORD_FORMAT,
            "finished": record is not None,
            "created_utc": self.created_utc,
            "run": jsonable(self.metadata),
        }
        if record is None:
            data["outcome"] = "running"
        else:
            data.update(record.to_dict())
            data["finished_utc"] = datetime.now(UTC).isoformat(timespec="seconds")
        data["files"] = self.files()
        if self.problems:
            data["recording_problems"] = list(self.problems)
        write_atomic(self.record_path, json.dumps(data, indent=2) + "\n",
                     durable=True)

    def _save_images(self, tick: int, path: str, name: str, behaviour: Any) -> None:
        frame = getattr(behaviour, "last_frame", None)
        if frame is None or self._saved_frames.get(path) == id(frame):
            return
        self._saved_frames[path] = id(frame)
        try:
            # here: opencv is heavy: loaded only when an image is written
            import cv2
            import numpy as np
        except ImportError as exc:  # pragma: no cover - opencv is a dependency
            self.problems.append(f"images not saved: {exc}")
            return
        stem = f"{tick:04d}-{_slug(name)}"
        images: dict[str, Any] = {"rgb": None, "cable_mask": None, "ignore_mask": None,
                                  "region_mask": None}
        rgb = getattr(frame, "rgb", None)
        if rgb is not None:
            images["rgb"] = cv2.cvtColor(np.ascontiguousarray(rgb, dtype=np.uint8),
                                         cv2.COLOR_RGB2BGR)
        for key, source in (("cable_mask", getattr(frame, "cable_mask", None)),
                            ("ignore_mask", getattr(frame, "ignore_mask", None)),
                            ("region_mask", getattr(behaviour, "last_region_mask", None))):
            if source is not None:
                images[key] = (np.asarray(source, dtype=bool).astype(np.uint8) * 255)
        folder = self.path / "images"
        folder.mkdir(exist_ok=True)
        for key, image in images.items():
            if image is None:
                continue
            ok, encoded = cv2.imencode(".png", image)
            if not ok:
                self.problems.append(f"could not encode {key} of {path} at tick {tick}")
                continue
            target = folder / f"{stem}-{key}.png"
            write_atomic(target, encoded.tobytes())
            self.image_paths.append(target)


def _slug(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_") or "node"
