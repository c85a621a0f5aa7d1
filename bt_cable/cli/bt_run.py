"""`bt-run`: check, list, describe and run behaviour-tree files against a backend."""

from __future__ import annotations

import argparse
import json
import sys
import traceback
from collections.abc import Sequence
from datetime import UTC, datetime
from pathlib import Path
from typing import Any, TextIO

from bt_cable.autonomy import AUTONOMY_CHOICES, apply_autonomy
from bt_cable.backends import (
    BackendOptions,
    check_backend_options,
    resolve_backend,
)
from bt_cable.cli.common import (
    EXIT_FAILED,
    EXIT_OK,
    EXIT_USAGE,
    ArgParser,
    UsageError,
    choose_gl_backend,
    error,
    parse_args,
    print_diagnostics,
    run_guarded,
    version_text,
)
from bt_cable.errors import BackendError, BtCableError, ConfigurationError, InputFileError
from bt_cable.exchange.commands import export_command, import_command
from bt_cable.exchange.groot2 import Groot2Publisher
from bt_cable.language.builder import build_tree
from bt_cable.language.catalogue import format_catalogue
from bt_cable.language.loader import check_tree, load_tree, parse_set_option
from bt_cable.language.schema import json_schema
from bt_cable.limits import MAX_SEED
from bt_cable.logs import DEFAULT_LEVEL, LOG_LEVELS, configure_logging
from bt_cable.node_meta import meta_of
from bt_cable.nodes import default_registry
from bt_cable.operator_channels import (
    AUDIT_FILE,
    OPERATOR_CHOICES,
    AuditedOperator,
    default_operator_spec,
    make_operator,
)
from bt_cable.recording.attribution import format_attribution
from bt_cable.recording.recorder import Recorders
from bt_cable.recording.render_text import GLYPHS, colour_enabled, render_text
from bt_cable.recording.run_folder import SNAPSHOT_MODES, RunFolder
from bt_cable.recording.snapshot import TickTracker
from bt_cable.recording.tick_log import TickEvent
from bt_cable.robots.interface import Cell
from bt_cable.runner import DEFAULT_BUDGET_S, RunRecord, stop_requested, stop_signals
from bt_cable.task import ENV_CLASSES, PORT_STATES
from bt_cable.trial import TrialResult, run_trial
from bt_cable.view.options import ViewSession, add_view_arguments, check_view_options, draw_trees
from bt_cable.view.server import DEFAULT_PORT as VIEW_PORT
from bt_cable.view.server import is_loopback

PROG = "bt-run"
GROOT2_PORT = 1667  # BT.CPP's Groot2Publisher default
GROOT2_HOST = "127.0.0.1"
#: Options whose value is an optional port: `--groot2 TREE` leaves TREE a tree file.
OPTIONAL_PORTS = {"--groot2": GROOT2_PORT, "--view": VIEW_PORT}
SCENE_PRESETS = ("small", "default")  # sim/scene/cell.py's PRESETS (a test keeps them equal)


def build_parser() -> argparse.ArgumentParser:
    """The `bt-run` argument parser."""
    parser = ArgParser(
        prog=PROG,
        description="Check or run bt-cable behaviour-tree files (YAML) against a backend.",
        epilog="Exit status: 0 success, 1 a run did not succeed, 2 bad input.",
    )
    parser.add_argument("trees", nargs="*", metavar="TREE", help="tree file(s) (.yaml)")
    parser.add_argument("--backend", default="sim", help="backend: sim or hardware (default sim)")
    parser.add_argument("--version", action="version", version=version_text(PROG))
    mode = parser.add_argument_group("modes (no run)")
    mode.add_argument("--check", action="store_true",
                      help="validate the trees and exit (0 all valid, 2 otherwise)")
    mode.add_argument("--list-nodes", action="store_true",
                      help="print the catalogue of node types and their parameters")
    mode.add_argument("--schema", action="store_true",
                      help="print the JSON schema of tree files")
    mode.add_argument("--export-xml", action="store_true",
                      help="write TREE as BehaviorTree.CPP 4 XML (to --out FILE or stdout)")
    mode.add_argument("--import-xml", action="store_true",
                      help="convert a BehaviorTree.CPP XML file (TREE) to a bt-cable YAML tree "
                           "(to --out FILE.yaml or stdout) and validate it")
    tree = parser.add_argument_group("tree")
    tree.add_argument("--set", action="append", default=[], metavar="K=V",
                      help="override a tree parameter, e.g. --set comb.length=4cm (repeatable)")
    scene = parser.add_argument_group("backend")
    scene.add_argument("--seed", type=_seed, default=0,
                       help=f"random seed, 0 to {MAX_SEED} (default 0)")
    scene.add_argument("--scene", metavar="PRESET",
                       help=f"sim scene preset: {' or '.join(SCENE_PRESETS)} (default "
                            f"{SCENE_PRESETS[-1]})")
    scene.add_argument("--cables", type=_positive_int, metavar="N", help="number of cables")
    scene.add_argument("--segments", type=_positive_int, metavar="N",
                       help="segments per cable")
    scene.add_argument("--port-state", choices=PORT_STATES, help="target port empty or occupied")
    scene.add_argument("--env-class", choices=ENV_CLASSES, help="clutter class")
    scene.add_argument("--cell", type=Path, metavar="FILE",
                       help="hardware cell configuration (YAML, see examples/cell.yaml), for "
                            "--backend hardware and --dry-run")
    scene.add_argument("--dry-run", action="store_true",
                       help="tick the tree in sim under the --cell file's geometry and safety "
                            "limits, checking every command; exit 1 if any would be refused")
    run = parser.add_argument_group("run")
    run.add_argument("--out", type=Path, metavar="DIR",
                     help="run folder (default runs/<UTC time>-<tree>-seed<N>)")
    run.add_argument("--tick-rate", type=_positive_float, default=50.0, metavar="HZ",
                     help="ticks per second of backend time (default 50)")
    run.add_argument("--budget", type=_positive_float, default=DEFAULT_BUDGET_S, metavar="S",
                     help=f"most backend time per run [s] (default {DEFAULT_BUDGET_S:g})")
    run.add_argument("--snapshots", choices=SNAPSHOT_MODES, default="end",
                     help="rendered snapshots: at every leaf change, at the end (default), none")
    run.add_argument("--operator", type=_operator_spec, metavar="CHANNEL",
                     help=f"who answers operator questions: {', '.join(OPERATOR_CHOICES)} "
                          "(default terminal when stdin is a TTY, else auto-abort)")
    run.add_argument("--autonomy", choices=AUTONOMY_CHOICES, metavar="LEVEL",
                     help=f"autonomy level ({', '.join(AUTONOMY_CHOICES)}): leaves needing a "
                          "higher level ask the operator before acting (default: none ask)")
    run.add_argument("--groot2", type=_tcp_port, nargs="?", const=GROOT2_PORT, metavar="PORT",
                     help="publish the running tree over Groot2's protocol (BT.CPP's "
                          f"Groot2Publisher) on PORT and PORT+1 (default {GROOT2_PORT}), for "
                          "Groot2 or btview; PORT only when the next word starts with a digit "
                          "(--groot2 TREE reads TREE as a tree file)")
    run.add_argument("--groot2-host", metavar="ADDRESS",
                     help=f"interface the Groot2 publisher binds (default {GROOT2_HOST}, this "
                          "machine only; '*' for every interface, as BT.CPP binds)")
    run.add_argument("--debug", action="store_true", help="show tracebacks")
    parser.add_argument("--log-level", choices=LOG_LEVELS, default=DEFAULT_LEVEL,
                        help="what the bt_cable loggers print to stderr (default warning); "
                             "the run's transcript is printed whatever the level")
    add_view_arguments(parser)
    return parser


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return value


def _tcp_port(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a TCP port, got {text!r}") from None
    if not 1 <= value <= 65534:  # PORT + 1 is bound too
        raise argparse.ArgumentTypeError(f"a port must be in 1..65534, got {text}")
    return value


def _seed(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer seed, got {text!r}") from None
    if not 0 <= value <= MAX_SEED:
        raise argparse.ArgumentTypeError(f"a seed must be in 0..{MAX_SEED}, got {text}")
    return value


def _operator_spec(text: str) -> str:
    try:
        make_operator(text)  # validates (reads a script file); the run builds its own
    except ConfigurationError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def _positive_float(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def main(argv: list[str] | None = None) -> int:
    """Entry point of `bt-run`; returns the exit status."""
    parser = build_parser()
    argv = optional_ports(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in argv
    parsed = parse_args(parser, argv, PROG, intermixed=True)
    if isinstance(parsed, int):
        return parsed
    args = parsed
    configure_logging(args.log_level, PROG)
    with stop_signals():  # SIGTERM and SIGHUP end a run as Ctrl-C does
        return run_guarded(PROG, lambda: _dispatch(args), debug=debug)


def optional_ports(argv: Sequence[str]) -> list[str]:
    """`argv` with `--groot2` / `--view` given their default port where the word after
    them does not start with a digit (argparse would read a tree file there as the
    port); a word that does is the port, checked ("0.0.0.0:8000" is refused)."""
    out = list(argv)
    for n, word in enumerate(out):
        if word == "--":
            break
        if word in OPTIONAL_PORTS and (n + 1 == len(out) or not out[n + 1][:1].isdigit()):
            out[n] = f"{word}={OPTIONAL_PORTS[word]}"
    return out


def _error(message: str, status: int) -> int:
    return error(PROG, message, status)


def _dispatch(args: argparse.Namespace) -> int:

    if args.list_nodes or args.schema:
        registry = default_registry()
        if args.list_nodes:
            sys.stdout.write(format_catalogue(registry))
        if args.schema:
            print(json.dumps(json_schema(registry), indent=2))
        return EXIT_OK
    if not args.trees:
        raise UsageError("no tree file given (or use --list-nodes / --schema)")
    if args.export_xml or args.import_xml:
        if args.import_xml:
            return import_command(args.trees, args.out)
        overrides = dict(parse_set_option(text) for text in args.set)
        return export_command(args.trees, overrides, args.out)
    check_view_options(args)
    if args.groot2_host is not None and args.groot2 is None:
        raise UsageError("--groot2-host goes with --groot2 [PORT]")
    if args.draw:
        return draw_trees(args.trees, args.set, args.out)

    overrides = dict(parse_set_option(text) for text in args.set)
    bad_cell = _check_cell_options(args)  # --check validates --cell too
    if args.check:
        return max(_check(args.trees, overrides), bad_cell or EXIT_OK)
    if bad_cell is not None:
        return bad_cell
    if args.backend == "sim" or args.dry_run:
        note = choose_gl_backend()
        if note:
            print(f"{PROG}: {note}", file=sys.stderr, flush=True)
    statuses = []
    for tree in args.trees:
        if stop_requested() is not None:  # stopped by a signal: start no other run
            break
        statuses.append(_run_one(Path(tree), args, overrides, len(args.trees) > 1))
    return max(statuses, default=EXIT_FAILED)


def _check(trees: Sequence[str], overrides: dict[str, str]) -> int:
    status = EXIT_OK
    for tree in trees:
        diagnostics = check_tree(tree, overrides or None)
        if diagnostics:
            status = EXIT_USAGE
            print_diagnostics(None, diagnostics)
        else:
            print(f"ok: {tree}")
    return status


def _check_cell_options(args: argparse.Namespace) -> int | None:
    """Validate --cell / --dry-run and the cell file before anything runs.

    Returns:
        EXIT_USAGE after printing each located problem of the cell file, else None.
    """
    if args.dry_run and args.cell is None:
        raise UsageError("--dry-run needs the hardware cell configuration: --cell FILE")
    if args.dry_run and args.backend not in ("sim", "hardware"):
        raise UsageError(f"--dry-run runs the hardware configuration in sim; --backend "
                         f"{args.backend} cannot be combined with it")
    if args.cell is not None and not args.dry_run and args.backend != "hardware":
        raise UsageError("--cell is for --backend hardware (or --dry-run)")
    if args.cell is not None:
        try:  # the hardware backend reads the file: the CLI imports no backend itself
            check_backend_options("hardware", BackendOptions(extra={"cell_config": str(args.cell)}))
        except InputFileError as exc:
            print_diagnostics(PROG, exc.diagnostics)
            return EXIT_USAGE
    if args.dry_run:
        args.backend = "hardware"
    return None


def _backend_flags(args: argparse.Namespace) -> str:
    """The backend options given on the command line, as typed ("--scene huge ...")."""
    flags = [("--scene", args.scene), ("--cables", args.cables), ("--segments", args.segments),
             ("--port-state", args.port_state), ("--env-class", args.env_class),
             ("--cell", args.cell)]
    return " ".join(f"{flag} {value}" for flag, value in flags if value is not None)


def _cell_extra(args: argparse.Namespace) -> dict[str, Any]:
    if args.cell is None:
        return {}
    extra: dict[str, Any] = {"cell_config": str(args.cell)}
    if args.dry_run:
        extra["dry_run"] = True
    return extra


def _dry_run_report(cell: Cell, stream: TextIO) -> int:
    """Print the dry run's violations and notes; the number of violations."""
    report = cell.describe().get("dry_run", {})
    violations = report.get("violations", [])
    for note in report.get("notes", []):
        print(f"dry run: note: {note}", file=stream)
    for v in violations:
        print(f"dry run: violation at {v['time']:.2f} s: {v['message']}", file=stream)
    verdict = (f"{len(violations)} command(s) would be refused by the real cell"
               if violations else "every command stayed inside the safety envelope")
    print(f"dry run: {verdict}", file=stream, flush=True)
    return len(violations)


def _run_one(tree: Path, args: argparse.Namespace, overrides: dict[str, str],
             several: bool) -> int:
    spec = load_tree(tree, overrides or None)
    root = build_tree(spec)
    factory = resolve_backend(args.backend)
    out = _run_dir(args.out, tree, args.seed, several)
    options = BackendOptions(
        seed=args.seed, scene=args.scene, cables=args.cables, segments=args.segments,
        port_state=args.port_state, env_class=args.env_class, rate_hz=args.tick_rate,
        out_dir=out, extra=_cell_extra(args),
    )
    try:  # bad input is refused before the run folder exists
        check_backend_options(args.backend, options)
    except BtCableError as exc:
        given = _backend_flags(args)
        return _error(f"backend {args.backend!r} refuses its options"
                      + (f" ({given})" if given else "") + f": {exc}", EXIT_USAGE)
    metadata: dict[str, Any] = {
        "tree_file": str(tree), "tree_name": spec.name, "tree_doc": spec.doc,
        "params": dict(spec.params), "overrides": dict(overrides), "seed": args.seed,
        "backend": args.backend, "backend_options": options.to_dict(),
        "tick_rate_hz": args.tick_rate, "budget_s": args.budget, "snapshots": args.snapshots,
        "argv": sys.argv[1:], "operator": args.operator,
        "autonomy": args.autonomy or spec.autonomy,
    }
    created = not out.exists()
    try:
        folder = RunFolder(out, snapshots=args.snapshots, metadata=metadata, title=spec.name)
    except OSError as exc:
        return _error(f"cannot write the run folder {out}: {exc.strerror or exc}", EXIT_USAGE)
    where = ("sim under the hardware cell's safety envelope (dry run)" if args.dry_run
             else args.backend)
    print(f"{PROG}: running {tree} on {where} (seed {args.seed}) -> {out}", flush=True)
    try:
        cell = factory(options)
    except Exception as exc:
        if created and not any(out.iterdir()):
            out.rmdir()  # no run started: leave no empty run folder behind
        if isinstance(exc, BtCableError):
            return _error(f"backend {args.backend!r} failed to start: {exc}", EXIT_FAILED)
        if args.debug:
            traceback.print_exc()
        return _error(f"backend {args.backend!r} failed to start: {type(exc).__name__}: {exc}",
                      EXIT_FAILED)
    if not isinstance(cell, Cell):
        raise BackendError(f"backend {args.backend!r} returned {type(cell).__name__}, "
                           "not a robots.interface.Cell")
    operator: AuditedOperator | None = None
    view: ViewSession | None = None
    groot2 = None
    try:
        operator = _operator(args, root, cell, out, spec.autonomy)
        progress = ProgressPrinter(sys.stdout)
        view = ViewSession(args, out, spec.name, cell)
        if args.groot2 is not None:
            host = args.groot2_host or GROOT2_HOST
            groot2 = Groot2Publisher(spec, args.groot2, host=host)
            groot2.start()
            print(f"{PROG}: Groot2 publisher on {host} port {args.groot2} (watch with: btview "
                  f"--port {args.groot2})", flush=True)
            if not is_loopback(host):
                print(f"{PROG}: note: the Groot2 publisher binds {host}: every machine that "
                      "reaches it can follow the run", file=sys.stderr)
        trial = run_trial(root, cell, folder=out,
                          # Groot2 before the progress lines: what is printed is served
                          recorder=Recorders(folder, *([groot2] if groot2 is not None else []),
                                             progress, *view.recorders),
                          tick_rate_hz=args.tick_rate, budget_s=args.budget, operator=operator)
        record = trial.record
    finally:
        if groot2 is not None:
            groot2.close()
        if view is not None:
            view.close()
        if operator is not None:
            operator.close()
        try:
            cell.close()
        except Exception as exc:  # a failing close must not hide the run's result
            print(f"{PROG}: warning: closing the backend: {type(exc).__name__}: {exc}",
                  file=sys.stderr)
    _summary(record, folder, sys.stdout, debug=args.debug, trial=trial)
    if args.dry_run and _dry_run_report(cell, sys.stdout):
        return EXIT_FAILED
    return EXIT_OK if record.ok else EXIT_FAILED


def _operator(args: argparse.Namespace, root: Any, cell: Cell, out: Path,
              tree_autonomy: str | None = None) -> AuditedOperator:
    """The run's operator channel, audited to the run folder; applies the autonomy level
    (`--autonomy`, else the tree file's `autonomy:`)."""
    spec, note = (args.operator, "") if args.operator else default_operator_spec()
    level = args.autonomy or tree_autonomy  # the command line overrides the tree file
    asking = apply_autonomy(root, level) if level else 0
    if note and (asking or _has_operator_leaf(root)):  # no notice where nothing asks
        print(f"{PROG}: {note}", flush=True)
    operator = AuditedOperator(make_operator(spec, clock=cell.clock), out / AUDIT_FILE,
                               clock=cell.clock)
    if level:
        print(f"{PROG}: autonomy {level}: {asking} leaf(s) ask the operator ({spec}) "
              "before acting", flush=True)
    return operator


OPERATOR_LEAVES = ("EscalateToOperator", "RecoverArm")  # the leaves that ask a person


def _has_operator_leaf(root: Any) -> bool:
    """Whether the built tree holds a leaf that asks the operator."""
    return any((meta := meta_of(node)) is not None and meta.node_type in OPERATOR_LEAVES
               for node in root.iterate())


def _run_dir(out: Path | None, tree: Path, seed: int, several: bool) -> Path:
    if out is not None:
        return out / tree.stem if several else out
    stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
    base = Path("runs") / f"{stamp}-{tree.stem}-seed{seed}"
    path, n = base, 2
    while path.exists():
        path = base.with_name(f"{base.name}-{n}")
        n += 1
    return path


def _summary(record: RunRecord, folder: RunFolder, stream: TextIO, *, debug: bool,
             trial: TrialResult | None = None) -> None:
    show_reason = record.reason and not record.attribution.note and record.outcome != "failure"
    if folder.final_snapshot is not None:  # the tree as it was visited, failures in red
        stream.write(render_text(folder.final_snapshot, colour=colour_enabled(stream)))
        stream.write("\n")
    clock = ""
    if folder.final_snapshot is not None:  # the snapshot's clock: t of the first and last tick
        end = folder.final_snapshot.time
        clock = f" (t = {end - record.duration_s:.2f} .. {end:.2f} s)"
    lines = [f"outcome: {record.outcome}"
             + (f" ({record.reason})" if show_reason else "")
             + f"  [{record.ticks} ticks, {record.duration_s:.2f} s backend time{clock}, "
               f"{record.wall_s:.2f} s wall]"]
    if not record.ok:
        text = format_attribution(record.attribution, verbose=True)
        if text:
            lines.append(text)
        if record.error is not None and debug:
            lines.append(record.error.traceback.rstrip())
    for problem in record.stop_errors:
        lines.append(f"warning: {problem}")
    if trial is not None and trial.clearance is not None:
        c = trial.clearance
        verdict = "cleared" if c.cleared else "not cleared"
        lines.append(f"clearance: {c.before:.2%} -> {c.after:.2%} of the region occluded "
                     f"({verdict}, o_th {c.settings.threshold:.0%})")
    if folder.svg_path.exists():
        lines.append(f"snapshot: {folder.svg_path}")
    lines.append(f"run folder: {folder.path}")
    print("\n".join(lines), file=stream, flush=True)


class ProgressPrinter:
    """A recorder printing one line as each leaf starts or finishes."""

    def __init__(self, stream: TextIO) -> None:
        self.stream = stream
        self.colour = colour_enabled(stream)
        self._tracker: TickTracker | None = None

    def start(self, tracker: TickTracker) -> None:
        self._tracker = tracker

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        if not events or self._tracker is None:
            return
        by_path = self._tracker.index.by_path
        for event in events:
            info = by_path.get(event.path)
            if info is None or not info.is_leaf:
                continue
            line = self._line(event)
            if line:
                print(line, file=self.stream, flush=True)

    def finish(self, record: RunRecord) -> None:
        """Nothing to do: the summary is printed by the CLI."""

    def _line(self, event: TickEvent) -> str:
        if event.interrupted:
            glyph, what, code = "■", "interrupted", "33"
        elif event.new == "RUNNING":
            glyph, what, code = GLYPHS["RUNNING"], "started", "34"
        elif event.new == "SUCCESS":
            glyph, what, code = GLYPHS["SUCCESS"], event.reason or event.feedback or "done", "32"
        elif event.new == "FAILURE":
            glyph, what, code = GLYPHS["FAILURE"], event.reason or event.feedback or "failed", "31"
        else:
            return ""
        text = f"[{event.time:8.2f} s] {glyph} {event.path}: {what}"
        return f"\x1b[{code}m{text}\x1b[0m" if self.colour else text


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
