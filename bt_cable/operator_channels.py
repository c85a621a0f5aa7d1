"""Operator channels: a terminal prompt, an audit-log wrapper and the `--operator` parser."""

from __future__ import annotations

import json
import queue
import sys
import threading
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

import yaml

from bt_cable.errors import ConfigurationError
from bt_cable.operator import (
    AutoOperator,
    Decision,
    Operator,
    OperatorAnswer,
    OperatorError,
    PendingDecision,
    ScriptedOperator,
)
from bt_cable.robots.interface import Clock

#: The `--operator` choices, as shown in messages.
OPERATOR_CHOICES = ("terminal", "auto-abort", "auto-retry", "auto-continue", "script:FILE")
AUDIT_FILE = "operator_audit.jsonl"
_NO_ANSWER = ("none", "null", "~", "-")


class TerminalOperator(Operator):
    """Asks on a terminal; a background thread reads the answers, so ticking never blocks.

    Questions are asked one at a time, oldest first. An answer is an option's name or
    its first letter (case-insensitive); anything else re-prompts. Lines typed while no
    question is open are discarded (no confirming a motion before it was shown).

    Args:
        stream_in: Where answers are read from (a line each).
        stream_out: Where questions and acknowledgements are written.
        clock: The backend clock, for the leaf's timeout; None: never times out here
            (the asking leaf still applies its own timeout and default).
        default: Decision taken when `timeout` passes on `clock` without an answer;
            None: the question is withdrawn and the leaf takes its own default.
        user: Who answers, as written in the answer and the audit log.
    """

    channel = "terminal"

    def __init__(self, stream_in: TextIO, stream_out: TextIO, clock: Clock | None = None, *,
                 default: str | Decision | None = None, user: str = "terminal") -> None:
        self.stream_in = stream_in
        self.stream_out = stream_out
        self.clock = clock
        self.default = None if default is None else Decision.parse(default)
        self.user = user
        self._lines: queue.Queue[str | None] = queue.Queue()
        self._open: list[_TerminalPending] = []
        self._lock = threading.RLock()
        self._reader: threading.Thread | None = None
        self._eof = False

    def request(self, question: str, options: Sequence[Decision],
                timeout: float) -> PendingDecision:
        if not options:
            raise OperatorError(f"no options to choose from for {question!r}")
        self._start_reader()
        with self._lock:
            self.pump()  # earlier answers go to earlier questions; the rest is discarded
            pending = _TerminalPending(self, question, options, timeout, self._now())
            self._open.append(pending)
            if len(self._open) == 1:
                self._prompt(pending)
        return pending

    def pump(self) -> None:
        """Apply the lines read so far and expire timed-out questions (never blocks)."""
        with self._lock:
            self._expire()
            while True:
                try:
                    line = self._lines.get_nowait()
                except queue.Empty:
                    break
                if line is None:
                    self._eof = True
                    self._write("(operator input closed; open questions will time out)")
                    break
                if not self._open:
                    continue
                head = self._open[0]
                decision = parse_answer(line, head.options)
                if decision is None:
                    self._write(f"not an answer: {line.strip()!r}; type one of "
                                f"{_option_keys(head.options)}")
                    self._prompt(head)
                    continue
                head.resolve(OperatorAnswer(decision, operator=self.user))
                self._close(head, f"-> {decision.value}")

    # -- internals ------------------------------------------------------------------------
    def _now(self) -> float | None:
        return None if self.clock is None else float(self.clock.now())

    def _start_reader(self) -> None:
        if self._reader is None:
            self._reader = threading.Thread(target=self._read, name="operator-terminal",
                                            daemon=True)
            self._reader.start()

    def _read(self) -> None:
        try:
            for line in iter(self.stream_in.readline, ""):
                self._lines.put(line)
        except (OSError, ValueError):  # closed under us
            pass
        self._lines.put(None)

    def _expire(self) -> None:
        now = self._now()
        if now is None:
            return
        for pending in list(self._open):
            if now - pending.asked_at < pending.timeout:
                continue
            if self.default is not None and self.default in pending.options:
                pending.resolve(OperatorAnswer(self.default, operator=self.user,
                                               note="no answer in time", timed_out=True))
                self._close(pending, f"no answer within {pending.timeout:g} s; "
                                     f"default {self.default.value}")
            else:
                pending.expired = True
                self._close(pending, f"no answer within {pending.timeout:g} s; "
                                     "question withdrawn")

    def _close(self, pending: _TerminalPending, message: str) -> None:
        """Take `pending` off the queue, say why, and show the next question."""
        with self._lock:
            if pending not in self._open:
                return
            was_head = self._open[0] is pending
            self._open.remove(pending)
            self._write(message)
            if was_head and self._open:
                self._prompt(self._open[0])

    def _prompt(self, pending: _TerminalPending) -> None:
        wait = f", within {pending.timeout:g} s" if self.clock is not None else ""
        self._write(f"[operator] {pending.question}\n  answer {_option_keys(pending.options)}"
                    f"{wait}\n> ", newline=False)

    def _write(self, text: str, *, newline: bool = True) -> None:
        try:
            self.stream_out.write(text + ("\n" if newline else ""))
            self.stream_out.flush()
        except (OSError, ValueError):
            pass


class _TerminalPending(PendingDecision):
    """A question on the terminal; polling it applies what the operator typed."""

    def __init__(self, owner: TerminalOperator, question: str, options: Sequence[Decision],
                 timeout: float, asked_at: float | None) -> None:
        super().__init__(question, options)
        self._owner = owner
        self.timeout = float(timeout)
        self.asked_at = 0.0 if asked_at is None else asked_at
        self.expired = False

    def poll(self) -> OperatorAnswer | None:
        self._owner.pump()
        return super().poll()

    def cancel(self) -> None:
        super().cancel()
        self._owner._close(self, "(question withdrawn by the tree)")


def parse_answer(text: str, options: Sequence[Decision]) -> Decision | None:
    """The option named by `text` (full name or first letter, any case), else None."""
    word = text.strip().lower()
    if not word:
        return None
    for option in options:
        if word in (option.value, option.value[0]):
            return option
    return None


def _option_keys(options: Sequence[Decision]) -> str:
    return ", ".join(f"{o.value} ({o.value[0]})" for o in options)


class AuditedOperator(Operator):
    """Wraps any channel and appends every request and decision to a JSON-lines file.

    Lines (one flushed write each): `{"event": "request", "id", "time", "wall_time",
    "node", "channel", "question", "options", "timeout"}` and, once per request,
    `{"event": "decision", "id", "time", "wall_time", "node", "channel", "question",
    "options", "answer", "operator", "note", "timed_out", "waited"}`; `answer` is null
    when the question was withdrawn (timed out, interrupted, run ended) or the channel
    failed (`error`). `time` is the backend clock [s] (null without a clock), `wall_time`
    UTC ISO 8601. A decision is logged when the tree first sees it (poll).

    Args:
        inner: The channel that answers.
        path: The audit file (appended to; parent folders created).
        clock: The backend clock.
    """

    def __init__(self, inner: Operator, path: Path, clock: Clock | None = None) -> None:
        self.inner = inner
        self.channel = inner.channel
        self.path = Path(path)
        self.clock = clock
        self._lock = threading.Lock()
        self._next_id = 1
        self._open: list[_AuditedPending] = []
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._file: TextIO | None = open(self.path, "a", encoding="utf-8")  # noqa: SIM115
        except OSError as exc:
            raise ConfigurationError(f"cannot open the operator audit log {self.path}: {exc}") \
                from None

    def request(self, question: str, options: Sequence[Decision],
                timeout: float) -> PendingDecision:
        return self.ask(question, options, timeout)

    def ask(self, question: str, options: Sequence[Decision], timeout: float, *,
            node: str = "") -> PendingDecision:
        with self._lock:
            request_id = self._next_id
            self._next_id += 1
        base = {"id": request_id, "node": node, "channel": self.channel, "question": question,
                "options": [o.value for o in options]}
        asked_at = self._now()
        self._write({"event": "request", **self._times(), **base, "timeout": float(timeout)})
        try:
            inner = self.inner.ask(question, options, timeout, node=node)
        except Exception as exc:
            self._write({"event": "decision", **self._times(), **base, "answer": None,
                         "operator": None, "note": "", "timed_out": False, "waited": 0.0,
                         "error": f"{type(exc).__name__}: {exc}"})
            raise
        pending = _AuditedPending(self, inner, base, float(timeout), asked_at)
        with self._lock:
            self._open.append(pending)
        return pending

    def close(self) -> None:
        """Log questions still open as withdrawn ("run ended"), then close the file."""
        with self._lock:
            still_open = list(self._open)
        for pending in still_open:
            pending.log(pending.inner.poll(), note="run ended before a decision")
        with self._lock:
            if self._file is not None:
                self._file.close()
                self._file = None

    # -- internals ------------------------------------------------------------------------
    def _now(self) -> float | None:
        return None if self.clock is None else float(self.clock.now())

    def _times(self) -> dict[str, Any]:
        return {"time": self._now(), "wall_time": datetime.now(UTC).isoformat()}

    def _write(self, record: dict[str, Any]) -> None:
        line = json.dumps(record) + "\n"
        with self._lock:
            if self._file is None:
                return
            self._file.write(line)
            self._file.flush()

    def _logged(self, pending: _AuditedPending) -> None:
        with self._lock:
            if pending in self._open:
                self._open.remove(pending)


class _AuditedPending(PendingDecision):
    """Forwards to the channel's PendingDecision and logs its outcome once."""

    def __init__(self, owner: AuditedOperator, inner: PendingDecision, base: dict[str, Any],
                 timeout: float, asked_at: float | None) -> None:
        super().__init__(inner.question, inner.options)
        self._owner = owner
        self.inner = inner
        self._base = base
        self._timeout = timeout
        self._asked_at = asked_at
        self._done = False

    def resolve(self, answer: OperatorAnswer) -> None:
        self.inner.resolve(answer)

    def poll(self) -> OperatorAnswer | None:
        answer = self.inner.poll()
        if answer is not None:
            self.log(answer)
        return answer

    def cancel(self) -> None:
        self.inner.cancel()
        self.log(self.inner.poll(), note="question withdrawn")

    @property
    def cancelled(self) -> bool:
        return self.inner.cancelled

    def log(self, answer: OperatorAnswer | None, note: str = "") -> None:
        """Write the decision line (only the first call writes)."""
        if self._done:
            return
        self._done = True
        now = self._owner._now()
        waited = (now - self._asked_at) if now is not None and self._asked_at is not None \
            else None
        if answer is None:
            timed_out = waited is not None and waited >= self._timeout - 1e-9
            record = {"answer": None, "operator": None, "note": note, "timed_out": timed_out}
        else:
            record = {"answer": answer.decision.value, "operator": answer.operator,
                      "note": answer.note, "timed_out": answer.timed_out}
        self._owner._write({"event": "decision", **self._owner._times(), **self._base,
                            **record, "waited": waited})
        self._owner._logged(self)


def default_operator_spec(stdin: TextIO | None = None) -> tuple[str, str]:
    """The `--operator` used when none is given, and a note saying why.

    `terminal` when stdin is a TTY; otherwise `auto-abort` (batch runs must not hang).
    """
    stream = sys.stdin if stdin is None else stdin
    try:
        interactive = bool(stream.isatty())
    except (AttributeError, ValueError, OSError):
        interactive = False
    if interactive:
        return "terminal", ""
    return "auto-abort", ("stdin is not a terminal: operator questions are answered "
                          "'abort' (choose with --operator)")


def make_operator(spec: str, *, clock: Clock | None = None, stdin: TextIO | None = None,
                  stdout: TextIO | None = None) -> Operator:
    """The operator channel named by a `--operator` value.

    Args:
        spec: `terminal`, `auto-abort`, `auto-retry`, `auto-continue` or `script:FILE`
            (FILE: a YAML list of answers in order, or plain words one per line; `none`
            for a question left unanswered).
        clock: The backend clock (terminal timeouts).
        stdin: Terminal input (default sys.stdin).
        stdout: Terminal output (default sys.stdout).

    Raises:
        ConfigurationError: Unknown channel, or a script that cannot be read or parsed.
    """
    text = spec.strip()
    if text.startswith("script:"):
        file = text[len("script:"):].strip()
        if not file:
            raise ConfigurationError("--operator script: needs a file, e.g. script:answers.yaml")
        return ScriptedOperator(load_script(Path(file)))
    if text.startswith("auto-"):
        try:
            return AutoOperator(text[len("auto-"):])
        except OperatorError:
            pass
    elif text == "terminal":
        return TerminalOperator(sys.stdin if stdin is None else stdin,
                                sys.stdout if stdout is None else stdout, clock)
    raise ConfigurationError(f"unknown operator {spec!r}; expected one of "
                             f"{', '.join(OPERATOR_CHOICES)}")


def load_script(path: Path) -> list[Decision | None]:
    """The answers of a `script:FILE` operator; ConfigurationError naming the bad entry."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigurationError(f"cannot read the operator script {path}: {exc}") from None
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ConfigurationError(f"operator script {path} is not valid YAML: {exc}") from None
    if isinstance(data, str):
        data = data.split()
    if not isinstance(data, list) or not data:
        raise ConfigurationError(
            f"operator script {path}: expected a list of answers (abort, retry, continue "
            f"or none), one per question; got {type(data).__name__ if data else 'nothing'}")
    answers: list[Decision | None] = []
    for number, entry in enumerate(data, start=1):
        if entry is None or (isinstance(entry, str) and entry.strip().lower() in _NO_ANSWER):
            answers.append(None)
            continue
        try:
            answers.append(Decision.parse(str(entry).strip().lower()))
        except OperatorError:
            raise ConfigurationError(
                f"operator script {path}, answer {number}: {entry!r} is not one of "
                "abort, retry, continue, none") from None
    return answers
