"""Sweep files (YAML) and the mapping the CLI builds from its flags, validated into a Sweep.

```yaml
bt_eval: 1                       # format version (required in a file)
name: table2                     # default: the run folder's name
trees:                           # paths relative to this file, or packaged tree names
  - p1_empty
  - trees/p4_occupied.yaml
  - {file: p4_empty, name: p4_long, set: {comb.length: 6 cm}, port_states: [empty]}
port_states: [empty, occupied]   # default: both
env_classes: [semi-chaotic]      # default: semi-chaotic
seeds: "0:500"                   # START:STOP (end excluded), a list, or an integer
presets: [small]                 # scene fidelity: small, default
cables: 4                        # optional overrides of the presets' cable count...
segments: 10                     # ...and segments per cable
tick_rate: 50                    # [Hz]
budget: 60 s                     # backend time per trial
clearance: {region_width: 3 cm, region_height: 1.5 cm, threshold: 1 %}
grid: {cols: 32, rows: 16}       # stored cable density grid
backend: {settle_time: 1.5}      # sim backend options
all_port_states: false           # run port-specific trees on every port state
```
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from bt_cable.errors import BtCableError, ConfigurationError
from bt_cable.eval.sweep import (
    DEFAULT_TRIAL_FUNCTION,
    Sweep,
    SweepSettings,
    TreeTask,
    load_tree_task,
    parse_seeds,
)
from bt_cable.language.yaml_source import error_location
from bt_cable.params import Dimension, parse_quantity

FORMAT_VERSION = 1
KEYS = ("bt_eval", "name", "trees", "port_states", "env_classes", "seeds", "presets", "cables",
        "segments", "tick_rate", "budget", "clearance", "grid", "backend", "all_port_states",
        "trial_function")
_TREE_KEYS = ("file", "name", "set", "port_states")
_CLEARANCE_KEYS = ("region_width", "region_height", "threshold")
_GRID_KEYS = ("cols", "rows")


def read_sweep_file(path: Path) -> dict[str, Any]:
    """The mapping of a sweep file (not yet validated beyond YAML and the version).

    Raises:
        ConfigurationError: Unreadable file, bad YAML, not a mapping, missing or unknown
            `bt_eval` version.
    """
    try:
        data = yaml.safe_load(path.read_text())
    except OSError as exc:
        raise ConfigurationError(f"cannot read sweep file {path}: {exc}") from exc
    except yaml.YAMLError as exc:
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise ConfigurationError(f"{error_location(exc, str(path))}: invalid YAML: "
                                 f"{problem}") from exc
    if not isinstance(data, dict):
        raise ConfigurationError(f"{path}: expected a mapping of sweep settings")
    if data.get("bt_eval") != FORMAT_VERSION:
        raise ConfigurationError(
            f"{path}: expected `bt_eval: {FORMAT_VERSION}` (the sweep file format version), "
            f"got {data.get('bt_eval')!r}")
    return data


def sweep_from_mapping(data: Mapping[str, Any], *, base: Path | None = None,
                       default_name: str = "sweep", where: str = "sweep") -> Sweep:
    """Validate a sweep mapping (from a file or the CLI) and load its trees.

    Args:
        data: The mapping (keys as in the module docstring).
        base: Folder that relative tree paths are resolved against.
        default_name: Sweep name when the mapping has none.
        where: Prefix of error messages (the file name).

    Raises:
        ConfigurationError: Naming the key and what was expected.
        TreeFileError: A tree is invalid.
    """
    unknown = sorted(set(data) - set(KEYS))
    if unknown:
        raise ConfigurationError(
            f"{where}: unknown key(s) {', '.join(unknown)}; known: {', '.join(KEYS)}")
    try:
        settings = _settings(data)
        all_states = bool(data.get("all_port_states", False))
        trees = _trees(data.get("trees"), base, all_states, where)
        sweep = Sweep(
            name=str(data.get("name") or default_name),
            trees=trees,
            port_states=_names(data.get("port_states", ["empty", "occupied"]), "port_states"),
            env_classes=_names(data.get("env_classes", ["semi-chaotic"]), "env_classes"),
            seeds=parse_seeds(data["seeds"]) if "seeds" in data else (0,),
            presets=_names(data.get("presets", ["small"]), "presets"),
            settings=settings)
    except ConfigurationError as exc:
        if str(exc).startswith(where):
            raise
        raise ConfigurationError(f"{where}: {exc}") from exc
    return sweep


def _names(value: Any, key: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise ConfigurationError(f"{key}: expected a list of names, got {value!r}")
    return tuple(value)


def _trees(value: Any, base: Path | None, all_states: bool, where: str) -> tuple[TreeTask, ...]:
    if not isinstance(value, list) or not value:
        raise ConfigurationError("trees: expected a non-empty list of tree files")
    tasks = []
    for item in value:
        if isinstance(item, str):
            tasks.append(load_tree_task(item, all_port_states=all_states, base=base))
            continue
        if not isinstance(item, dict) or "file" not in item:
            raise ConfigurationError(
                f"trees: expected a path or a mapping with `file`, got {item!r}")
        bad = sorted(set(item) - set(_TREE_KEYS))
        if bad:
            raise ConfigurationError(f"trees: unknown key(s) {', '.join(bad)} in {item!r}; "
                                     f"known: {', '.join(_TREE_KEYS)}")
        overrides = item.get("set") or {}
        if not isinstance(overrides, dict):
            raise ConfigurationError(f"trees: `set` must map parameter names to values, "
                                     f"got {overrides!r}")
        states = item.get("port_states")
        tasks.append(load_tree_task(
            str(item["file"]), name=item.get("name"),
            overrides={str(k): str(v) for k, v in overrides.items()},
            port_states=_names(states, "port_states") if states is not None else None,
            all_port_states=all_states, base=base))
    return tuple(tasks)


def _settings(data: Mapping[str, Any]) -> SweepSettings:
    clearance = _sub(data, "clearance", _CLEARANCE_KEYS)
    grid = _sub(data, "grid", _GRID_KEYS)
    backend = data.get("backend") or {}
    if not isinstance(backend, dict):
        raise ConfigurationError(f"backend: expected a mapping of sim options, got {backend!r}")
    defaults = SweepSettings()
    try:
        return SweepSettings(
            cables=_opt_int(data.get("cables"), "cables"),
            segments=_opt_int(data.get("segments"), "segments"),
            tick_rate_hz=_quantity(data.get("tick_rate", defaults.tick_rate_hz),
                                   Dimension.FREQUENCY, "tick_rate"),
            budget_s=_quantity(data.get("budget", defaults.budget_s), Dimension.TIME, "budget"),
            region_width=_quantity(clearance.get("region_width", defaults.region_width),
                                   Dimension.LENGTH, "clearance.region_width"),
            region_height=_quantity(clearance.get("region_height", defaults.region_height),
                                    Dimension.LENGTH, "clearance.region_height"),
            threshold=_quantity(clearance.get("threshold", defaults.threshold),
                                Dimension.FRACTION, "clearance.threshold"),
            grid_cols=_opt_int(grid.get("cols", defaults.grid_cols), "grid.cols") or 0,
            grid_rows=_opt_int(grid.get("rows", defaults.grid_rows), "grid.rows") or 0,
            backend=dict(backend),
            trial_function=str(data.get("trial_function", DEFAULT_TRIAL_FUNCTION)))
    except BtCableError as exc:
        raise ConfigurationError(str(exc)) from exc


def _sub(data: Mapping[str, Any], key: str, known: tuple[str, ...]) -> dict[str, Any]:
    value = data.get(key) or {}
    if not isinstance(value, dict):
        raise ConfigurationError(f"{key}: expected a mapping, got {value!r}")
    bad = sorted(set(value) - set(known))
    if bad:
        raise ConfigurationError(
            f"{key}: unknown key(s) {', '.join(bad)}; known: {', '.join(known)}")
    return value


def _opt_int(value: Any, key: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigurationError(f"{key}: expected an integer, got {value!r}")
    return value


def _quantity(value: Any, dimension: Dimension, key: str) -> float:
    try:
        return parse_quantity(value, dimension)
    except BtCableError as exc:
        raise ConfigurationError(f"{key}: {exc}") from exc
