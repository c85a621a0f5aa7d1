"""`bt-view`: replay a run folder in the browser (tree, time scrubber, node panel, images)."""

from __future__ import annotations

import argparse
import sys
import webbrowser
from pathlib import Path

from bt_cable.cli.common import EXIT_OK, ArgParser, parse_args, run_guarded
from bt_cable.view.options import port_number
from bt_cable.view.server import DEFAULT_HOST, DEFAULT_PORT, ReplaySource, ViewServer, is_loopback

PROG = "bt-view"


def build_parser() -> argparse.ArgumentParser:
    """The `bt-view` argument parser."""
    parser = ArgParser(
        prog=PROG,
        description="Replay a bt-cable run folder in a local web page: the tree coloured by "
                    "status over a time scrubber, each node's parameters, reason and "
                    "evidence, camera images, videos and the operator's answers.",
        epilog="Exit status: 0 after Ctrl-C, 2 bad input (no run folder, port in use).",
    )
    parser.add_argument("run", type=Path, metavar="RUN_DIR",
                        help="run folder written by bt-run (holds record.json)")
    parser.add_argument("--port", type=port_number, default=DEFAULT_PORT,
                        help=f"TCP port (default {DEFAULT_PORT}; 0 picks a free one)")
    parser.add_argument("--host", default=None, metavar="ADDRESS",
                        help=f"interface to serve on (default {DEFAULT_HOST}, this machine "
                             "only; name another address to let other machines see the run)")
    parser.add_argument("--open", action="store_true", help="open the page in a web browser")
    parser.add_argument("--debug", action="store_true", help="show tracebacks")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of `bt-view`; returns the exit status."""
    parser = build_parser()
    debug = "--debug" in (sys.argv[1:] if argv is None else argv)
    parsed = parse_args(parser, argv, PROG)
    if isinstance(parsed, int):
        return parsed
    args = parsed
    return run_guarded(PROG, lambda: _serve(args), debug=debug, interrupted="stopped")


def _serve(args: argparse.Namespace) -> int:
    source = ReplaySource(args.run)
    server = ViewServer(source, host=args.host or DEFAULT_HOST, port=args.port)
    print(f"{PROG}: replaying {args.run} at {server.url} (Ctrl-C to stop)", flush=True)
    if not is_loopback(server.host):
        print(f"{PROG}: note: serving on {server.host}: every machine that reaches it can "
              "read this run folder's record, images and videos", file=sys.stderr)
    if args.open:
        webbrowser.open(server.url)
    try:
        server.serve_forever()
    except KeyboardInterrupt:
        print(f"{PROG}: stopped", file=sys.stderr)
    finally:
        server.close()
    return EXIT_OK


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
