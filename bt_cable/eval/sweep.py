"""A sweep: trees x port states x environment classes x seeds x presets, grouped by scene.

Port-state rule: a tree whose file stem ends in `_empty` or `_occupied` is written for
that port state and runs only on it; any other tree runs on every port state of the
sweep. A tree entry's own `port_states` list, or `all_port_states` on the sweep, overrides
the rule.
"""

from __future__ import annotations

import hashlib
import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import asdict, dataclass, field
from importlib.resources import files
from pathlib import Path
from typing import Any

from bt_cable.errors import ConfigurationError, Location, quote
from bt_cable.eval.record import SceneKey, TrialKey
from bt_cable.language.loader import load_tree
from bt_cable.language.spec import TreeSpec
from bt_cable.limits import MAX_SEED, MAX_SWEEP_SEEDS
from bt_cable.perception.clearance import (
    DEFAULT_REGION_HEIGHT,
    DEFAULT_REGION_WIDTH,
    DEFAULT_THRESHOLD,
)
from bt_cable.task import ENV_CLASSES, PORT_STATES

#: Scene presets of the sim backend (scene fidelity).
PRESETS = ("small", "default")
#: File-stem suffix -> the port state a tree is written for.
PORT_SUFFIXES = {"_empty": "empty", "_occupied": "occupied"}
#: The trial function run for every trial unless a sweep names another.
DEFAULT_TRIAL_FUNCTION = "bt_cable.eval.worker:simulate_trial"
#: bt-cable's own trial functions: the only ones a sweep file may name (by key or by
#: target) unless `bt-eval run --allow-trial-function` is given.
TRIAL_FUNCTIONS = {"simulate_trial": DEFAULT_TRIAL_FUNCTION}


def port_state_of(stem: str) -> str | None:
    """The port state a tree file stem is written for, or None for any port state."""
    for suffix, state in PORT_SUFFIXES.items():
        if stem.endswith(suffix):
            return state
    return None


def policy_label(name: str) -> str:
    """A tree name without its port-state suffix: `p4_empty` -> `p4`."""
    for suffix in PORT_SUFFIXES:
        if name.endswith(suffix) and len(name) > len(suffix):
            return name[: -len(suffix)]
    return name


def parse_seeds(text: str | int | Sequence[int]) -> tuple[int, ...]:
    """Seeds from "0:100" (end excluded), "0:100:5", "1,4,9", "3", an int or a list.

    A range is sized before it is expanded: at most MAX_SWEEP_SEEDS seeds, each in
    0..MAX_SEED.

    Raises:
        ConfigurationError: On malformed text, seeds out of range, too many seeds or an
            empty selection.
    """
    if isinstance(text, bool):
        raise ConfigurationError(
            f"seeds: expected 'START:STOP', a list or an integer, got {text!r}")
    if isinstance(text, int):
        seeds: list[int] = [text]
    elif isinstance(text, str):
        seeds = []
        for item in text.replace(" ", "").split(","):
            parts = item.split(":")
            try:
                numbers = [int(p) for p in parts]
            except ValueError:
                raise ConfigurationError(
                    f"seeds: expected START:STOP[:STEP] or integers separated by commas, "
                    f"got {text!r}") from None
            if len(numbers) == 1:
                seeds.append(numbers[0])
            elif len(numbers) in (2, 3) and (len(numbers) == 2 or numbers[2] > 0):
                selected = range(*numbers)  # sized before it is expanded
                if len(seeds) + len(selected) > MAX_SWEEP_SEEDS:
                    raise ConfigurationError(
                        f"seeds: {quote(text)} selects more than {MAX_SWEEP_SEEDS} seeds (the "
                        "limit for one sweep); split it into several sweeps")
                seeds.extend(selected)
            else:
                raise ConfigurationError(
                    f"seeds: expected START:STOP[:STEP] with a positive step, got {item!r}")
    else:
        seeds = []
        for value in text:
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigurationError(f"seeds: expected integers, got {value!r}")
            seeds.append(value)
    if not seeds:
        raise ConfigurationError(f"seeds: {text!r} selects no seed")
    if len(seeds) > MAX_SWEEP_SEEDS:
        raise ConfigurationError(f"seeds: more than {MAX_SWEEP_SEEDS} seeds (the limit for "
                                 "one sweep); split it into several sweeps")
    if any(s < 0 for s in seeds):
        raise ConfigurationError(f"seeds must be >= 0, got {quote(text)}")
    if any(s > MAX_SEED for s in seeds):
        raise ConfigurationError(f"seeds must be <= {MAX_SEED}, got {quote(text)}")
    return tuple(dict.fromkeys(seeds))


@dataclass(frozen=True)
class TreeTask:
    """One tree of a sweep, loaded and validated in the parent (picklable).

    Attributes:
        name: Its key in the store (default: the file stem).
        policy: Its label in reports (the name without `_empty`/`_occupied`).
        file: The tree file it was loaded from.
        overrides: Tree-parameter overrides, as `--set` (name, text) pairs.
        port_states: Port states it runs on.
        sha: SHA-256 of the file, its includes and the overrides.
        spec: The loaded tree, built afresh in the worker for every trial.
    """

    name: str
    policy: str
    file: str
    overrides: tuple[tuple[str, str], ...]
    port_states: tuple[str, ...]
    sha: str
    spec: TreeSpec = field(repr=False, compare=False)


@dataclass(frozen=True)
class SweepSettings:
    """Everything besides the trial key that changes a trial's result.

    A store refuses to resume a sweep under other settings.

    Attributes:
        cables: Cable count override for every preset, or None for the preset's.
        segments: Segments per cable override, or None.
        tick_rate_hz: Tick rate [Hz].
        budget_s: Backend-time budget of a trial [s].
        region_width: Clearance region width [m].
        region_height: Clearance region height [m].
        threshold: Occlusion threshold o_th [0..1].
        grid_cols: Columns of the stored cable density grid.
        grid_rows: Rows of the stored cable density grid.
        backend: Sim backend options (`BackendOptions.extra`, e.g. settle_time).
        trial_function: "module:function" run for each trial.
    """

    cables: int | None = None
    segments: int | None = None
    tick_rate_hz: float = 50.0
    budget_s: float = 60.0
    region_width: float = DEFAULT_REGION_WIDTH
    region_height: float = DEFAULT_REGION_HEIGHT
    threshold: float = DEFAULT_THRESHOLD
    grid_cols: int = 32
    grid_rows: int = 16
    backend: Mapping[str, Any] = field(default_factory=dict)
    trial_function: str = DEFAULT_TRIAL_FUNCTION

    def __post_init__(self) -> None:
        for name in ("cables", "segments"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, int)
                                      or value < 1):
                raise ConfigurationError(f"{name} must be a positive integer, got {value!r}")
        for name in ("tick_rate_hz", "budget_s", "region_width", "region_height"):
            if not getattr(self, name) > 0:
                raise ConfigurationError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0.0 < self.threshold <= 1.0:
            raise ConfigurationError(f"threshold must be in (0, 1], got {self.threshold!r}")
        if self.grid_cols < 1 or self.grid_rows < 1:
            raise ConfigurationError("the density grid needs at least one row and column")
        if ":" not in self.trial_function:
            raise ConfigurationError(
                f"trial_function must be 'module:function', got {self.trial_function!r}")

    def to_dict(self) -> dict[str, Any]:
        data = asdict(self)
        data["backend"] = dict(self.backend)
        return data


@dataclass(frozen=True)
class SceneGroup:
    """The work of one scene: settle it once, run each tree from its state (picklable).

    Attributes:
        sweep: Sweep name.
        scene: Port state, environment class, preset and seed.
        trees: The trees to run on it, in order.
        settings: The sweep's settings.
        runs_dir: Folder where each trial keeps a run folder (`bt-eval run --keep-runs`,
            see `trial_run_folder`), or None; not a setting (it changes no result).
    """

    sweep: str
    scene: SceneKey
    trees: tuple[TreeTask, ...]
    settings: SweepSettings
    runs_dir: str | None = None

    def key(self, tree: TreeTask) -> TrialKey:
        s = self.scene
        return TrialKey(self.sweep, tree.name, s.port_state, s.env_class, s.preset, s.seed)

    def keys(self) -> list[TrialKey]:
        return [self.key(t) for t in self.trees]

    def with_trees(self, trees: Sequence[TreeTask]) -> SceneGroup:
        return SceneGroup(self.sweep, self.scene, tuple(trees), self.settings, self.runs_dir)


RUNS_DIR = "trials"  # under the sweep's run folder, with --keep-runs


def trial_run_folder(runs_dir: Path, key: TrialKey) -> Path:
    """The run folder a kept trial writes: `<runs_dir>/<sweep>/<tree>-<port>-<class>-<preset>
    -seed<N>` (what the report links as the trial's replay)."""
    name = f"{key.tree}-{key.port_state}-{key.env_class}-{key.preset}-seed{key.seed}"
    return runs_dir / re.sub(r"[^A-Za-z0-9_.-]", "_", key.sweep) / re.sub(
        r"[^A-Za-z0-9_.-]", "_", name)


@dataclass(frozen=True)
class Sweep:
    """A full factorial sweep, judged on common scenes.

    The seed drives the scene: the same seed, port state, environment class and preset
    give the same settled scene to every tree (common random numbers).

    Attributes:
        name: Sweep name (a store may hold several).
        trees: The trees, each with the port states it runs on.
        port_states: Port states of the sweep.
        env_classes: Environment classes.
        seeds: Scene seeds.
        presets: Scene presets (fidelity).
        settings: Settings shared by every trial.
    """

    name: str
    trees: tuple[TreeTask, ...]
    port_states: tuple[str, ...]
    env_classes: tuple[str, ...]
    seeds: tuple[int, ...]
    presets: tuple[str, ...] = ("small",)
    settings: SweepSettings = field(default_factory=SweepSettings)

    def __post_init__(self) -> None:
        check_sweep_name(self.name)
        check_choices("port_states", self.port_states, PORT_STATES)
        check_choices("env_classes", self.env_classes, ENV_CLASSES)
        check_choices("presets", self.presets, PRESETS)
        if not self.trees:
            raise ConfigurationError("a sweep needs at least one tree")
        if not self.seeds:
            raise ConfigurationError("a sweep needs at least one seed")
        names = [t.name for t in self.trees]
        duplicates = sorted({n for n in names if names.count(n) > 1})
        if duplicates:
            raise ConfigurationError(
                f"two trees share the name {', '.join(duplicates)}; give one a `name:`")
        idle = [t.name for t in self.trees if not set(t.port_states) & set(self.port_states)]
        if idle:
            raise ConfigurationError(
                f"tree(s) {', '.join(idle)} run on no port state of the sweep "
                f"({', '.join(self.port_states)}); see the port-state rule (file stems "
                "ending in _empty/_occupied) or set all_port_states")

    def groups(self, skip: Iterable[TrialKey] = ()) -> list[SceneGroup]:
        """The scene groups still to run, trials in `skip` left out, seeds outermost."""
        done = set(skip)
        groups: list[SceneGroup] = []
        for seed in self.seeds:
            for preset in self.presets:
                for env_class in self.env_classes:
                    for port_state in self.port_states:
                        scene = SceneKey(port_state, env_class, preset, seed)
                        group = SceneGroup(self.name, scene, (), self.settings)
                        trees = [t for t in self.trees if port_state in t.port_states
                                 and group.key(t) not in done]
                        if trees:
                            groups.append(group.with_trees(trees))
        return groups

    def keys(self) -> list[TrialKey]:
        """Every trial of the sweep."""
        return [k for g in self.groups() for k in g.keys()]  # noqa: SIM118 (a method)

    def identity(self) -> dict[str, Any]:
        """What a store checks on resume: the settings and each tree's file and overrides."""
        return {"settings": self.settings.to_dict(),
                "trees": {t.name: {"file": Path(t.file).name, "overrides": dict(t.overrides)}
                          for t in self.trees}}


def check_sweep_name(name: str) -> None:
    """Refuse a sweep name that is not letters, digits, '-', '_' or '.'."""
    if not name or not name.replace("-", "").replace("_", "").replace(".", "").isascii() \
            or not name.replace("-", "").replace("_", "").replace(".", "").isalnum():
        raise ConfigurationError(
            f"sweep name must be letters, digits, '-', '_' or '.', got {quote(name)}")


def check_choices(what: str, values: Sequence[str], known: Sequence[str]) -> None:
    """Refuse an empty, unknown or repeated choice of an axis (naming the known ones)."""
    if not values:
        raise ConfigurationError(f"{what}: expected at least one of {', '.join(known)}")
    bad = [v for v in values if v not in known]
    if bad:
        raise ConfigurationError(
            f"{what}: unknown {', '.join(repr(b) for b in bad)}; expected {', '.join(known)}")
    if len(set(values)) != len(values):
        raise ConfigurationError(f"{what}: {list(values)} repeats a value")


def resolve_tree_file(text: str, base: Path | None = None) -> Path:
    """A tree file from a path (relative to `base` or the working directory) or the name
    of a packaged tree (`p4_empty`, `p4_empty.yaml`).

    Raises:
        ConfigurationError: If neither exists (the message lists the packaged trees).
    """
    candidates = [Path(text)] if Path(text).is_absolute() else \
        [(base or Path.cwd()) / text, Path.cwd() / text]
    for path in candidates:
        if path.is_file():
            return path.resolve()
    packaged = files("bt_cable.trees")
    name = Path(text).name if Path(text).suffix else f"{Path(text).name}.yaml"
    entry = packaged / name
    if entry.is_file():
        return Path(str(entry)).resolve()
    known = sorted(p.name for p in packaged.iterdir() if p.name.endswith(".yaml"))
    raise ConfigurationError(
        f"tree file {text!r} not found (nor a packaged tree; packaged: {', '.join(known)})")


def load_tree_task(file: str | Path, *, name: str | None = None,
                   overrides: Mapping[str, str] | None = None,
                   port_states: Sequence[str] | None = None,
                   all_port_states: bool = False, base: Path | None = None,
                   override_locations: Mapping[str, Location] | None = None) -> TreeTask:
    """Load and validate a tree of a sweep.

    Args:
        file: Tree file path or packaged tree name.
        name: Its name in the store; default the file stem.
        overrides: Tree-parameter overrides (`--set` style text values).
        port_states: Port states it runs on; default by the port-state rule.
        all_port_states: Run it on every port state whatever its stem.
        base: Folder relative paths are resolved against.
        override_locations: Where each override is written in a sweep file.

    Raises:
        TreeFileError: If the tree is invalid.
        ConfigurationError: If the file is missing or a port state unknown.
    """
    path = resolve_tree_file(str(file), base)
    texts = {k: str(v) for k, v in (overrides or {}).items()}
    spec = load_tree(path, texts or None, override_locations=override_locations)
    if port_states is not None:
        check_choices("port_states", list(port_states), PORT_STATES)
        states = tuple(port_states)
    elif all_port_states or port_state_of(path.stem) is None:
        states = PORT_STATES
    else:
        states = (port_state_of(path.stem) or "",)
    tree_name = name or path.stem
    return TreeTask(name=tree_name, policy=policy_label(tree_name), file=str(path),
                    overrides=tuple(sorted(texts.items())), port_states=states,
                    sha=_tree_sha(path, texts), spec=spec)


def _tree_sha(path: Path, overrides: Mapping[str, str]) -> str:
    digest = hashlib.sha256()
    seen: set[Path] = set()
    pending = [path]
    while pending:  # the file and every file it includes (by a `file:` key beside it)
        current = pending.pop()
        if current in seen or not current.is_file():
            continue
        seen.add(current)
        data = current.read_bytes()
        digest.update(current.name.encode() + b"\0" + data)
        for line in data.decode(errors="replace").splitlines():
            stripped = line.strip().lstrip("-").strip()
            if stripped.startswith("file:"):
                target = stripped[5:].strip().strip("'\"").rstrip("}").strip()
                pending.append((current.parent / target).resolve())
    digest.update(json.dumps(sorted(overrides.items())).encode())
    return digest.hexdigest()
