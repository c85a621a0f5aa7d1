"""The numbers of a report, computed from stored records (no rerun)."""

from __future__ import annotations

from collections import Counter, defaultdict
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from itertools import combinations
from typing import Any

from bt_cable.eval.record import TrialRecord
from bt_cable.eval.stats import mcnemar_exact, threshold_curve, wilson_interval

#: (preset, env_class): a condition under which policies are compared.
Condition = tuple[str, str]


@dataclass(frozen=True)
class RateRow:
    """Clearance rate of one policy on one port state under one condition.

    Rates count the trials whose clearance was measured before and after; trials
    without (worker errors, physics faults) are `unmeasured`.
    """

    policy: str
    tree: str
    port_state: str
    env_class: str
    preset: str
    trials: int
    measured: int
    cleared: int
    rate: float
    low: float
    high: float
    cleared_before: int
    mean_before: float | None
    mean_after: float | None
    outcomes: dict[str, int]

    @property
    def unmeasured(self) -> int:
        return self.trials - self.measured


@dataclass(frozen=True)
class PairRow:
    """Two policies on the same scenes (same seeds, port state, condition): McNemar.

    Attributes:
        both: Pairs cleared by both; first_only / second_only: discordant pairs;
        neither: cleared by neither; p_value: two-sided exact McNemar on the discordant.
    """

    first: str
    second: str
    port_state: str
    env_class: str
    preset: str
    pairs: int
    both: int
    first_only: int
    second_only: int
    neither: int
    p_value: float


@dataclass(frozen=True)
class FailureRow:
    """How often a leaf was blamed for a trial's failure, and why (most common first)."""

    policy: str
    port_state: str
    path: str
    node_type: str
    count: int
    reasons: list[tuple[str, int]]
    trials: list[str] = field(default_factory=list)  # ids of the trials counted (trial_id)


@dataclass(frozen=True)
class TrialRow:
    """One trial as the report lists it (the target of the failure counts' links)."""

    id: str
    policy: str
    tree: str
    port_state: str
    env_class: str
    preset: str
    seed: int
    outcome: str
    cleared: bool | None
    failed_path: str | None
    reason: str
    replay: str | None = None  # the trial's kept run folder (bt-eval run --keep-runs)


def trial_id(r: TrialRecord) -> str:
    """A trial's id in reports: tree/port/class/preset/seed."""
    k = r.key
    return f"{k.tree}/{k.port_state}/{k.env_class}/{k.preset}/{k.seed}"


@dataclass
class Summary:
    """Everything a report shows."""

    sweep: str
    threshold: float | None
    trials: int
    rates: list[RateRow] = field(default_factory=list)
    pairs: list[PairRow] = field(default_factory=list)
    failures: list[FailureRow] = field(default_factory=list)
    trial_rows: list[TrialRow] = field(default_factory=list)
    outcomes: dict[str, dict[str, int]] = field(default_factory=dict)
    thresholds: list[float] = field(default_factory=list)
    curves: dict[str, list[float]] = field(default_factory=dict)
    heatmaps: dict[str, list[list[float]]] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        for row, obj in zip(data["rates"], self.rates, strict=True):
            row["unmeasured"] = obj.unmeasured
        return data


def curve_key(preset: str, env_class: str, port_state: str, policy: str) -> str:
    return f"{preset}/{env_class}/{port_state}/{policy}"


def heatmap_key(preset: str, env_class: str, port_state: str, what: str) -> str:
    """`what` is "before" (every trial of the scenes) or a policy name (after it)."""
    return f"{preset}/{env_class}/{port_state}/{what}"


def summarize(records: Sequence[TrialRecord], *, sweep: str = "",
              max_threshold: float = 0.10, steps: int = 41) -> Summary:
    """Rates, paired comparisons, threshold curves, heatmaps and failure counts.

    Args:
        records: Stored trials (one sweep).
        sweep: Its name.
        max_threshold: Largest occlusion threshold of the sensitivity curves [0..1].
        steps: Thresholds from 0 to `max_threshold` (inclusive).
    """
    thresholds = [round(max_threshold * i / (steps - 1), 6) for i in range(steps)]
    used = sorted({r.threshold for r in records if r.threshold is not None})
    summary = Summary(sweep=sweep, threshold=used[0] if len(used) == 1 else None,
                      trials=len(records), thresholds=thresholds)
    cells: dict[tuple[str, str, str, str, str], list[TrialRecord]] = defaultdict(list)
    for r in records:
        cells[(r.key.preset, r.key.env_class, r.key.port_state, r.policy, r.key.tree)].append(r)
    for (preset, env, port, policy, tree), rows in sorted(cells.items()):
        measured = [r for r in rows if r.measured]
        k = sum(1 for r in measured if r.cleared)
        low, high = wilson_interval(k, len(measured))
        summary.rates.append(RateRow(
            policy=policy, tree=tree, port_state=port, env_class=env, preset=preset,
            trials=len(rows), measured=len(measured), cleared=k,
            rate=k / len(measured) if measured else 0.0, low=low, high=high,
            cleared_before=sum(1 for r in measured if r.cleared_before),
            mean_before=_mean([r.occlusion_before for r in measured]),
            mean_after=_mean([r.occlusion_after for r in measured]),
            outcomes=dict(sorted(Counter(r.outcome for r in rows).items()))))
        summary.curves[curve_key(preset, env, port, policy)] = threshold_curve(
            [float(r.occlusion_after) for r in measured if r.occlusion_after is not None],
            thresholds)
        after = [r.density_after for r in measured if r.density_after is not None]
        if after:
            summary.heatmaps[heatmap_key(preset, env, port, policy)] = _mean_grid(after)
        summary.outcomes[f"{preset}/{env}/{port}/{policy}"] = dict(
            sorted(Counter(r.outcome for r in rows).items()))
    _before_heatmaps(records, summary)
    _pairs(records, summary)
    _failures(records, summary)
    summary.trial_rows = sorted(
        (TrialRow(trial_id(r), r.policy, r.key.tree, r.key.port_state, r.key.env_class,
                  r.key.preset, r.key.seed, r.outcome, r.cleared, r.failed_path,
                  (r.failed_reason or r.reason or "").splitlines()[0][:200] if
                  (r.failed_reason or r.reason) else "")
         for r in records),
        key=lambda t: (t.policy, t.port_state, t.env_class, t.preset, t.seed, t.tree))
    return summary


def _mean(values: Sequence[float | None]) -> float | None:
    xs = [v for v in values if v is not None]
    return sum(xs) / len(xs) if xs else None


def _mean_grid(grids: Sequence[list[list[float]]]) -> list[list[float]]:
    rows, cols = len(grids[0]), len(grids[0][0])
    return [[sum(g[i][j] for g in grids) / len(grids) for j in range(cols)] for i in range(rows)]


def _before_heatmaps(records: Sequence[TrialRecord], summary: Summary) -> None:
    # One "before" grid per scene (every tree starts from the same state), averaged.
    scenes: dict[tuple[str, str, str], dict[int, list[list[float]]]] = defaultdict(dict)
    for r in records:
        if r.density_before is not None:
            scenes[(r.key.preset, r.key.env_class, r.key.port_state)].setdefault(
                r.key.seed, r.density_before)
    for (preset, env, port), by_seed in sorted(scenes.items()):
        summary.heatmaps[heatmap_key(preset, env, port, "before")] = _mean_grid(
            list(by_seed.values()))


def _pairs(records: Sequence[TrialRecord], summary: Summary) -> None:
    by_scene: dict[tuple[str, str, str], dict[str, dict[int, bool]]] = defaultdict(
        lambda: defaultdict(dict))
    for r in records:
        if r.measured:
            by_scene[(r.key.preset, r.key.env_class, r.key.port_state)][r.policy][r.key.seed] = \
                bool(r.cleared)
    for (preset, env, port), policies in sorted(by_scene.items()):
        for a, b in combinations(sorted(policies), 2):
            seeds = sorted(set(policies[a]) & set(policies[b]))
            if not seeds:
                continue
            both = sum(1 for s in seeds if policies[a][s] and policies[b][s])
            a_only = sum(1 for s in seeds if policies[a][s] and not policies[b][s])
            b_only = sum(1 for s in seeds if policies[b][s] and not policies[a][s])
            summary.pairs.append(PairRow(
                first=a, second=b, port_state=port, env_class=env, preset=preset,
                pairs=len(seeds), both=both, first_only=a_only, second_only=b_only,
                neither=len(seeds) - both - a_only - b_only,
                p_value=mcnemar_exact(a_only, b_only)))


def _failures(records: Sequence[TrialRecord], summary: Summary) -> None:
    blamed: dict[tuple[str, str, str, str], Counter[str]] = defaultdict(Counter)
    behind: dict[tuple[str, str, str, str], list[str]] = defaultdict(list)
    for r in records:
        if r.failed_path is not None:
            key = (r.policy, r.key.port_state, r.failed_path, r.failed_type or "?")
            blamed[key][r.failed_reason or r.reason or "?"] += 1
        elif r.outcome in ("error", "fault", "budget", "interrupted"):
            key = (r.policy, r.key.port_state, f"({r.outcome})", r.outcome)
            blamed[key][(r.reason or "?").splitlines()[0][:200]] += 1
        else:
            continue
        behind[key].append(trial_id(r))
    rows = [FailureRow(policy=p, port_state=s, path=path, node_type=t,
                       count=sum(c.values()), reasons=c.most_common(3),
                       trials=sorted(behind[(p, s, path, t)]))
            for (p, s, path, t), c in blamed.items()]
    summary.failures = sorted(rows, key=lambda f: (f.policy, f.port_state, -f.count, f.path))
