"""The tick log: one JSON line per status change of a node, flushed every tick."""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from bt_cable.errors import BtCableError


@dataclass(slots=True)
class TickEvent:
    """A node changed status (or finished an activation) during a tick.

    Attributes:
        tick: Tick number, from 0.
        time: Backend clock time of the tick [s].
        path: Tree path of the node.
        node_type: Tree-language type of the node.
        old: Status before ("INVALID", "RUNNING", "SUCCESS", "FAILURE").
        new: Status after.
        feedback: The node's feedback message.
        interrupted: True when a parent (Timeout, Parallel, ...) stopped the node while
            it was running; `new` is then "INVALID".
        reason: For bt_cable leaves that finished, the outcome's reason.
        evidence: For bt_cable leaves that finished, the outcome's evidence [SI].
        measurements: For bt_cable leaves, the measured values so far [SI].
        params: For bt_cable leaves, the effective parameters [SI].
        inputs: Parameters the leaf read from another leaf's output, by parameter name:
            {"from": "clutter.across", "value": ..., "writer": type, "writer_path", "t"}.
        outputs: For a leaf that succeeded, the outputs it wrote [SI].
    """

    tick: int
    time: float
    path: str
    node_type: str
    old: str
    new: str
    feedback: str = ""
    interrupted: bool = False
    reason: str | None = None
    evidence: dict[str, float] = field(default_factory=dict)
    measurements: dict[str, float] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    inputs: dict[str, dict[str, Any]] = field(default_factory=dict)
    outputs: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping; empty optional fields are left out."""
        data: dict[str, Any] = {
            "tick": self.tick, "t": round(self.time, 6), "path": self.path,
            "type": self.node_type, "old": self.old, "new": self.new,
        }
        if self.feedback:
            data["feedback"] = self.feedback
        if self.interrupted:
            data["interrupted"] = True
        if self.reason is not None:
            data["reason"] = self.reason
        if self.evidence:
            data["evidence"] = _jsonable(self.evidence)
        if self.measurements:
            data["measurements"] = _jsonable(self.measurements)
        if self.params:
            data["params"] = _jsonable(self.params)
        if self.inputs:
            data["inputs"] = _jsonable(self.inputs)
        if self.outputs:
            data["outputs"] = _jsonable(self.outputs)
        return data

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TickEvent:
        """Inverse of `to_dict`."""
        return cls(
            tick=int(data["tick"]), time=float(data["t"]), path=str(data["path"]),
            node_type=str(data.get("type", "")), old=str(data["old"]), new=str(data["new"]),
            feedback=str(data.get("feedback", "")), interrupted=bool(data.get("interrupted")),
            reason=data.get("reason"), evidence=dict(data.get("evidence", {})),
            measurements=dict(data.get("measurements", {})), params=dict(data.get("params", {})),
            inputs=dict(data.get("inputs", {})), outputs=dict(data.get("outputs", {})),
        )


def _jsonable(value: Any) -> Any:
    """Convert numpy scalars, tuples and non-finite floats into plain JSON values."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    if isinstance(value, bool) or value is None or isinstance(value, str | int):
        return value
    if isinstance(value, float):
        return value if math.isfinite(value) else str(value)
    item = getattr(value, "item", None)  # numpy scalar
    if callable(item):
        try:
            return _jsonable(item())
        except (TypeError, ValueError):
            pass
    return str(value)


jsonable = _jsonable


class TickLogWriter:
    """Appends tick events to a JSON-lines file and flushes after every tick."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._file: IO[str] | None = self.path.open("w", encoding="utf-8")
        self.lines = 0

    def write(self, events: Iterable[TickEvent]) -> None:
        """Write the events of one tick and flush them to the OS."""
        if self._file is None:
            raise BtCableError(f"tick log {self.path} is closed")
        wrote = False
        for event in events:
            self._file.write(json.dumps(event.to_dict(), separators=(",", ":")))
            self._file.write("\n")
            self.lines += 1
            wrote = True
        if wrote:
            self._file.flush()

    def close(self) -> None:
        """Flush and close; safe to call twice."""
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> TickLogWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def read_tick_log(path: Path) -> Iterator[TickEvent]:
    """Read a tick log back; raises BtCableError naming the first bad line."""
    with Path(path).open(encoding="utf-8") as file:
        for number, line in enumerate(file, start=1):
            if not line.strip():
                continue
            try:
                yield TickEvent.from_dict(json.loads(line))
            except (ValueError, KeyError, TypeError) as exc:
                raise BtCableError(f"{path}:{number}: not a tick event ({exc})") from exc
