"""What one evaluated trial leaves behind: its key and its record."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, replace
from typing import Any, NamedTuple

#: Outcomes a trial record may carry: the runner's, plus "error" for a trial that raised
#: outside the tree (scene, backend, worker) and was recorded instead of run to the end.
RECORD_OUTCOMES = ("success", "failure", "budget", "fault", "error", "interrupted")

#: Fields of a record that depend on the machine and the moment, not on the trial.
TIMING_FIELDS = ("wall_time", "settle_wall_time", "worker", "finished_at")
_TIMING_RESULT_KEYS = ("wall_time", "settle_wall_time", "build_wall_time")


class TrialKey(NamedTuple):
    """The unique key of a trial in a store."""

    sweep: str
    tree: str
    port_state: str
    env_class: str
    preset: str
    seed: int


class SceneKey(NamedTuple):
    """What defines a scene: every tree of a sweep meets the same scene for the same key."""

    port_state: str
    env_class: str
    preset: str
    seed: int


@dataclass
class TrialRecord:
    """One trial's result as stored (one row of the `trials` table).

    Attributes:
        key: Sweep, tree, port state, environment class, preset and seed.
        policy: Policy label for reports (the tree name without `_empty`/`_occupied`).
        outcome: One of RECORD_OUTCOMES.
        reason: One line on why (the failure, the fault, the exception); "" on success.
        cleared: Region clear after the run (occlusion below the threshold), or None
            when clearance could not be measured (fault, error).
        cleared_before: Region already clear before the run, or None.
        occlusion_before: Occluded fraction of the clearance region before [0..1].
        occlusion_after: Occluded fraction after [0..1].
        threshold: Occlusion threshold o_th used for `cleared` [0..1].
        sim_time: Backend time of the run [s].
        ticks: Ticks performed.
        failed_path: Tree path of the leaf the failure is attributed to, or None.
        failed_type: That leaf's node type, or None.
        failed_reason: Why that leaf failed, or None.
        error: Traceback of an "error" trial, or None.
        density_before: Cable pixel density over the clearance region's bounding box
            before the run, rows x columns in [0..1], or None.
        density_after: The same after the run, or None.
        tree_sha: SHA-256 of the tree file(s) and overrides the trial ran.
        result: The trial's full result (`TrialResult.to_dict()`), or {} for an error.
        wall_time: Wall time of the trial in its worker [s] (timing).
        settle_wall_time: Wall time spent settling its scene [s] (timing; shared by the
            scene's trials).
        worker: "host:pid" of the worker that ran it (timing).
        finished_at: UTC time the parent committed it, ISO 8601 (timing).
    """

    key: TrialKey
    policy: str
    outcome: str
    reason: str = ""
    cleared: bool | None = None
    cleared_before: bool | None = None
    occlusion_before: float | None = None
    occlusion_after: float | None = None
    threshold: float | None = None
    sim_time: float = 0.0
    ticks: int = 0
    failed_path: str | None = None
    failed_type: str | None = None
    failed_reason: str | None = None
    error: str | None = None
    density_before: list[list[float]] | None = None
    density_after: list[list[float]] | None = None
    tree_sha: str = ""
    result: dict[str, Any] = field(default_factory=dict)
    wall_time: float = 0.0
    settle_wall_time: float = 0.0
    worker: str = ""
    finished_at: str = ""

    @property
    def measured(self) -> bool:
        """True when clearance was measured before and after (the trial counts in rates)."""
        return self.cleared is not None

    def comparable(self) -> dict[str, Any]:
        """The record without timing: equal for the same trial on any executor."""
        data = asdict(self)
        for name in TIMING_FIELDS:
            data.pop(name)
        data["key"] = tuple(self.key)
        data["result"] = _strip_timing(json.loads(json.dumps(self.result)))
        return data

    def with_timing(self, **timing: Any) -> TrialRecord:
        """A copy with timing fields replaced."""
        unknown = set(timing) - set(TIMING_FIELDS)
        if unknown:
            raise TypeError(f"not timing fields: {sorted(unknown)}")
        return replace(self, **timing)


def _strip_timing(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _strip_timing(v) for k, v in value.items() if k not in _TIMING_RESULT_KEYS}
    if isinstance(value, list):
        return [_strip_timing(v) for v in value]
    return value
