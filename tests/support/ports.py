"""Free TCP ports for tests that start servers (the Groot2 publisher binds two)."""

from __future__ import annotations

import socket


def free_port_pair() -> int:
    """A port p such that p and p + 1 were both free on 127.0.0.1 a moment ago."""
    for _ in range(50):
        with socket.socket() as a, socket.socket() as b:
            a.bind(("127.0.0.1", 0))
            port = int(a.getsockname()[1])
            try:
                b.bind(("127.0.0.1", port + 1))
            except OSError:
                continue
            return port
    raise RuntimeError("no two consecutive free TCP ports")
