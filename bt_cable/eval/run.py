"""Running a sweep into a run folder: lock, resume, execute, commit each trial at once."""

from __future__ import annotations

import fcntl
import json
import os
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TextIO

from bt_cable.errors import ConfigurationError
from bt_cable.eval.executors import Executor
from bt_cable.eval.progress import Progress
from bt_cable.eval.record import TrialRecord
from bt_cable.eval.store import STORE_FILE, ResultStore
from bt_cable.eval.sweep import RUNS_DIR, Sweep

LOCK_FILE = "eval.lock"


@dataclass(frozen=True)
class SweepSummary:
    """What one `run_sweep` call did.

    Attributes:
        total: Trials of the sweep.
        skipped: Trials already in the store, not run again.
        ran: Trials run and committed now.
        errors: Of those, trials recorded with outcome "error".
        wall_s: Wall time of the call [s].
    """

    total: int
    skipped: int
    ran: int
    errors: int
    wall_s: float


@contextmanager
def run_lock(folder: Path) -> Iterator[None]:
    """Hold the run folder's lock: one `bt-eval run` writes to a store at a time.

    Raises:
        ConfigurationError: If another process holds it.
    """
    if folder.exists() and not folder.is_dir():
        raise ConfigurationError(f"--out {folder} is a file, not a run folder; name a folder "
                                 "(it is created if missing)")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        fd = os.open(folder / LOCK_FILE, os.O_RDWR | os.O_CREAT, 0o644)
    except OSError as exc:
        raise ConfigurationError(f"cannot write to the run folder {folder}: "
                                 f"{exc.strerror or exc}") from exc
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise ConfigurationError(
                f"another bt-eval run is writing to {folder} (lock {LOCK_FILE})") from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode())
        yield
    finally:
        os.close(fd)


def run_sweep(sweep: Sweep, folder: Path, executor: Executor, *,
              stream: TextIO | None = None, progress_every: int | None = None,
              retry_errors: bool = False, tty: bool | None = None,
              keep_runs: bool = False) -> SweepSummary:
    """Run the trials of `sweep` that `folder`'s store does not hold yet.

    Each record is committed by this process the moment its worker reports it; a sweep
    killed at any point and run again continues where it stopped.

    Args:
        sweep: The sweep.
        folder: Run folder (its store is `folder/eval.sqlite`).
        executor: Where the trials run.
        stream: Progress output (default stderr).
        progress_every: Trials between progress lines when not a terminal.
        retry_errors: Delete the sweep's "error" trials first, so that they run again.
        tty: Force the progress display's terminal mode.
        keep_runs: Let each trial write a run folder under `folder/trials/` (replayable
            with bt-view; the report links them).

    Raises:
        ConfigurationError: The folder is locked, or holds this sweep with other settings.
    """
    stream = stream if stream is not None else sys.stderr
    started = time.monotonic()
    with run_lock(folder), ResultStore(folder / STORE_FILE) as store:
        store.register_sweep(sweep.name, sweep.identity(), describe_sweep(sweep))
        if retry_errors:
            removed = store.delete_outcome(sweep.name, "error")
            if removed:
                print(f"bt-eval: {removed} error trial(s) will run again", file=stream)
        keys = sweep.keys()
        wanted = set(keys)
        previous = [r for r in store.records(sweep.name) if r.key in wanted]
        groups = sweep.groups(skip={r.key for r in previous})
        if keep_runs:
            runs_dir = str((folder / RUNS_DIR).resolve())
            groups = [replace(g, runs_dir=runs_dir) for g in groups]
        todo = sum(len(g.trees) for g in groups)
        print(f"bt-eval: sweep {sweep.name}: {len(keys)} trials in "
              f"{len({(k.port_state, k.env_class, k.preset, k.seed) for k in keys})} scenes, "
              f"{len(previous)} already recorded, {todo} to run on {executor.description}",
              file=stream, flush=True)
        progress = Progress(len(keys), stream, previous, every=progress_every, tty=tty)
        counts = {"ran": 0, "errors": 0}

        def emit(record: TrialRecord) -> None:
            if store.add(record):
                counts["ran"] += 1
                counts["errors"] += record.outcome == "error"
                progress.update(record)

        try:
            executor.run(groups, emit)
        finally:
            progress.close()
    return SweepSummary(total=len(keys), skipped=len(previous), ran=counts["ran"],
                        errors=counts["errors"], wall_s=time.monotonic() - started)


def describe_sweep(sweep: Sweep) -> dict[str, object]:
    """A JSON-ready description of the sweep (axes, trees, settings)."""
    data = {
        "name": sweep.name, "port_states": list(sweep.port_states),
        "env_classes": list(sweep.env_classes), "seeds": list(sweep.seeds),
        "presets": list(sweep.presets), "settings": sweep.settings.to_dict(),
        "trees": [{"name": t.name, "policy": t.policy, "file": t.file,
                   "overrides": dict(t.overrides), "port_states": list(t.port_states),
                   "sha": t.sha} for t in sweep.trees],
    }
    return dict(json.loads(json.dumps(data)))
