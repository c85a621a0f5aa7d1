"""Runtime semantics of the composites and decorators, ticked with py_trees on a fake clock."""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace

import py_trees
import pytest
from language_doubles import TestFlag, TestNeedsLength, TestRunFor

from bt_cable.errors import BackendError, ParameterError
from bt_cable.language import build_tree, load_tree
from bt_cable.nodes.decorators import AttemptRecord, Retry, Timeout
from bt_cable.registry import Registry

Status = py_trees.common.Status
Behaviour = py_trees.behaviour.Behaviour


@pytest.fixture
def build(
    write: Callable[..., Path], registry: Registry, cell: SimpleNamespace
) -> Callable[[str], Behaviour]:
    """build(root_yaml) -> the built root, set up against the fake cell."""

    def _build(root: str) -> Behaviour:
        path = write("bt_cable: 1\nname: t\nroot:\n" + root)
        behaviour = build_tree(load_tree(path, registry=registry))
        py_trees.trees.setup(behaviour, robot=cell)
        return behaviour

    return _build


def find(root: Behaviour, name: str) -> Behaviour:
    return next(node for node in root.iterate() if node.name == name)


RETRY = """\
  retry:
    attempts: {attempts}
    vary:
      - {{n.length: 6 cm}}
      - {{n.length: 8 cm}}
    child: {{NeedsLength: {{id: n, name: Needs, length: 4 cm}}}}
"""


def test_retry_reruns_the_leaf_with_varied_params_in_the_same_tick(
    build: Callable[[str], Behaviour],
) -> None:
    root = build(RETRY.format(attempts=3))
    assert isinstance(root, Retry)
    root.tick_once()
    assert root.status == Status.SUCCESS
    assert TestNeedsLength.runs == pytest.approx([0.04, 0.06, 0.08])
    assert root.attempt == 3
    assert root.feedback_message == "succeeded on attempt 3 of 3"
    assert root.history == [
        AttemptRecord(1, {}, "wrong length", "/t/Needs", 0.0),
        AttemptRecord(2, {"n.length": pytest.approx(0.06)}, "wrong length", "/t/Needs", 0.0),
    ]
    leaf = find(root, "Needs")
    assert leaf.params["length"] == pytest.approx(0.04)  # base restored after success


def test_retry_exhausted_fails_and_restores_base(build: Callable[[str], Behaviour]) -> None:
    root = build("  retry:\n    attempts: 2\n    vary: [{n.length: 6 cm}]\n"
                 "    child: {NeedsLength: {id: n, name: Needs, length: 4 cm}}\n")
    root.tick_once()
    assert root.status == Status.FAILURE
    assert TestNeedsLength.runs == pytest.approx([0.04, 0.06])
    assert [record.attempt for record in root.history] == [1, 2]
    assert root.feedback_message == "failed all 2 attempt(s); last: wrong length"
    assert find(root, "Needs").params["length"] == pytest.approx(0.04)


def test_retry_last_vary_entry_applies_to_later_attempts(
    build: Callable[[str], Behaviour],
) -> None:
    root = build("  retry:\n    attempts: 4\n    vary: [{n.length: 7 cm}]\n"
                 "    child: {NeedsLength: {id: n, length: 4 cm}}\n")
    root.tick_once()
    assert root.status == Status.FAILURE
    assert TestNeedsLength.runs == pytest.approx([0.04, 0.07, 0.07, 0.07])


def test_retry_interrupted_restores_base(build: Callable[[str], Behaviour]) -> None:
    root = build("  retry:\n    attempts: 2\n    vary: [{n.length: 8 cm}]\n    child:\n"
                 "      sequence:\n        children:\n"
                 "          - NeedsLength: {id: n, name: Needs, length: 4 cm}\n"
                 "          - RunFor: {duration: 5 s}\n")
    root.tick_once()
    assert root.status == Status.RUNNING and root.attempt == 2
    leaf = find(root, "Needs")
    assert leaf.params["length"] == pytest.approx(0.08)  # override in force while running
    root.stop(Status.INVALID)
    assert leaf.params["length"] == pytest.approx(0.04)
    assert find(root, "RunFor").status == Status.INVALID


def test_py_trees_retry_would_need_a_tick_per_attempt(build: Callable[[str], Behaviour]) -> None:
    ours = build(RETRY.format(attempts=3))
    ours.tick_once()
    assert ours.status == Status.SUCCESS  # one tick, three attempts
    theirs = py_trees.decorators.Retry("r", py_trees.behaviours.Failure("f"), 3)
    theirs.tick_once()
    assert theirs.status == Status.RUNNING  # py_trees' Retry waits a tick per attempt


def test_retry_rejects_vary_for_missing_ids() -> None:
    retry = Retry("r", TestNeedsLength("n", {"length": 0.04}), 2, vary=[{"x.length": 0.08}])
    with pytest.raises(ParameterError, match="vary names id\\(s\\) x but no leaf below"):
        retry.tick_once()


TIMEOUT = "  timeout:\n    duration: 2 s\n    child: {RunFor: {duration: 10 s}}\n"


def test_timeout_reads_the_backend_clock(
    build: Callable[[str], Behaviour], cell: SimpleNamespace
) -> None:
    root = build(TIMEOUT)
    assert isinstance(root, Timeout)
    child = find(root, "RunFor")
    assert isinstance(child, TestRunFor)
    root.tick_once()
    assert root.status == Status.RUNNING
    cell.clock.t = 1.9
    root.tick_once()
    assert root.status == Status.RUNNING
    cell.clock.t = 2.5
    root.tick_once()
    assert root.status == Status.FAILURE
    assert root.feedback_message == "timed out after 2 s"
    assert child.status == Status.INVALID and child.halted == 1


def test_timeout_ignores_wall_time(
    build: Callable[[str], Behaviour], cell: SimpleNamespace
) -> None:
    root = build("  timeout:\n    duration: 10 ms\n    child: {RunFor: {duration: 10 s}}\n")
    root.tick_once()
    time.sleep(0.03)  # three times the duration of wall time, no backend time
    root.tick_once()
    assert root.status == Status.RUNNING


def test_timeout_passes_success_through(
    build: Callable[[str], Behaviour], cell: SimpleNamespace
) -> None:
    root = build("  timeout:\n    duration: 2 s\n    child: {RunFor: {duration: 1 s}}\n")
    root.tick_once()
    cell.clock.t = 1.0
    root.tick_once()
    assert root.status == Status.SUCCESS


def test_timeout_needs_a_robot() -> None:
    timeout = Timeout("t", TestRunFor("r"), 1.0)
    with pytest.raises(BackendError, match="needs robot=<Cell>"):
        timeout.setup()
    with pytest.raises(BackendError, match="used before setup"):
        timeout.tick_once()


GUARD = ("  guard:\n    condition: {Flag: {key: clear}}\n"
         "    child: {RunFor: {duration: 10 s}}\n")


def test_guard_interrupts_the_child_when_the_condition_fails(
    build: Callable[[str], Behaviour],
) -> None:
    root = build(GUARD)
    child = find(root, "RunFor")
    TestFlag.FLAGS["clear"] = True
    root.tick_once()
    root.tick_once()
    assert root.status == Status.RUNNING and child.status == Status.RUNNING
    TestFlag.FLAGS["clear"] = False
    root.tick_once()
    assert root.status == Status.FAILURE
    assert child.status == Status.INVALID and child.halted == 1
    assert root.feedback_message == "condition 'Flag' did not succeed; stopped 'RunFor'"


def test_guard_never_starts_the_child_while_the_condition_fails(
    build: Callable[[str], Behaviour],
) -> None:
    root = build(GUARD)
    root.tick_once()
    assert root.status == Status.FAILURE
    assert find(root, "RunFor").status == Status.INVALID


def test_guard_succeeds_with_its_child(
    build: Callable[[str], Behaviour], cell: SimpleNamespace
) -> None:
    root = build(GUARD.replace("10 s", "1 s"))
    TestFlag.FLAGS["clear"] = True
    root.tick_once()
    cell.clock.t = 1.0
    root.tick_once()
    assert root.status == Status.SUCCESS


PARALLEL = ("  parallel:\n    policy: {policy}\n    children:\n"
            "      - RunFor: {{name: short, duration: 1 s}}\n"
            "      - RunFor: {{name: long, duration: 3 s}}\n")


def test_parallel_policy_one_succeeds_on_the_first_success(
    build: Callable[[str], Behaviour], cell: SimpleNamespace
) -> None:
    root = build(PARALLEL.format(policy="one"))
    root.tick_once()
    cell.clock.t = 1.5
    root.tick_once()
    assert root.status == Status.SUCCESS
    assert find(root, "long").status == Status.INVALID


def test_parallel_policy_all_waits_for_every_child(
    build: Callable[[str], Behaviour], cell: SimpleNamespace
) -> None:
    root = build(PARALLEL.format(policy="all"))
    root.tick_once()
    cell.clock.t = 1.5
    root.tick_once()
    assert root.status == Status.RUNNING
    cell.clock.t = 3.0
    root.tick_once()
    assert root.status == Status.SUCCESS


def test_parallel_fails_on_any_failure(build: Callable[[str], Behaviour]) -> None:
    root = build("  parallel:\n    policy: one\n    children: [Fail, RunFor]\n")
    root.tick_once()
    assert root.status == Status.FAILURE
    assert find(root, "RunFor").status == Status.INVALID


def test_repeat_runs_the_child_count_times(build: Callable[[str], Behaviour]) -> None:
    root = build("  repeat: {count: 3, child: {NeedsLength: {length: 8 cm}}}\n")
    root.tick_once()
    assert root.status == Status.SUCCESS
    assert len(TestNeedsLength.runs) == 3
    assert root.feedback_message == "3 of 3 runs succeeded"


def test_repeat_fails_on_a_failure(build: Callable[[str], Behaviour]) -> None:
    root = build("  repeat: {count: 3, child: {NeedsLength: {length: 4 cm}}}\n")
    root.tick_once()
    assert root.status == Status.FAILURE
    assert len(TestNeedsLength.runs) == 1


def test_repeat_waits_for_a_running_child(
    build: Callable[[str], Behaviour], cell: SimpleNamespace
) -> None:
    root = build("  repeat: {count: 2, child: {RunFor: {duration: 1 s}}}\n")
    root.tick_once()
    cell.clock.t = 1.0
    root.tick_once()
    assert root.status == Status.RUNNING and root.completed == 1
    cell.clock.t = 2.0
    root.tick_once()
    assert root.status == Status.SUCCESS


@pytest.mark.parametrize(("decorator", "child", "expected"), [
    ("invert", "Fail", Status.SUCCESS),
    ("invert", "{Flag: {key: set}}", Status.FAILURE),
    ("invert", "RunFor", Status.RUNNING),
    ("force_success", "Fail", Status.SUCCESS),
    ("force_success", "RunFor", Status.RUNNING),
    ("force_failure", "{Flag: {key: set}}", Status.FAILURE),
    ("force_failure", "Fail", Status.FAILURE),
    ("force_failure", "RunFor", Status.RUNNING),
])
def test_status_decorators(
    build: Callable[[str], Behaviour], decorator: str, child: str, expected: Status
) -> None:
    TestFlag.FLAGS["set"] = True
    root = build(f"  {decorator}: {{child: {child}}}\n")
    root.tick_once()
    assert root.status == expected


def test_sequence_and_fallback_memory(build: Callable[[str], Behaviour]) -> None:
    root = build("  sequence:\n    children:\n      - fallback: {memory: false, children: [Fail]}\n"
                 "      - selector: {children: [Fail]}\n")
    assert root.memory is True
    assert [child.memory for child in root.children] == [False, True]
