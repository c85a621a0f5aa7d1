"""Publishing a running tree over Groot2's protocol, as BehaviorTree.CPP's Groot2Publisher.

The wire format, from BT.CPP 4.10's `groot2_protocol.h` and `groot2_publisher.cpp`: a ZMQ
REP socket on `port` answers multipart requests whose first frame is a 6-byte header
(protocol id 2, request type, little-endian uint32 request id); the reply's first frame
echoes that header and adds a 16-byte tree id. Request 'T' (full tree) is answered with the
tree XML, every node carrying `_uid`; request 'S' (status) with 3 bytes per node: its uid
(uint16, little-endian) and its status (0 idle, 1 running, 2 success, 3 failure; 10 + the
previous status when a node went back to idle). A PUB socket is bound on `port + 1`, as BT.CPP
does, for the breakpoint notifications this publisher never sends. Other requests (blackboard,
hooks, recording) get BT.CPP's error reply.

Threads: the run's thread calls the Recorder methods and writes the status buffer under
`_lock`; one server thread owns both sockets once `start` has bound them, reads the buffer
under the same lock, and closes the sockets when `close` sets `_stop`.
"""

from __future__ import annotations

import logging
import os
import struct
import threading
from collections.abc import Sequence
from typing import Any

import zmq

from bt_cable.errors import ConfigurationError
from bt_cable.exchange.export_xml import to_text, tree_document
from bt_cable.language.builder import child_segments
from bt_cable.language.spec import NodeSpec, TreeSpec
from bt_cable.recording.snapshot import TickTracker
from bt_cable.recording.tick_log import TickEvent

log = logging.getLogger(__name__)

DEFAULT_PORT = 1667
PROTOCOL_ID = 2
_HEADER = struct.Struct("<BBI")  # protocol, request type, request id
_STATUS = {"INVALID": 0, "RUNNING": 1, "SUCCESS": 2, "FAILURE": 3}
_POLL_MS = 100  # how often the server thread looks at `_stop` [ms]


def node_uids(spec: TreeSpec) -> tuple[dict[int, int], dict[str, int]]:
    """Number the nodes 1, 2, ... depth first (BT.CPP's order).

    Returns:
        uid by `id(NodeSpec)`, and uid by tree path (as the builder names behaviours).
    """
    by_node: dict[int, int] = {}
    by_path: dict[str, int] = {}

    def visit(node: NodeSpec, path: str) -> None:
        uid = len(by_node) + 1
        by_node[id(node)], by_path[path] = uid, uid
        for child, segment in zip(node.children, child_segments(node.children), strict=True):
            visit(child, f"{path}/{segment}")

    visit(spec.root, f"/{spec.root.name}")
    return by_node, by_path


class Groot2Publisher:
    """A Recorder that serves the tree and its live statuses to Groot2 and btview.

    Args:
        spec: The loaded tree being run (its XML is what Groot2 is shown).
        port: The REP port; `port + 1` is bound too [TCP port].
        host: Interface to bind ("*" for all, as BT.CPP does; bt-run's default is
            127.0.0.1).

    Raises:
        ConfigurationError: From `start`, when a port cannot be bound.
    """

    def __init__(self, spec: TreeSpec, port: int = DEFAULT_PORT, host: str = "*") -> None:
        self.port = port
        self.host = host
        by_node, self._uid_by_path = node_uids(spec)
        document = tree_document(spec, uid_of=lambda node: by_node[id(node)])
        self.tree_xml = to_text(document).encode("utf-8")
        uids = sorted(by_node.values())
        self._offset = {uid: 3 * n + 2 for n, uid in enumerate(uids)}
        self._status = bytearray(b"".join(struct.pack("<HB", uid, 0) for uid in uids))
        self._tree_id = os.urandom(16)
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._context: Any = None
        self.requests = 0  # answered requests (read it after close)
        self.endpoints: tuple[str, ...] = ()  # what was bound (after start)

    # -- Recorder protocol --------------------------------------------------------------
    def start(self, tracker: TickTracker | None = None) -> None:
        """Bind the sockets and start serving (idempotent)."""
        if self._thread is not None:
            return
        context = zmq.Context()
        server, publisher = context.socket(zmq.REP), context.socket(zmq.PUB)
        for sock in (server, publisher):
            sock.setsockopt(zmq.LINGER, 0)
        try:
            server.bind(f"tcp://{self.host}:{self.port}")
            publisher.bind(f"tcp://{self.host}:{self.port + 1}")
        except zmq.ZMQError as exc:
            server.close()
            publisher.close()
            context.term()
            raise ConfigurationError(f"--groot2 {self.port}: cannot listen on ports "
                                     f"{self.port} and {self.port + 1}: {exc}") from None
        self._context = context
        self.endpoints = tuple(sock.getsockopt_string(zmq.LAST_ENDPOINT)
                               for sock in (server, publisher))
        self._thread = threading.Thread(target=self._serve, args=(server, publisher),
                                        name="groot2-publisher", daemon=True)
        self._thread.start()
        log.info("Groot2 publisher on tcp port %d (and %d): %s", self.port, self.port + 1,
                 ", ".join(self.endpoints))

    def tick(self, tick: int, time: float, events: Sequence[TickEvent]) -> None:
        """Write each event's new status into the status buffer."""
        if not events:
            return
        with self._lock:
            for event in events:
                uid = self._uid_by_path.get(event.path)
                if uid is None:
                    continue
                new = _STATUS.get(event.new, 0)
                if new == 0:  # back to idle: BT.CPP says from which status
                    new = 10 + _STATUS.get(event.old, 0)
                self._status[self._offset[uid]] = new

    def finish(self, record: Any) -> None:
        """Keep serving the final statuses until `close`."""

    # -- the server ---------------------------------------------------------------------
    def status(self) -> bytes:
        """The status buffer as the 'S' request returns it."""
        with self._lock:
            return bytes(self._status)

    def close(self) -> None:
        """Stop the server thread and release the ports."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join()
            self._thread = None
        if self._context is not None:
            self._context.term()
            self._context = None

    def _serve(self, server: Any, publisher: Any) -> None:
        poller = zmq.Poller()
        poller.register(server, zmq.POLLIN)
        try:
            while not self._stop.is_set():
                if not dict(poller.poll(_POLL_MS)):
                    continue
                frames = server.recv_multipart()
                server.send_multipart(self._reply(frames))
                self.requests += 1
        finally:
            server.close()
            publisher.close()

    def _reply(self, frames: list[bytes]) -> list[bytes]:
        if not frames or len(frames[0]) != _HEADER.size:
            return [b"error", b"wrong request header"]
        _, kind, request_id = _HEADER.unpack(frames[0])
        log.debug("request %r (id %d)", chr(kind), request_id)
        header = _HEADER.pack(PROTOCOL_ID, kind, request_id) + self._tree_id
        if kind == ord("T"):
            return [header, self.tree_xml]
        if kind == ord("S"):
            return [header, self.status()]
        return [b"error", f"request {chr(kind)!r} is not supported by bt-cable".encode()]

