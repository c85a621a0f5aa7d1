"""Executors: where scene groups run (in process, a local process pool, a Ray cluster).

Every executor streams each trial's record back to the parent as soon as the trial ends
(`emit`), so the parent commits it at once. Workers never touch the store. When a worker
dies in the middle of a group (a crash in native code, an out-of-memory kill), the trial
it was running is recorded as an error and the rest of the group runs elsewhere.
"""

from __future__ import annotations

import abc
import contextlib
import multiprocessing as mp
import multiprocessing.connection as mpc
import os
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from bt_cable.errors import ConfigurationError
from bt_cable.eval.record import TrialRecord
from bt_cable.eval.sweep import SceneGroup
from bt_cable.eval.worker import error_record, run_scene_group

Emit = Callable[[TrialRecord], None]
EXECUTORS = ("local", "ray", "serial")
START_METHODS = ("spawn", "forkserver")

WORKER_THREAD_ENV: dict[str, str] = {
    "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
    "LP_NUM_THREADS": "1"}
"""Environment of a pool worker: one thread per library. A worker is one trial on one
core; OpenBLAS and OpenMP would otherwise start a thread per core in every worker, and
Mesa's llvmpipe (the EGL renderer) one per core for every render, so that N workers on N
cores compete with N x N threads. A variable already set in the parent is kept."""


@contextlib.contextmanager
def _worker_environment() -> Iterator[None]:
    """Set `WORKER_THREAD_ENV` (where unset) while a worker process is started."""
    added = [k for k in WORKER_THREAD_ENV if k not in os.environ]
    os.environ.update({k: WORKER_THREAD_ENV[k] for k in added})
    try:
        yield
    finally:
        for k in added:
            os.environ.pop(k, None)


class Executor(abc.ABC):
    """Runs scene groups and hands every record to `emit` in the calling process."""

    @abc.abstractmethod
    def run(self, groups: Sequence[SceneGroup], emit: Emit) -> None:
        """Run the groups; return when each of their trials has been emitted once."""

    @property
    def description(self) -> str:
        return type(self).__name__


class SerialExecutor(Executor):
    """Runs the groups one after the other in this process (debugging, tests)."""

    def run(self, groups: Sequence[SceneGroup], emit: Emit) -> None:
        for group in groups:
            for record in run_scene_group(group):
                emit(record)

    @property
    def description(self) -> str:
        return "serial (in process)"


def _worker_main(conn: mpc.Connection) -> None:
    """A pool worker: receive a group, send each record, then "done"; None ends it."""
    while True:
        try:
            group = conn.recv()
        except (EOFError, OSError):
            return
        if group is None:
            return
        try:
            for record in run_scene_group(group):
                conn.send(("record", record))
            conn.send(("done", None))
        except (BrokenPipeError, EOFError, OSError):  # the parent is gone
            return


@dataclass
class _PoolWorker:
    process: Any
    conn: mpc.Connection
    group: SceneGroup | None = None
    received: int = 0


class LocalPoolExecutor(Executor):
    """A pool of worker processes on this machine, one scene group per task.

    Workers are started with the "spawn" (default) or "forkserver" method: MuJoCo and
    EGL contexts do not survive fork. Each worker talks to the parent over its own pipe,
    so a worker that dies cannot corrupt a shared queue; the parent watches each
    process and, when one dies, records its running trial as an error, starts a new
    worker and requeues the rest of its group.

    Args:
        jobs: Worker processes (default: every core).
        start_method: "spawn" or "forkserver".
    """

    def __init__(self, jobs: int | None = None, start_method: str = "spawn") -> None:
        if start_method not in START_METHODS:
            raise ConfigurationError(
                f"start method must be one of {', '.join(START_METHODS)}, got {start_method!r}")
        if jobs is not None and jobs < 1:
            raise ConfigurationError(f"jobs must be at least 1, got {jobs}")
        self.jobs = jobs or os.cpu_count() or 1
        self.context: Any = mp.get_context(start_method)
        self.start_method = start_method

    @property
    def description(self) -> str:
        return f"local pool ({self.jobs} {self.start_method} workers)"

    def _start(self) -> _PoolWorker:
        parent, child = self.context.Pipe(duplex=True)
        process = self.context.Process(target=_worker_main, args=(child,), daemon=True,
                                       name="bt-eval-worker")
        with _worker_environment():  # spawn and forkserver children copy os.environ now
            process.start()
        child.close()
        return _PoolWorker(process, parent)

    def run(self, groups: Sequence[SceneGroup], emit: Emit) -> None:
        pending: deque[SceneGroup] = deque(groups)
        if not pending:
            return
        workers = [self._start() for _ in range(min(self.jobs, len(pending)))]
        try:
            while True:
                for w in workers:
                    if w.group is None and pending:
                        w.group, w.received = pending.popleft(), 0
                        w.conn.send(w.group)
                busy = [w for w in workers if w.group is not None]
                if not busy:
                    break
                ready = set(mpc.wait([w.conn for w in busy] + [w.process.sentinel
                                                               for w in busy]))
                for i, w in enumerate(workers):
                    if w.group is None or (w.conn not in ready and w.process.sentinel
                                           not in ready):
                        continue
                    if not self._drain(w, emit):
                        workers[i] = self._replace(w, pending, emit)
        finally:
            self._stop(workers)

    def _drain(self, w: _PoolWorker, emit: Emit) -> bool:
        """Handle the worker's messages; False when it has died."""
        try:
            while w.group is not None and w.conn.poll():
                kind, payload = w.conn.recv()
                if kind == "record":
                    w.received += 1
                    emit(payload)
                else:
                    w.group = None
        except (EOFError, OSError):
            return False
        return w.group is None or w.process.is_alive()

    def _replace(self, w: _PoolWorker, pending: deque[SceneGroup], emit: Emit) -> _PoolWorker:
        w.process.join(timeout=5)
        code = w.process.exitcode
        w.conn.close()
        group = w.group
        if group is not None:
            remaining = group.trees[w.received:]
            if remaining:
                emit(error_record(group.key(remaining[0]), remaining[0],
                                  f"worker process died (exit code {code})"))
                if remaining[1:]:
                    pending.appendleft(group.with_trees(remaining[1:]))
        return self._start()

    @staticmethod
    def _stop(workers: Sequence[_PoolWorker]) -> None:
        for w in workers:
            with contextlib.suppress(BrokenPipeError, OSError):
                w.conn.send(None)
        for w in workers:
            w.process.join(timeout=10)
            if w.process.is_alive():
                w.process.terminate()
                w.process.join(timeout=5)
            w.conn.close()


def _ray_group(group: SceneGroup) -> Any:
    yield from run_scene_group(group)


class RayExecutor(Executor):
    """Scene groups as Ray tasks (streaming generators: one record per trial as it ends).

    Connects to `address` ("auto", "ray://host:10001", "host:6379"), or starts a local
    Ray instance when `address` is None and Ray is not yet initialised. Every node needs
    bt-cable installed; tree files need not be there (the loaded trees travel with the
    task). Tasks are not retried: a task whose worker dies records its running trial as
    an error and the rest of its group is submitted again.

    Args:
        address: Ray cluster address, or None for a local instance.
        num_cpus: CPUs of a local instance (default: all).
        cpus_per_task: CPUs Ray reserves for each scene group.
    """

    def __init__(self, address: str | None = None, num_cpus: int | None = None,
                 cpus_per_task: float = 1.0) -> None:
        self.address = address
        self.num_cpus = num_cpus
        self.cpus_per_task = cpus_per_task

    @property
    def description(self) -> str:
        return f"ray ({self.address or 'local instance'})"

    def run(self, groups: Sequence[SceneGroup], emit: Emit) -> None:
        try:
            # here: optional extra [ray]: imported only for the ray executor
            import ray
        except ImportError as exc:
            raise ConfigurationError(
                "--executor ray needs Ray: pip install 'ray[default]'") from exc
        started = False
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if self.address is None:
                kwargs.update(address="local", num_cpus=self.num_cpus)
            else:
                kwargs["address"] = self.address
            try:
                ray.init(**kwargs)
            except Exception as exc:
                raise ConfigurationError(
                    f"cannot start or reach Ray at {self.address or 'a local instance'}: "
                    f"{type(exc).__name__}: {exc}") from exc
            started = True
        try:
            self._run(ray, groups, emit)
        finally:
            if started:
                ray.shutdown()

    def _run(self, ray: Any, groups: Sequence[SceneGroup], emit: Emit) -> None:
        task = ray.remote(num_returns="streaming", max_retries=0,
                          num_cpus=self.cpus_per_task)(_ray_group)
        running: dict[Any, list[Any]] = {}  # generator -> [group, received]

        def submit(group: SceneGroup) -> None:
            running[task.remote(group)] = [group, 0]

        for group in groups:
            submit(group)
        while running:
            ready, _ = ray.wait(list(running), num_returns=1)
            for generator in ready:
                group, received = running[generator]
                try:
                    record = ray.get(next(generator))
                except StopIteration:
                    del running[generator]
                    continue
                except Exception as exc:
                    del running[generator]
                    remaining = group.trees[received:]
                    if remaining:
                        emit(error_record(group.key(remaining[0]), remaining[0],
                                          f"ray task failed: {type(exc).__name__}: {exc}"))
                        if remaining[1:]:
                            submit(group.with_trees(remaining[1:]))
                    continue
                running[generator][1] = received + 1
                emit(record)


def make_executor(name: str, *, jobs: int | None = None, address: str | None = None,
                  start_method: str = "spawn") -> Executor:
    """The executor called `name` ("local", "ray", "serial").

    Raises:
        ConfigurationError: For an unknown name or bad options.
    """
    if name == "local":
        return LocalPoolExecutor(jobs, start_method)
    if name == "ray":
        return RayExecutor(address, num_cpus=jobs)
    if name == "serial":
        return SerialExecutor()
    raise ConfigurationError(f"unknown executor {name!r}; expected {', '.join(EXECUTORS)}")
