"""Benchmark: what a servo cycle's reads cost through `RtdeClient` (ur_rtde in a child process).

`UrRtdeArm` reads eight values from its receive interface every 2 ms servo cycle; since
the interfaces run in child processes (robots/hardware/rtde_client.py) that is one
exchange over a pipe. This times that exchange against the same eight calls made
in-process on the same stand-in object (the baseline, the cost before the change),
interleaved in one process. The stand-in answers at once, so the numbers are the
transport's own cost, not a controller's. No ur_rtde or controller needed.

Run: `.venv/bin/python bench/bench_rtde_client.py [--calls N]` (prints a Markdown row).
"""

from __future__ import annotations

import argparse
import datetime
import platform
import statistics
import time
from typing import Any

from machine import cpu_model

from bt_cable.robots.hardware.rtde_client import RtdeClient

#: The servo cycle's reads (ur_arm._STATE_CALLS), by name.
CALLS = (("isConnected", ()), ("getTimestamp", ()), ("getActualQ", ()),
         ("isProtectiveStopped", ()), ("isEmergencyStopped", ()), ("getRobotStatus", ()),
         ("getSafetyMode", ()), ("getActualTCPForce", ()))


class ReceiveStandIn:
    """Answers the servo cycle's reads with fixed values, as a connected receive interface."""

    def __init__(self, host: str) -> None:
        self.host = host

    def isConnected(self) -> bool:  # noqa: N802 - ur_rtde's names
        return True

    def getTimestamp(self) -> float:  # noqa: N802
        return 12.5

    def getActualQ(self) -> list[float]:  # noqa: N802
        return [0.1, -1.5, 1.2, -1.3, -1.57, 0.0]

    def isProtectiveStopped(self) -> bool:  # noqa: N802
        return False

    def isEmergencyStopped(self) -> bool:  # noqa: N802
        return False

    def getRobotStatus(self) -> int:  # noqa: N802
        return 3

    def getSafetyMode(self) -> int:  # noqa: N802
        return 1

    def getActualTCPForce(self) -> list[float]:  # noqa: N802
        return [0.0, 0.0, 1.0, 0.0, 0.0, 0.0]

    def disconnect(self) -> None:
        pass


def direct(obj: Any) -> list[Any]:
    return [getattr(obj, name)(*args) for name, args in CALLS]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--calls", type=int, default=5000, help="cycles timed per method")
    args = parser.parse_args()
    local = ReceiveStandIn("local")
    client = RtdeClient("bench_rtde_client:ReceiveStandIn", ("bench",), what="bench stand-in")
    try:
        assert client.call_many(CALLS) == direct(local)
        times: dict[str, list[float]] = {"in-process": [], "client": []}
        for _ in range(args.calls):  # interleaved
            t0 = time.perf_counter()
            direct(local)
            t1 = time.perf_counter()
            client.call_many(CALLS)
            t2 = time.perf_counter()
            times["in-process"].append(t1 - t0)
            times["client"].append(t2 - t1)
    finally:
        client.disconnect()
    med = {k: statistics.median(v) for k, v in times.items()}
    p99 = {k: sorted(v)[int(0.99 * len(v))] for k, v in times.items()}
    print(f"`bench/bench_rtde_client.py --calls {args.calls}`, {cpu_model()} "
          f"({platform.node()}), {datetime.date.today().isoformat()}")
    print("| reads of one servo cycle | median [us] | p99 [us] | ratio to in-process |")
    print("|---|---|---|---|")
    for k in ("in-process", "client"):
        print(f"| {k} | {med[k] * 1e6:.1f} | {p99[k] * 1e6:.1f} | "
              f"{med[k] / med['in-process']:.0f}x |")
    print(f"client median {med['client'] * 1e3:.3f} ms of the 2 ms servo cycle")


if __name__ == "__main__":
    main()
