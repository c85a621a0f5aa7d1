"""Run UR controller emulators: `python -m bt_cable.robots.hardware.emulator --host 127.0.0.2`."""

from __future__ import annotations

import argparse
import logging
import signal
import sys
import threading
import time
from collections.abc import Sequence

import numpy as np

from bt_cable.robots.hardware.emulator.controller import EmulatorError, UrControllerEmulator


def build_parser() -> argparse.ArgumentParser:
    """The command-line parser."""
    parser = argparse.ArgumentParser(
        prog="python -m bt_cable.robots.hardware.emulator",
        description="Emulate UR5e controllers on loopback addresses (RTDE 30004, dashboard "
                    "29999, script ports 30001-30003) for the real ur_rtde client.")
    parser.add_argument("--host", action="append", default=None,
                        help="loopback address to serve on; repeat for several arms "
                             "(default 127.0.0.1)")
    parser.add_argument("--q-init", type=float, nargs=6, default=None, metavar="Q",
                        help="initial joint positions [rad]")
    parser.add_argument("--duration", type=float, default=None,
                        help="stop after this many seconds (default: until Ctrl-C)")
    parser.add_argument("--verbose", action="store_true", help="log every event")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Serve until interrupted; returns the exit status."""
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(asctime)s %(name)s: %(message)s")
    hosts = args.host or ["127.0.0.1"]
    emulators: list[UrControllerEmulator] = []
    try:
        for host in hosts:
            q0 = None if args.q_init is None else np.array(args.q_init)
            emulators.append(UrControllerEmulator(host, q_init=q0).start())
            print(f"UR controller emulator on {host}: RTDE 30004, dashboard 29999, "
                  f"script 30001-30003", flush=True)
    except EmulatorError as exc:
        for e in emulators:
            e.close()
        print(f"emulator: error: {exc}", file=sys.stderr)
        return 2
    done = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: done.set())
    signal.signal(signal.SIGTERM, lambda *_: done.set())
    start = time.monotonic()
    seen = [0] * len(emulators)
    while not done.wait(0.2):
        for i, e in enumerate(emulators):
            events = e.events()
            for ev in events[seen[i]:]:
                print(f"[{e.host} {ev.time:9.3f} s] {ev.kind}: {ev.detail}", flush=True)
            seen[i] = len(events)
        if args.duration is not None and time.monotonic() - start >= args.duration:
            break
    for e in emulators:
        e.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
