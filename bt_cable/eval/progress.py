"""Progress of a sweep on stderr: done/total, ETA, and running clearance rates per policy."""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from typing import TextIO

from bt_cable.eval.record import TrialRecord

_BAR = 24


def format_duration(seconds: float) -> str:
    """H:MM:SS (or M:SS under an hour)."""
    seconds = max(0, round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m}:{s:02d}"


class Progress:
    """A progress display for a sweep.

    On a terminal it redraws one line (bar, counts, elapsed, ETA, rates); otherwise it
    prints a plain line every `every` trials and when the sweep ends.

    Args:
        total: Trials of the sweep, finished ones included.
        stream: Where to write (stderr).
        previous: Records already in the store (they count as done, and in the rates).
        every: Trials between plain lines when not a terminal (default: total / 20).
        tty: Force terminal mode on or off (default: `stream.isatty()`).
        clock: Monotonic clock [s].
    """

    def __init__(self, total: int, stream: TextIO, previous: Iterable[TrialRecord] = (),
                 every: int | None = None, tty: bool | None = None,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.total = total
        self.stream = stream
        self.clock = clock
        self.tty = stream.isatty() if tty is None else tty
        self.every = every if every is not None else max(1, total // 20)
        self.start = clock()
        self.skipped = 0
        self.new = 0
        self.errors = 0
        self.cleared: dict[str, list[int]] = {}
        for record in previous:
            self.skipped += 1
            self._count(record)

    @property
    def done(self) -> int:
        return self.skipped + self.new

    def _count(self, record: TrialRecord) -> None:
        counts = self.cleared.setdefault(record.policy, [0, 0])
        if record.measured:
            counts[0] += int(bool(record.cleared))
            counts[1] += 1
        if record.outcome == "error":
            self.errors += 1

    def update(self, record: TrialRecord) -> None:
        """Count a newly finished trial and redraw or print."""
        self.new += 1
        self._count(record)
        if self.tty:
            self.stream.write("\r\x1b[K" + self.line(bar=True))
            self.stream.flush()
        elif self.new % self.every == 0 or self.done == self.total:
            print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        """End the display (a newline after the terminal line)."""
        if self.tty and self.new:
            self.stream.write("\n")
            self.stream.flush()

    def eta(self) -> float | None:
        """Seconds left at this run's pace, or None before the first new trial."""
        if not self.new:
            return None
        return (self.clock() - self.start) / self.new * (self.total - self.done)

    def line(self, bar: bool = False) -> str:
        """The progress line."""
        share = self.done / self.total if self.total else 1.0
        head = ""
        if bar:
            filled = round(share * _BAR)
            head = "[" + "#" * filled + "." * (_BAR - filled) + "] "
        eta = self.eta()
        parts = [f"{head}{self.done}/{self.total} ({share:.0%})",
                 f"elapsed {format_duration(self.clock() - self.start)}",
                 f"ETA {format_duration(eta) if eta is not None else '?'}"]
        if self.errors:
            parts.append(f"{self.errors} error{'s' if self.errors > 1 else ''}")
        rates = [f"{p} {k}/{n} {k / n:.0%}" if n else f"{p} -"
                 for p, (k, n) in sorted(self.cleared.items())]
        return "bt-eval: " + "  ".join(parts) + ("  | cleared: " + ", ".join(rates)
                                                 if rates else "")
