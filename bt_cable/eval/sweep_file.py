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
trial_function: simulate_trial   # bt-cable's own (TRIAL_FUNCTIONS); any other needs
                                 # `bt-eval run --allow-trial-function`
```

A file is validated whole: every problem is reported at once, each at file:line:col.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from functools import partial
from pathlib import Path
from typing import Any, TypeVar

from bt_cable.errors import (
    BtCableError,
    ConfigurationError,
    Diagnostic,
    Location,
    TreeFileError,
    format_diagnostics,
    quote,
)
from bt_cable.eval.sweep import (
    DEFAULT_TRIAL_FUNCTION,
    PRESETS,
    TRIAL_FUNCTIONS,
    Sweep,
    SweepSettings,
    TreeTask,
    check_choices,
    check_sweep_name,
    load_tree_task,
    parse_seeds,
)
from bt_cable.language.references import did_you_mean
from bt_cable.params import Dimension, parse_quantity
from bt_cable.task import ENV_CLASSES, PORT_STATES
from bt_cable.yaml_source import (
    YMapping,
    YNode,
    YSequence,
    describe_kind,
    parse_yaml,
    plain,
    read_source,
)

T = TypeVar("T")

FORMAT_VERSION = 1
KEYS = ("bt_eval", "name", "trees", "port_states", "env_classes", "seeds", "presets", "cables",
        "segments", "tick_rate", "budget", "clearance", "grid", "backend", "all_port_states",
        "trial_function")
_TREE_KEYS = ("file", "name", "set", "port_states")
_CLEARANCE_KEYS = ("region_width", "region_height", "threshold")
_GRID_KEYS = ("cols", "rows")

#: A path into the sweep mapping: keys and list indices, ("trees", 2, "set").
KeyPath = tuple[str | int, ...]


class SweepFileError(ConfigurationError):
    """A sweep (file or flags) is invalid; carries every problem, located where possible.

    Attributes:
        problems: One line per problem ("file:line:col: message" or "where: message").
    """

    def __init__(self, problems: list[str]) -> None:
        self.problems = problems
        super().__init__("\n".join(problems))


class SweepSource(dict[str, Any]):
    """A sweep file's mapping (plain values) with where each value and key is written.

    Attributes:
        file: The file name used in locations.
        value_locs: Key path -> location of the value.
        key_locs: Key path -> location of the key.
    """

    def __init__(self, data: Mapping[str, Any], file: str,
                 value_locs: dict[KeyPath, Location], key_locs: dict[KeyPath, Location]) -> None:
        super().__init__(data)
        self.file = file
        self.value_locs = value_locs
        self.key_locs = key_locs

    def forget(self, key: str) -> None:
        """Drop the locations under `key` (its value now comes from the command line)."""
        for table in (self.value_locs, self.key_locs):
            for path in [p for p in table if p[:1] == (key,)]:
                del table[path]


def _locate(node: YNode, path: KeyPath, values: dict[KeyPath, Location],
            keys: dict[KeyPath, Location]) -> None:
    pending = [(node, path)]
    while pending:  # no recursion: depth is bounded by the YAML budget anyway
        current, where = pending.pop()
        values[where] = current.loc
        if isinstance(current, YMapping):
            for key, value in current.items:
                keys[(*where, str(key.value))] = key.loc
                pending.append((value, (*where, str(key.value))))
        elif isinstance(current, YSequence):
            pending.extend((item, (*where, i)) for i, item in enumerate(current.items))


def read_sweep_file(path: Path) -> SweepSource:
    """The mapping of a sweep file, with locations (validated beyond YAML and the version
    by `sweep_from_mapping`).

    Raises:
        SweepFileError: Unreadable, too large or not UTF-8, bad YAML, not a mapping,
            missing or unknown `bt_eval` version (each located).
    """
    display = str(path)
    try:
        text, problem = read_source(path, display, "sweep file")
    except OSError as exc:
        raise SweepFileError([f"cannot read sweep file {path}: {exc.strerror or exc}"]) \
            from exc
    if text is None:
        raise SweepFileError([str(problem)])
    root, diagnostics = parse_yaml(text, display)
    if diagnostics:
        raise SweepFileError(format_diagnostics(diagnostics))
    if not isinstance(root, YMapping):
        loc = root.loc if root is not None else Location(display, 1, 1)
        got = describe_kind(root) if root is not None else "an empty file"
        raise SweepFileError([f"{loc}: expected a mapping of sweep settings, got {got}"])
    version = root.get("bt_eval")
    if version is None or plain(version) != FORMAT_VERSION or isinstance(plain(version), bool):
        loc = version.loc if version is not None else root.loc
        got = quote(plain(version)) if version is not None else "nothing"
        raise SweepFileError([f"{loc}: expected `bt_eval: {FORMAT_VERSION}` (the sweep file "
                              f"format version), got {got}"])
    values: dict[KeyPath, Location] = {}
    keys: dict[KeyPath, Location] = {}
    _locate(root, (), values, keys)
    return SweepSource(plain(root), display, values, keys)


class _Problems:
    """Every problem of one sweep mapping, located where the mapping came from a file."""

    def __init__(self, data: Mapping[str, Any], where: str) -> None:
        self.source = data if isinstance(data, SweepSource) else None
        self.where = where
        self.located: list[Diagnostic] = []
        self.plain: list[str] = []

    def add(self, path: KeyPath, message: str, *, at_key: bool = False) -> None:
        loc = self._location(path, at_key)
        if loc is not None:
            self.located.append(Diagnostic(loc, message))
        else:
            self.plain.append(f"{self.where}: {message}")

    def _location(self, path: KeyPath, at_key: bool) -> Location | None:
        if self.source is None or not path or path[:1] not in self.source.value_locs:
            return None
        table = self.source.key_locs if at_key else self.source.value_locs
        while path:  # the nearest enclosing value that is written in the file
            if path in table:
                return table[path]
            path, table = path[:-1], self.source.value_locs
        return None

    def check(self, path: KeyPath, read: Callable[[], T]) -> T | None:
        """`read()`, or None after recording its ConfigurationError at `path`."""
        try:
            return read()
        except TreeFileError as exc:
            self.located.extend(exc.diagnostics)
        except BtCableError as exc:
            self.add(path, str(exc))
        return None

    def raise_any(self) -> None:
        if not self.located and not self.plain:
            return
        ordered = sorted(dict.fromkeys(self.located), key=lambda d: (
            d.location.file != (self.source.file if self.source else ""), d.location.file,
            d.location.line, d.location.column))
        lines = self.plain + format_diagnostics(ordered)
        raise SweepFileError(lines)

    def override_locations(self, path: KeyPath, names: list[str]) -> dict[str, Location]:
        if self.source is None:
            return {}
        return {n: self.source.key_locs[(*path, n)] for n in names
                if (*path, n) in self.source.key_locs}


def sweep_from_mapping(data: Mapping[str, Any], *, base: Path | None = None,
                       default_name: str = "sweep", where: str = "sweep",
                       allow_trial_function: bool = False) -> Sweep:
    """Validate a sweep mapping (from a file or the CLI) and load its trees.

    Every problem is collected before anything is raised: each tree is loaded even when
    other keys are wrong, and problems of values written in a file (a `SweepSource`)
    are reported at that file's line and column.

    Args:
        data: The mapping (keys as in the module docstring).
        base: Folder that relative tree paths are resolved against.
        default_name: Sweep name when the mapping has none.
        where: Prefix of messages not located in a file (the file name, "sweep").
        allow_trial_function: Let a sweep *file* name a trial function outside
            TRIAL_FUNCTIONS (a mapping built in code may always).

    Raises:
        SweepFileError: Naming every key and what was expected (a ConfigurationError).
    """
    problems = _Problems(data, where)
    for key in data:
        if key not in KEYS:
            problems.add((key,), f"unknown key '{key}'" + (did_you_mean(key, KEYS) or
                         f" (known: {', '.join(KEYS)})"), at_key=True)
    settings = _settings(data, problems, allow_trial_function)
    all_states = problems.check(("all_port_states",),
                                lambda: _bool(data.get("all_port_states", False)))
    trees = _trees(data.get("trees"), base, bool(all_states), problems)
    name = data.get("name") or default_name
    if not isinstance(name, str):
        problems.add(("name",), f"name: expected a name, got {quote(name)}")
    else:
        problems.check(("name",), lambda: check_sweep_name(name))
    axes = {}
    for key, default, known in (("port_states", ["empty", "occupied"], PORT_STATES),
                                ("env_classes", ["semi-chaotic"], ENV_CLASSES),
                                ("presets", ["small"], PRESETS)):
        axes[key] = problems.check((key,), partial(_choices, data.get(key, default), key,
                                                   known))
    seeds = problems.check(("seeds",), lambda: parse_seeds(data["seeds"])) \
        if "seeds" in data else (0,)
    problems.raise_any()  # every None above has recorded its problem
    sweep = problems.check(("trees",), lambda: Sweep(
        name=str(name), trees=trees or (), port_states=axes["port_states"] or (),
        env_classes=axes["env_classes"] or (), seeds=seeds or (), presets=axes["presets"] or (),
        settings=settings or SweepSettings()))
    problems.raise_any()
    if sweep is None:  # pragma: no cover - check() records why before returning None
        raise SweepFileError([f"{where}: invalid sweep"])
    return sweep


def _bool(value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigurationError(f"all_port_states: expected true or false, got {quote(value)}")
    return value


def _names(value: Any, key: str) -> tuple[str, ...]:
    if isinstance(value, str):
        value = [v.strip() for v in value.split(",") if v.strip()]
    if not isinstance(value, list | tuple) or not all(isinstance(v, str) for v in value):
        raise ConfigurationError(f"{key}: expected a list of names, got {quote(value)}")
    return tuple(value)


def _choices(value: Any, key: str, known: tuple[str, ...]) -> tuple[str, ...]:
    names = _names(value, key)
    check_choices(key, names, known)
    return names


def _trees(value: Any, base: Path | None, all_states: bool,
           problems: _Problems) -> tuple[TreeTask, ...] | None:
    if not isinstance(value, list) or not value:
        problems.add(("trees",), "trees: expected a non-empty list of tree files, got "
                     f"{quote(value) if value is not None else 'nothing'}")
        return None
    tasks: list[TreeTask | None] = []
    for i, item in enumerate(value):
        path: KeyPath = ("trees", i)
        if isinstance(item, str):
            tasks.append(problems.check(path, partial(
                load_tree_task, item, all_port_states=all_states, base=base)))
            continue
        if not isinstance(item, dict) or "file" not in item:
            problems.add(path, f"trees: expected a path or a mapping with `file`, got "
                         f"{quote(item)}")
            tasks.append(None)
            continue
        ok = True
        for key in item:
            if key not in _TREE_KEYS:
                ok = False
                problems.add((*path, key), f"trees: unknown key '{key}'"
                             + (did_you_mean(str(key), _TREE_KEYS)
                                or f" (known: {', '.join(_TREE_KEYS)})"), at_key=True)
        overrides = item.get("set") or {}
        if not isinstance(overrides, dict) or not all(
                isinstance(v, str | int | float | bool) for v in overrides.values()):
            ok = False
            problems.add((*path, "set"), f"trees: `set` must map parameter names to values, "
                         f"got {quote(overrides)}")
            overrides = {}
        states = item.get("port_states")
        if states is not None:
            states = problems.check((*path, "port_states"),
                                    partial(_choices, states, "port_states", PORT_STATES))
            ok = ok and states is not None
        name = item.get("name")
        if name is not None and not isinstance(name, str):
            ok = False
            problems.add((*path, "name"), f"trees: `name` must be a name, got {quote(name)}")
        texts = {str(k): str(v) for k, v in overrides.items()}
        task = problems.check((*path, "file"), partial(
            load_tree_task, str(item["file"]), name=name, overrides=texts, port_states=states,
            all_port_states=all_states, base=base,
            override_locations=problems.override_locations((*path, "set"), list(texts))))
        tasks.append(task if ok else None)
    if any(t is None for t in tasks):
        return None
    return tuple(t for t in tasks if t is not None)


def _settings(data: Mapping[str, Any], problems: _Problems,
              allow_trial_function: bool) -> SweepSettings | None:
    defaults = SweepSettings()
    clearance = problems.check(("clearance",), lambda: _sub(data, "clearance",
                                                            _CLEARANCE_KEYS)) or {}
    grid = problems.check(("grid",), lambda: _sub(data, "grid", _GRID_KEYS)) or {}
    backend = data.get("backend") or {}
    if not isinstance(backend, dict):
        problems.add(("backend",), f"backend: expected a mapping of sim options, got "
                     f"{quote(backend)}")
    values: dict[str, Any] = {}

    def read(field: str, path: KeyPath, parse: Callable[[], Any]) -> None:
        """Parse one setting and check it alone with SweepSettings' own rules."""
        def parse_and_check() -> tuple[Any]:
            value = parse()
            SweepSettings(**{field: value})
            return (value,)

        checked = problems.check(path, parse_and_check)
        if checked is None:
            failed.append(field)
        else:
            values[field] = checked[0]

    failed: list[str] = []
    read("cables", ("cables",), lambda: _opt_int(data.get("cables"), "cables"))
    read("segments", ("segments",), lambda: _opt_int(data.get("segments"), "segments"))
    read("tick_rate_hz", ("tick_rate",), lambda: _quantity(
        data.get("tick_rate", defaults.tick_rate_hz), Dimension.FREQUENCY, "tick_rate"))
    read("budget_s", ("budget",), lambda: _quantity(
        data.get("budget", defaults.budget_s), Dimension.TIME, "budget"))
    for key, dim in (("region_width", Dimension.LENGTH), ("region_height", Dimension.LENGTH),
                     ("threshold", Dimension.FRACTION)):
        read(key, ("clearance", key), partial(
            _quantity, clearance.get(key, getattr(defaults, key)), dim, f"clearance.{key}"))
    read("grid_cols", ("grid", "cols"), lambda: _opt_int(grid.get("cols", defaults.grid_cols),
                                                         "grid.cols"))
    read("grid_rows", ("grid", "rows"), lambda: _opt_int(grid.get("rows", defaults.grid_rows),
                                                         "grid.rows"))
    read("trial_function", ("trial_function",), lambda: _trial_function(
        data, problems.source is not None and "trial_function" in data
        and ("trial_function",) in problems.source.value_locs, allow_trial_function))
    if failed or not isinstance(backend, dict):
        return None
    return SweepSettings(backend=dict(backend), **values)


def _trial_function(data: Mapping[str, Any], from_file: bool, allowed: bool) -> str:
    value = data.get("trial_function", DEFAULT_TRIAL_FUNCTION)
    if not isinstance(value, str):
        raise ConfigurationError(f"trial_function: expected a name, got {quote(value)}")
    target = TRIAL_FUNCTIONS.get(value, value)
    if from_file and not allowed and target not in TRIAL_FUNCTIONS.values():
        raise ConfigurationError(
            f"trial_function {quote(value)} is not one of bt-cable's trial functions "
            f"({', '.join(TRIAL_FUNCTIONS)}): a sweep file cannot run other code unless "
            "`bt-eval run` is given --allow-trial-function")
    return target


def _sub(data: Mapping[str, Any], key: str, known: tuple[str, ...]) -> dict[str, Any]:
    value = data.get(key) or {}
    if not isinstance(value, dict):
        raise ConfigurationError(f"{key}: expected a mapping, got {quote(value)}")
    bad = sorted(set(value) - set(known))
    if bad:
        raise ConfigurationError(
            f"{key}: unknown key(s) {', '.join(map(str, bad))}; known: {', '.join(known)}")
    return value


def _opt_int(value: Any, key: str) -> int | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigurationError(f"{key}: expected an integer, got {quote(value)}")
    if not 1 <= value <= 10_000:
        raise ConfigurationError(f"{key}: expected an integer in 1..10000, got {value}")
    return value


def _quantity(value: Any, dimension: Dimension, key: str) -> float:
    try:
        return parse_quantity(value, dimension)
    except BtCableError as exc:
        raise ConfigurationError(f"{key}: {exc}") from exc
