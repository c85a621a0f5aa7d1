"""Snapshots keep what was visited during the tick, even after py_trees resets it."""

from __future__ import annotations

import py_trees
from run_doubles import NoopCell, Scripted, seq

from bt_cable.nodes.decorators import Retry, Timeout
from bt_cable.recording.snapshot import TickTracker
from bt_cable.runner import Runner

Status = py_trees.common.Status


def _tick(tracker: TickTracker, root: py_trees.behaviour.Behaviour, tick: int) -> None:
    tracker.begin(tick, 0.02 * tick)
    for node in root.tick():
        tracker.run(node)
    tracker.finalise()


def test_parallel_interrupted_child_keeps_its_visited_status() -> None:
    slow = Scripted("Slow", "RRRR")
    fast = Scripted("Fast", "S")
    par = py_trees.composites.Parallel(
        "Both", policy=py_trees.common.ParallelPolicy.SuccessOnOne(), children=[slow, fast])
    root = seq("Root", par)
    for node in root.iterate():
        node.setup(robot=NoopCell())
    tracker = TickTracker(root)
    _tick(tracker, root, 0)
    assert slow.status is Status.INVALID  # py_trees already reset it
    node = tracker.snapshot().find("/Root/Both/Slow")
    assert node.status == "RUNNING"
    assert node.visited and node.interrupted
    interrupted = [e for e in tracker.events if e.interrupted]
    assert [(e.path, e.old, e.new) for e in interrupted] == [("/Root/Both/Slow", "RUNNING",
                                                              "INVALID")]


def test_timeout_interrupted_child_is_shown_running_and_interrupted() -> None:
    leaf = Scripted("Comb", "R")
    cell = NoopCell()
    runner = Runner(seq("Root", Timeout("Limit", leaf, duration=0.1)), cell, tick_rate_hz=50)
    record = runner.run()
    assert record.outcome == "failure"
    assert leaf.status is Status.INVALID
    snap = runner.tracker.snapshot()
    comb = snap.find("/Root/Limit/Comb")
    assert comb.status == "RUNNING" and comb.interrupted
    limit = snap.find("/Root/Limit")
    assert limit.status == "FAILURE" and limit.visited
    assert limit.reason is not None and "timed out" in limit.reason


def test_retry_in_one_tick_keeps_the_failure() -> None:
    leaf = Scripted("Comb", "F", "RRS", reason="cable slipped")
    root = seq("Root", Retry("Again", leaf, attempts=3))
    for node in root.iterate():
        node.setup(robot=NoopCell())
    tracker = TickTracker(root)
    _tick(tracker, root, 0)
    comb = tracker.snapshot().find("/Root/Again/Comb")
    assert comb.status == "RUNNING"
    assert comb.visits == ["FAILURE", "RUNNING"]
    assert comb.failed_earlier is not None and "cable slipped (attempt 1)" in comb.failed_earlier
    failure = next(e for e in tracker.events if e.new == "FAILURE")
    assert failure.reason == "cable slipped (attempt 1)"  # captured before the restart
    assert failure.measurements == {"step": 1.0}


def test_unvisited_nodes_keep_last_known_status() -> None:
    first, second = Scripted("First", "S"), Scripted("Second", "RRRR")
    root = seq("Root", first, second)
    for node in root.iterate():
        node.setup(robot=NoopCell())
    tracker = TickTracker(root)
    _tick(tracker, root, 0)
    _tick(tracker, root, 1)
    snap = tracker.snapshot()
    assert snap.tick == 1
    done = snap.find("/Root/First")
    assert done.status == "SUCCESS" and not done.visited
    assert snap.find("/Root/Second").visited
    assert [n.path for n in snap.walk()] == ["/Root", "/Root/First", "/Root/Second"]


def test_params_in_display_units_and_duplicate_names_get_unique_paths() -> None:
    root = seq("Root", Scripted("A", params={"depth": "6 cm"}), Scripted("A"))
    tracker = TickTracker(root)
    paths = [info.path for info in tracker.index]
    assert paths == ["/Root", "/Root/A", "/Root/A[2]"]
    assert tracker.index.by_path["/Root/A"].param_text() == ["depth=6 cm", "direction=left"]


def test_repeated_success_is_counted_not_logged() -> None:
    check = Scripted("Check", "S")
    root = seq("Root", check, Scripted("Work", "R"), memory=False)
    for node in root.iterate():
        node.setup(robot=NoopCell())
    tracker = TickTracker(root)
    logged = []
    for tick in range(5):
        _tick(tracker, root, tick)
        logged.extend(e for e in tracker.events if e.path == "/Root/Check")
    assert [(e.tick, e.old, e.new) for e in logged] == [(0, "INVALID", "SUCCESS")]
    assert tracker.state("/Root/Check").successes == 5
