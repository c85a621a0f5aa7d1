"""`bt-eval`: run policy sweeps over randomized scenes into a store, and report on them."""

from __future__ import annotations

import argparse
import sqlite3
import sys
from collections import Counter
from pathlib import Path
from typing import Any

from bt_cable.cli.common import (
    EXIT_OK,
    ArgParser,
    UsageError,
    error,
    parse_args,
    run_guarded,
    version_text,
)
from bt_cable.errors import ConfigurationError
from bt_cable.eval.executors import make_executor
from bt_cable.eval.report import REPORT_DIR, load_summary, write_report
from bt_cable.eval.run import run_sweep
from bt_cable.eval.store import STORE_FILE, ResultStore
from bt_cable.eval.sweep_file import SweepSource, read_sweep_file, sweep_from_mapping
from bt_cable.logs import DEFAULT_LEVEL, LOG_LEVELS, configure_logging
from bt_cable.task import ENV_CLASSES, PORT_STATES

PROG = "bt-eval"


def build_parser() -> argparse.ArgumentParser:
    """The `bt-eval` argument parser (subcommands run, report, status)."""
    parser = ArgParser(prog=PROG, description="Evaluate behaviour-tree policies over "
                     "randomized sim scenes, resumably, and report clearance statistics.",
                     epilog="Exit status: 0 done, 1 interrupted or internal error, "
                     "2 bad input.")
    parser.add_argument("--version", action="version", version=version_text(PROG))
    level_help = ("what the bt_cable loggers (sweep workers too) print to stderr "
                  "(default warning); before or after the subcommand")
    parser.add_argument("--log-level", choices=LOG_LEVELS, default=DEFAULT_LEVEL,
                        help=level_help)
    # After the subcommand too: there it is set only when given (SUPPRESS keeps the one
    # given before the subcommand otherwise).
    level = ArgParser(add_help=False)
    level.add_argument("--log-level", choices=LOG_LEVELS, default=argparse.SUPPRESS,
                       help=level_help)
    sub = parser.add_subparsers(dest="command", parser_class=ArgParser, required=True)
    run = sub.add_parser(
        "run", parents=[level], help="run a sweep (skips trials already in the store)",
        description="Run trees x port states x classes x seeds x presets. A tree whose "
        "file stem ends in _empty or _occupied runs only on that port state "
        "(--all-port-states: on every one). Flags override the sweep file.")
    run.add_argument("sweep_file", nargs="?", type=Path, metavar="SWEEP.yaml",
                     help="sweep file (see bt_cable/eval/sweep_file.py)")
    run.add_argument("--out", type=Path, required=True, metavar="RUN",
                     help="run folder; its store is RUN/eval.sqlite")
    run.add_argument("--name", help="sweep name in the store (default: the file's, else the "
                     "run folder's name)")
    axes = run.add_argument_group("sweep axes")
    axes.add_argument("--trees", nargs="+", metavar="TREE",
                      help="tree files or packaged tree names (p1_empty, ...)")
    axes.add_argument("--port-states", metavar="LIST",
                      help=f"comma-separated: {','.join(PORT_STATES)} (default both)")
    axes.add_argument("--env-classes", metavar="LIST",
                      help=f"comma-separated: {','.join(ENV_CLASSES)} (default semi-chaotic)")
    axes.add_argument("--seeds", metavar="SEEDS", help="START:STOP (end excluded), "
                      "START:STOP:STEP or a comma list (default 0)")
    axes.add_argument("--scene", metavar="PRESETS", help="scene preset(s): small, default "
                      "(comma-separated; default small)")
    axes.add_argument("--all-port-states", action="store_true", default=None,
                      help="run port-specific trees on every port state")
    trial = run.add_argument_group("trial settings")
    trial.add_argument("--cables", type=int, metavar="N", help="cables per scene (override)")
    trial.add_argument("--segments", type=int, metavar="N", help="segments per cable")
    trial.add_argument("--tick-rate", type=float, metavar="HZ", help="tick rate (default 50)")
    trial.add_argument("--budget", type=float, metavar="S",
                       help="backend time per trial [s] (default 60)")
    trial.add_argument("--threshold", type=float, metavar="F",
                       help="occlusion threshold o_th as a fraction (default 0.01)")
    execution = run.add_argument_group("execution")
    execution.add_argument("--executor", choices=("local", "ray", "serial"), default="local",
                           help="local process pool (default), ray, or serial in process")
    execution.add_argument("--jobs", type=int, metavar="N",
                           help="local workers (default: all cores); ray: local CPUs")
    execution.add_argument("--address", metavar="ADDR",
                           help="ray cluster address (default: start a local instance)")
    execution.add_argument("--start-method", choices=("spawn", "forkserver"), default="spawn",
                           help="local worker start method (default spawn)")
    execution.add_argument("--allow-trial-function", action="store_true",
                           help="let the sweep file's trial_function name code outside "
                                "bt-cable's own trial functions (it is imported and run)")
    execution.add_argument("--retry-errors", action="store_true",
                           help="run the sweep's 'error' trials again")
    execution.add_argument("--keep-runs", action="store_true",
                           help="keep each trial's run folder under RUN/trials/ (replay with "
                                "bt-view; the report links them)")
    execution.add_argument("--progress-every", type=int, metavar="N",
                           help="trials between progress lines when stderr is not a terminal")
    run.add_argument("--debug", action="store_true", help="show tracebacks")

    report = sub.add_parser("report", parents=[level],
                            help="write report.md/.html/.json and figures")
    report.add_argument("run", type=Path, metavar="RUN", help="run folder (or store file)")
    report.add_argument("--sweep", help="sweep name (needed when the store holds several)")
    report.add_argument("--out", type=Path, metavar="DIR", help="default RUN/report")
    report.add_argument("--max-threshold", type=float, default=0.10, metavar="F",
                        help="largest o_th of the sensitivity curves (default 0.10)")
    report.add_argument("--no-figures", action="store_true", help="tables only")
    report.add_argument("--debug", action="store_true", help="show tracebacks")

    status = sub.add_parser("status", parents=[level],
                            help="trials recorded per sweep and outcome")
    status.add_argument("run", type=Path, metavar="RUN", help="run folder (or store file)")
    status.add_argument("--debug", action="store_true", help="show tracebacks")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of `bt-eval`; returns the exit status."""
    args_list = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args_list
    parser = build_parser()
    parsed = parse_args(parser, args_list, PROG)
    if isinstance(parsed, int):
        return parsed
    args = parsed
    configure_logging(args.log_level, PROG)
    return run_guarded(
        PROG, lambda: _command(args), debug=debug,
        interrupted="interrupted (finished trials are in the store; run again to resume)")


def _command(args: argparse.Namespace) -> int:
    try:
        if args.command == "run":
            return _run(args)
        if args.command == "report":
            return _report(args)
        return _status(args)
    except sqlite3.DatabaseError as exc:  # damage found while reading, past the open check
        raise ConfigurationError(
            f"the result store is damaged ({exc}); move it aside and run the sweep again, "
            "or salvage the readable rows with `sqlite3 <store> .recover`") from exc


def _error(message: str, status: int) -> int:
    return error(PROG, message, status)


def sweep_mapping(args: argparse.Namespace) -> tuple[dict[str, Any], Path | None]:
    """The sweep mapping of the file (if any) with the flags laid over it."""
    data: dict[str, Any] = {}
    base: Path | None = None
    if args.sweep_file is not None:
        data = read_sweep_file(args.sweep_file)
        base = args.sweep_file.resolve().parent
    data.pop("bt_eval", None)
    flags = {"name": args.name, "trees": args.trees, "port_states": args.port_states,
             "env_classes": args.env_classes, "seeds": args.seeds, "presets": args.scene,
             "all_port_states": args.all_port_states, "cables": args.cables,
             "segments": args.segments, "tick_rate": args.tick_rate, "budget": args.budget}
    given = {k: v for k, v in flags.items() if v is not None}
    if isinstance(data, SweepSource):
        for key in given:
            data.forget(key)  # the flag's value is not in the file: no file location
        if args.threshold is not None:
            data.forget("clearance")
    data.update(given)
    if args.threshold is not None:
        clearance = data.get("clearance")
        data["clearance"] = {**(clearance if isinstance(clearance, dict) else {}),
                             "threshold": args.threshold}
    if "trees" not in data:
        raise UsageError("no trees: give a sweep file or --trees")
    return data, base


def _run(args: argparse.Namespace) -> int:
    data, base = sweep_mapping(args)
    where = str(args.sweep_file) if args.sweep_file is not None else "sweep"
    sweep = sweep_from_mapping(data, base=base, default_name=args.out.resolve().name,
                               where=where, allow_trial_function=args.allow_trial_function)
    executor = make_executor(args.executor, jobs=args.jobs, address=args.address,
                             start_method=args.start_method)
    summary = run_sweep(sweep, args.out, executor, keep_runs=args.keep_runs,
                        progress_every=args.progress_every,
                        retry_errors=args.retry_errors)
    print(f"{PROG}: {summary.ran} trial(s) run, {summary.skipped} already recorded, "
          f"{summary.errors} error(s), {summary.wall_s:.1f} s; store: "
          f"{args.out / 'eval.sqlite'}; report: {PROG} report {args.out}", file=sys.stderr)
    return EXIT_OK


def _report(args: argparse.Namespace) -> int:
    if not 0.0 < args.max_threshold <= 1.0:
        raise UsageError(f"--max-threshold must be in (0, 1], got {args.max_threshold}")
    summary = load_summary(args.run, args.sweep, args.max_threshold)
    base = args.run if args.run.is_dir() else args.run.parent
    files = write_report(summary, args.out or base / REPORT_DIR, figures=not args.no_figures)
    print(f"{PROG}: report of {summary.trials} trials: {files.markdown}, {files.html}, "
          f"{files.json}, {len(files.figures)} figure(s)")
    return EXIT_OK


def _status(args: argparse.Namespace) -> int:


    path = args.run / STORE_FILE if args.run.is_dir() else args.run
    if not path.is_file() and args.run.is_dir():
        return _status_without_store(args.run)
    if not path.is_file():
        raise ConfigurationError(f"no result store at {path}")
    with ResultStore(path, readonly=True) as store:
        for name in store.sweeps():
            spec = store.sweep_spec(name)
            records = store.records(name)
            outcomes = Counter(r.outcome for r in records)
            print(f"{name}: {len(records)} trials recorded "
                  f"({', '.join(f'{k} {v}' for k, v in sorted(outcomes.items()))}); "
                  f"{len({r.key.tree for r in records})} trees, "
                  f"{len({r.key.seed for r in records})} seeds"
                  + (f" of {len(spec['seeds'])}" if "seeds" in spec else ""))
    return EXIT_OK


def _status_without_store(folder: Path) -> int:
    """A folder without a store: its sweep files and the trials each plans, or what it
    holds when it is not a sweep (a published result measured by a script)."""
    sweeps = []
    for path in sorted(folder.glob("*.yaml")):
        try:
            source = read_sweep_file(path)
        except ConfigurationError:
            continue  # not a sweep file (a tree, a cell)
        sweeps.append((path, sweep_from_mapping(source, base=path.parent,
                                                default_name=path.stem, where=str(path))))
    if not sweeps:
        files = ", ".join(sorted(p.name for p in folder.iterdir() if not p.name.startswith(".")))
        print(f"{folder}: no bt-eval store ({STORE_FILE}) and no sweep files; not a "
              f"sweep result" + (f" (holds {files})" if files else " (empty)"))
        return EXIT_OK
    for path, sweep in sweeps:
        print(f"{sweep.name}: no trials recorded yet ({len(sweep.keys())} planned by {path}); "
              f"run them with: bt-eval run {path} --out {folder}")
    return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
