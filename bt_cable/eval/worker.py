"""What runs in a worker: a scene group settled once, then each of its trees on a fresh cell."""

from __future__ import annotations

import importlib
import logging
import os
import shutil
import socket
import time
import traceback
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

from bt_cable.backends import BackendOptions, SettledScene, create_backend_from, settle_scene
from bt_cable.errors import BackendError, ConfigurationError
from bt_cable.eval.density import density_grid
from bt_cable.eval.record import TrialKey, TrialRecord
from bt_cable.eval.sweep import SceneGroup, TreeTask, trial_run_folder
from bt_cable.language.builder import build_tree
from bt_cable.logs import configure_from_environment
from bt_cable.recording.run_folder import RunFolder
from bt_cable.robots.interface import ClearanceMeasurement, ClearanceProbe
from bt_cable.trial import ClearanceSettings, run_trial

#: The backend sweeps run on (through `bt_cable.backends`, never importing it directly).
SWEEP_BACKEND = "sim"

log = logging.getLogger(__name__)


class SceneCache:
    """The settled scene of a group, settled on first use and then shared by its trials.

    A failure to settle is kept and raised again for each trial that asks, so that every
    trial of the scene is recorded as an error with the same reason.
    """

    def __init__(self, group: SceneGroup) -> None:
        self.group = group
        self._settled: SettledScene | None = None
        self._error: BaseException | None = None

    def get(self) -> SettledScene:
        """The settled scene (settled now if it is the first call)."""
        if self._error is not None:
            raise self._error
        if self._settled is None:
            s, settings = self.group.scene, self.group.settings
            options = BackendOptions(
                seed=s.seed, scene=s.preset, cables=settings.cables,
                segments=settings.segments, port_state=s.port_state, env_class=s.env_class,
                rate_hz=settings.tick_rate_hz, extra=dict(settings.backend))
            try:
                self._settled = settle_scene(SWEEP_BACKEND, options)
            except Exception as exc:
                self._error = exc
                raise
        return self._settled

    @property
    def settle_wall_time(self) -> float:
        """Wall time the scene took to settle [s] (0 if not settled)."""
        return self._settled.settle_wall_time if self._settled is not None else 0.0


#: A trial function: runs one tree on a group's scene and returns its record (timing
#: fields are filled in by the caller).
TrialFunction = Callable[[SceneCache, TreeTask, SceneGroup], TrialRecord]


def resolve_trial_function(target: str) -> TrialFunction:
    """Import the "module:function" trial function.

    Raises:
        ConfigurationError: If it cannot be imported or is not callable.
    """
    module_name, _, attr = target.partition(":")
    try:
        module = importlib.import_module(module_name)
    except ImportError as exc:
        raise ConfigurationError(f"trial function {target!r}: cannot import {module_name!r}: "
                                 f"{exc}") from exc
    function = getattr(module, attr, None)
    if not callable(function):
        raise ConfigurationError(f"trial function {target!r}: {module_name!r} has no callable "
                                 f"{attr!r}")
    return function


def worker_id() -> str:
    """ "host:pid" of this process."""
    return f"{socket.gethostname()}:{os.getpid()}"


def run_scene_group(group: SceneGroup) -> Iterator[TrialRecord]:
    """Run every tree of a group on its scene, yielding each record as it finishes.

    Never raises for a trial: an exception from settling, building or running becomes a
    record with outcome "error" carrying the traceback, and the next tree runs.
    """
    os.environ.setdefault("MUJOCO_GL", "egl")
    configure_from_environment("bt-eval worker")
    scene = SceneCache(group)
    function: TrialFunction | None = None
    setup_error: BaseException | None = None
    try:
        function = resolve_trial_function(group.settings.trial_function)
    except ConfigurationError as exc:
        setup_error = exc
    for tree in group.trees:
        key = group.key(tree)
        start = time.perf_counter()
        log.info("trial %s: started", key)
        try:
            if function is None:
                raise setup_error or ConfigurationError("no trial function")
            record = function(scene, tree, group)
        except Exception as exc:
            log.warning("trial %s raised %s: %s", key, type(exc).__name__, exc)
            record = error_record(key, tree, exc, traceback.format_exc())
        log.info("trial %s: %s after %.1f s wall", key, record.outcome,
                 time.perf_counter() - start)
        yield record.with_timing(wall_time=time.perf_counter() - start,
                                 settle_wall_time=scene.settle_wall_time, worker=worker_id())


def error_record(key: TrialKey, tree: TreeTask, exc: BaseException | str,
                 trace: str | None = None) -> TrialRecord:
    """The record of a trial that raised (or whose worker died) instead of finishing."""
    message = exc if isinstance(exc, str) else f"{type(exc).__name__}: {exc}"
    return TrialRecord(key=key, policy=tree.policy, outcome="error", reason=message,
                       error=trace or message, tree_sha=tree.sha)


def simulate_trial(scene: SceneCache, tree: TreeTask, group: SceneGroup) -> TrialRecord:
    """The default trial function: the tree on a fresh sim cell from the settled scene.

    Clearance is measured before and after by `run_trial` with the sweep's region and
    threshold; the same measurements give the cable density grids.
    """
    settled = scene.get()
    settings = group.settings
    root = build_tree(tree.spec)
    cell = create_backend_from(SWEEP_BACKEND, settled)
    if not isinstance(cell, ClearanceProbe):
        cell.close()
        raise BackendError(f"backend {SWEEP_BACKEND!r} cannot measure clearance on its own; "
                           f"a sweep needs a ClearanceProbe cell")
    measurements: list[ClearanceMeasurement] = []
    measure = cell.measure_clearance

    def recording_measure(*, region_width: float, region_height: float) -> ClearanceMeasurement:
        measurement = measure(region_width=region_width, region_height=region_height)
        measurements.append(measurement)
        return measurement

    cell.measure_clearance = recording_measure  # type: ignore[method-assign]
    folder, recorder = _kept_run(group, tree)
    try:
        result = run_trial(root, cell, folder=folder, recorder=recorder,
                           tick_rate_hz=settings.tick_rate_hz, budget_s=settings.budget_s,
                           clearance=ClearanceSettings(settings.region_width,
                                                       settings.region_height,
                                                       settings.threshold))
    finally:
        cell.close()
    return record_from_result(group.key(tree), tree, result.to_dict(), measurements,
                              settings.grid_cols, settings.grid_rows)


def _kept_run(group: SceneGroup, tree: TreeTask) -> tuple[Path | None, Any]:
    """The run folder and its recorder when the sweep keeps runs (`--keep-runs`), else
    (None, None). A folder left by an earlier attempt of this trial (an error being run
    again) is replaced: the store holds no record of it."""
    if group.runs_dir is None:
        return None, None
    key = group.key(tree)
    path = trial_run_folder(Path(group.runs_dir), key)
    if path.exists():
        shutil.rmtree(path)
    metadata = {"tree_name": tree.spec.name, "tree_file": tree.spec.file, "seed": key.seed,
                "sweep": key.sweep, "port_state": key.port_state, "env_class": key.env_class,
                "preset": key.preset, "backend": "sim"}
    return path, RunFolder(path, snapshots="end", metadata=metadata, title=tree.spec.name)


def record_from_result(key: TrialKey, tree: TreeTask, result: dict[str, Any],
                       measurements: list[ClearanceMeasurement], cols: int,
                       rows: int) -> TrialRecord:
    """A record from `TrialResult.to_dict()` and the clearance measurements taken.

    The first measurement is the one before the run; when the result has clearance (the
    cell was healthy at the end), the last one is the one after.
    """
    clearance = result.get("clearance")
    failed = result.get("failed_leaf") or {}
    before = density_grid(measurements[0], cols, rows) if measurements else None
    after = density_grid(measurements[-1], cols, rows) \
        if clearance is not None and len(measurements) >= 2 else None
    return TrialRecord(
        key=key, policy=tree.policy, outcome=str(result["outcome"]),
        reason=str(result.get("reason") or ""),
        cleared=bool(clearance["cleared"]) if clearance else None,
        cleared_before=bool(clearance["cleared_before"]) if clearance else None,
        occlusion_before=float(clearance["before"]) if clearance else
        (measurements[0].occlusion if measurements else None),
        occlusion_after=float(clearance["after"]) if clearance else None,
        threshold=float(clearance["threshold"]) if clearance else None,
        sim_time=float(result.get("sim_time") or 0.0), ticks=int(result.get("ticks") or 0),
        failed_path=failed.get("path"), failed_type=failed.get("node_type"),
        failed_reason=failed.get("reason"), density_before=before, density_after=after,
        tree_sha=tree.sha, result=result)
