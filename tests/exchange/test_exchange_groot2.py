"""Groot2's live protocol: btview, a client nobody here wrote, watches a live sim run."""

from __future__ import annotations

import os
import queue
import re
import shutil
import subprocess
import sys
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest
import zmq
from ports import free_port_pair

from bt_cable.exchange.groot2 import Groot2Publisher, node_uids
from bt_cable.language import load_tree

WATCHED = """\
bt_cable: 1
name: watched
root:
  sequence:
    name: Watched
    children:
      - Open: {angle: 20 deg}
      - EscalateToOperator: {question: "Still watching?", timeout: 10 min}
      - Close: {name: CloseAfterwards}
"""
LINE_TIMEOUT_S = 600  # two loaded cores: building and settling the scene can be slow


def _btview() -> str:
    found = shutil.which("btview") or str(Path(sys.executable).with_name("btview"))
    assert Path(found).exists(), "btview (PyPI btview, the [dev] extra) is not installed"
    return found


def _lines(stream: object) -> Iterator[str]:
    yield from iter(stream.readline, "")  # type: ignore[attr-defined]


def _wait_for(lines: queue.Queue[str | None], pattern: str, seen: list[str]) -> str:
    while True:
        line = lines.get(timeout=LINE_TIMEOUT_S)
        if line is None:
            raise AssertionError("bt-run ended before printing " + repr(pattern)
                                 + ":\n" + "".join(seen))
        seen.append(line)
        if re.search(pattern, line):
            return line


@pytest.mark.sim
def test_btview_snapshot_shows_a_live_sim_run(tmp_path: Path) -> None:
    tree = tmp_path / "watched.yaml"
    tree.write_text(WATCHED)
    port = free_port_pair()
    env = {**os.environ, "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
           "PYTHONPATH": os.pathsep.join(sys.path)}
    run = subprocess.Popen(
        [sys.executable, "-m", "bt_cable.cli.bt_run", str(tree), "--scene", "small",
         "--operator", "terminal", "--groot2", str(port), "--out", str(tmp_path / "run")],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=env)
    lines: queue.Queue[str | None] = queue.Queue()

    def pump() -> None:
        assert run.stdout is not None
        for line in _lines(run.stdout):
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    seen: list[str] = []
    try:
        _wait_for(lines, rf"Groot2 publisher on 127.0.0.1 port {port}", seen)
        # The tree waits for the operator: the snapshot sees a live, running tree.
        _wait_for(lines, r"/Watched/EscalateToOperator: started", seen)
        shown = subprocess.run(
            [_btview(), "snapshot", "--port", str(port), "--timeout", "30", "--ascii",
             "--no-color", "--no-legend"],
            capture_output=True, text=True, timeout=120, check=True).stdout
        rows = {m.group(1): m.group(2) for m in
                re.finditer(r"(Watched|Open|EscalateToOperator|CloseAfterwards)\b.*?"
                            r"(RUNNING|SUCCESS|FAILURE|IDLE)", shown)}
        assert rows == {"Watched": "RUNNING", "Open": "SUCCESS",
                        "EscalateToOperator": "RUNNING", "CloseAfterwards": "IDLE"}, shown
        assert run.stdin is not None
        run.stdin.write("continue\n")
        run.stdin.flush()
        _wait_for(lines, r"^outcome: success", seen)
        assert run.wait(timeout=LINE_TIMEOUT_S) == 0
    finally:
        if run.poll() is None:
            run.kill()
            run.wait()


def _request(sock: zmq.Socket, kind: bytes, request_id: int) -> list[bytes]:
    sock.send_multipart([bytes([2]) + kind + request_id.to_bytes(4, "little")])
    assert sock.poll(30_000), "no reply from the publisher"
    return sock.recv_multipart()


def test_the_wire_format_is_groot2s(tmp_path: Path) -> None:
    """Headers echoed with a 16-byte tree id; 3 bytes per node; idle after a status is 10+."""
    tree = tmp_path / "watched.yaml"
    tree.write_text(WATCHED)
    spec = load_tree(tree)
    port = free_port_pair()
    publisher = Groot2Publisher(spec, port, host="127.0.0.1")
    publisher.start()
    context = zmq.Context()
    sock = context.socket(zmq.REQ)
    sock.setsockopt(zmq.LINGER, 0)
    try:
        sock.connect(f"tcp://127.0.0.1:{port}")
        header, xml = _request(sock, b"T", 7)
        assert header[:6] == bytes([2]) + b"T" + (7).to_bytes(4, "little")
        assert len(header) == 22
        assert b'_uid="1"' in xml and b"<EscalateToOperator" in xml
        _, by_path = node_uids(spec)
        from bt_cable.recording.tick_log import TickEvent

        def event(path: str, old: str, new: str) -> TickEvent:
            return TickEvent(tick=0, time=0.0, path=path, node_type="", old=old, new=new)

        publisher.tick(0, 0.0, [event("/Watched/Open", "INVALID", "SUCCESS"),
                                event("/Watched", "INVALID", "RUNNING")])
        publisher.tick(1, 0.0, [event("/Watched/Open", "SUCCESS", "INVALID")])
        _, status = _request(sock, b"S", 8)
        records = {int.from_bytes(status[i:i + 2], "little"): status[i + 2]
                   for i in range(0, len(status), 3)}
        assert records == {by_path["/Watched"]: 1, by_path["/Watched/Open"]: 12,
                           by_path["/Watched/EscalateToOperator"]: 0,
                           by_path["/Watched/CloseAfterwards"]: 0}
        assert _request(sock, b"B", 9)[0] == b"error"
    finally:
        sock.close()
        context.term()
        publisher.close()


def test_a_taken_port_is_a_clear_error(tmp_path: Path) -> None:
    tree = tmp_path / "watched.yaml"
    tree.write_text(WATCHED)
    spec = load_tree(tree)
    port = free_port_pair()
    first = Groot2Publisher(spec, port, host="127.0.0.1")
    first.start()
    try:
        second = Groot2Publisher(spec, port, host="127.0.0.1")
        with pytest.raises(Exception, match=rf"--groot2 {port}: cannot listen on ports"):
            second.start()
    finally:
        first.close()


TREES = sorted((Path(__file__).resolve().parents[2] / "trees").glob("*.yaml"))


@pytest.mark.parametrize("tree", TREES, ids=[t.stem for t in TREES])
def test_it_answers_as_behaviortree_cpps_own_publisher(tree: Path) -> None:
    """BT.CPP's Groot2Publisher (behaviortreepy) serving the same tree answers alike.

    The BT.CPP tree is built from the XML our publisher serves, with the leaves' ports and
    the `_uid`s stripped (behaviortreepy registers only port-less simple actions); both
    must number the nodes alike, send the same reply header and the same status buffer.
    """
    import xml.etree.ElementTree as ET

    btpy = pytest.importorskip("behaviortreepy", reason="behaviortreepy ([dev] extra)")
    from bt_cable.registry import Category

    spec = load_tree(tree)
    leaves = {t.name for t in spec.registry if t.category is Category.LEAF}
    ours = Groot2Publisher(spec, free_port_pair(), host="127.0.0.1")
    served = ET.fromstring(ours.tree_xml)
    for element in served.iter():
        element.attrib.pop("_uid", None)
        if element.tag in leaves:
            for port in [k for k in element.attrib if not k.startswith("_") and k != "name"]:
                del element.attrib[port]
    factory = btpy.BehaviorTreeFactory()
    for name in sorted(leaves):
        factory.register_simple_action(name, lambda node: btpy.NodeStatus.SUCCESS)
    reference_tree = factory.create_tree_from_text(ET.tostring(served, encoding="unicode"))
    theirs_port = free_port_pair()
    reference = btpy.Groot2Publisher(reference_tree, theirs_port)
    ours.start()
    context = zmq.Context()
    try:
        answers = []
        for port in (theirs_port, ours.port):
            sock = context.socket(zmq.REQ)
            sock.setsockopt(zmq.LINGER, 0)
            sock.connect(f"tcp://127.0.0.1:{port}")
            header, xml = _request(sock, b"T", 41)
            status_header, status = _request(sock, b"S", 42)
            uids = [(e.tag, e.get("name"), e.get("_uid"))
                    for e in ET.fromstring(xml).iter() if e.get("_uid")]
            answers.append((header[:6], len(header), status_header[:6], status, uids))
            sock.close()
        assert answers[1] == answers[0]
    finally:
        context.term()
        ours.close()
        del reference
