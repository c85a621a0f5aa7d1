"""Data between leaves: `{from: id.key}` is checked at load time (names, types, units, and
a writer before every read on every path) and carried, recorded and attributed at run time."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any, ClassVar

import py_trees
import pytest
from language_doubles import TestComb, add_leaf

from bt_cable.data import Output
from bt_cable.language import build_tree, check_tree, load_tree
from bt_cable.leaf import Leaf
from bt_cable.params import ANGLE, FRACTION, LENGTH, Kind, Param
from bt_cable.recording.attribution import attribute, format_attribution
from bt_cable.recording.snapshot import TickTracker
from bt_cable.registry import Registry

Status = py_trees.common.Status


class TestMeasure(Leaf):
    """Writes a direction, a length and a fraction (or fails when told to)."""

    __test__ = False
    PARAMS = (
        Param("across", choices=("left", "right"), default="right",
              doc="What to write as 'across'."),
        Param("offset", unit=LENGTH, default=0.03, doc="What to write as 'offset' [m]."),
        Param("ok", kind=Kind.BOOL, default=True, doc="Succeed (or fail)."),
    )
    OUTPUTS = (
        Output("across", choices=("left", "right"), doc="Comb direction across the cables."),
        Output("offset", unit=LENGTH, doc="Start offset [m]."),
        Output("occlusion", unit=FRACTION, doc="Occluded fraction [1]."),
        Output("heading", unit=ANGLE, doc="Direction of the cables [rad]."),
    )
    ran: ClassVar[int] = 0

    def step(self) -> Any:
        if not self.params["ok"]:
            return self.fail("told to fail")
        self.set_outputs(across=self.params["across"], offset=self.params["offset"],
                         occlusion=0.2, heading=0.1)
        return self.succeed("measured")


class TestLazy(Leaf):
    """Declares an output and forgets to give it."""

    __test__ = False
    OUTPUTS = (Output("x", unit=LENGTH, doc="A length [m]."),)

    def step(self) -> Any:
        return self.succeed("done")


@pytest.fixture
def data_registry(registry: Registry) -> Registry:
    add_leaf(registry, "Measure", TestMeasure)
    add_leaf(registry, "Lazy", TestLazy)
    return registry


HEAD = "bt_cable: 1\nname: t\nroot:\n"
MEASURE = "Measure: {id: m}"
READ = "Comb: {direction: {from: m.across}}"
READ_COL = 34  # column of `m.across` in "      - Comb: {direction: {from: m.across}}"


def problems(write: Callable[..., Path], registry: Registry, root: str) -> list[str]:
    path = write(HEAD + root)
    return [f"{d.location.line}:{d.location.column}: {d.message}"
            for d in check_tree(path, registry=registry)]


def composite(kind: str, *children: str, extra: str = "") -> str:
    return (f"  {kind}:\n{extra}    children:\n"
            + "".join(f"      - {c}\n" for c in children))


BEFORE = ("parameter 'direction' of Comb reads m.across: it may be read before it is "
          "written: ")


# -- load time: write before read on each composite ----------------------------------------

def test_sequence_writer_first_is_accepted(write, data_registry) -> None:
    assert problems(write, data_registry, composite("sequence", MEASURE, READ)) == []


def test_sequence_reader_first_is_an_error_at_the_reference(write, data_registry) -> None:
    assert problems(write, data_registry, composite("sequence", READ, MEASURE)) == [
        f"6:{READ_COL}: {BEFORE}its writer (Measure at 7:9) comes after this node in the tree"]


def test_fallback_branches_do_not_feed_each_other(write, data_registry) -> None:
    # The second branch runs because the first failed: the writer may not have succeeded.
    found = problems(write, data_registry, composite("fallback", MEASURE, READ))
    assert len(found) == 1 and found[0].startswith(f"7:{READ_COL}: {BEFORE}on some path")


def test_after_a_fallback_every_branch_must_write(write, data_registry) -> None:
    one_branch = composite("sequence", "fallback: {children: [Measure: {id: m}, Flag]}", READ)
    assert len(problems(write, data_registry, one_branch)) == 1
    # Ids are unique per file: two files may each have a writer 'm', and they write the
    # same key. Each branch of the fallback writes it, so it is there after the fallback.
    write("bt_cable: 1\nroot: {Measure: {id: m}}\n", name="a.yaml")
    write("bt_cable: 1\nroot: {Measure: {id: m, across: left}}\n", name="b.yaml")
    both = composite("sequence", "fallback: {children: [include: {file: a.yaml}, "
                     "include: {file: b.yaml}]}", READ)
    assert problems(write, data_registry, both) == []


def test_parallel_siblings_do_not_feed_each_other(write, data_registry) -> None:
    found = problems(write, data_registry, composite("parallel", MEASURE, READ))
    assert len(found) == 1 and "on some path" in found[0]


def test_after_a_parallel_all_its_writes_count(write, data_registry) -> None:
    root = composite("sequence", "parallel: {children: [Measure: {id: m}, Flag]}", READ)
    assert problems(write, data_registry, root) == []
    one = composite("sequence", "parallel: {policy: one, children: [Measure: {id: m}, Flag]}",
                    READ)
    assert len(problems(write, data_registry, one)) == 1  # the other child may have won


def test_retry_is_checked_on_its_first_attempt(write, data_registry) -> None:
    # On attempt 2 the value from attempt 1 would be there; on attempt 1 it is not.
    root = ("  retry:\n    attempts: 3\n    child:\n      sequence:\n        children:\n"
            f"          - {READ}\n          - {MEASURE}\n")
    assert len(problems(write, data_registry, root)) == 1
    good = ("  retry:\n    attempts: 3\n    child:\n      sequence:\n        children:\n"
            f"          - {MEASURE}\n          - {READ}\n")
    assert problems(write, data_registry, good) == []


def test_repeat_timeout_and_guard(write, data_registry) -> None:
    after_repeat = composite("sequence", "repeat: {count: 2, child: {Measure: {id: m}}}", READ)
    assert problems(write, data_registry, after_repeat) == []
    # A timeout may stop its child before the write; failing, it adds nothing.
    after_timeout = composite(
        "sequence", "fallback: {children: [timeout: {duration: 1 s, child: {Measure: "
        "{id: m}}}, Flag]}", READ)
    assert len(problems(write, data_registry, after_timeout)) == 1
    guarded = ("  guard:\n    condition: {Measure: {id: m}}\n"
               "    child: {Comb: {direction: {from: m.across}}}\n")
    assert problems(write, data_registry, guarded) == []


def test_invert_and_force_failure_swap_the_outcomes(write, data_registry) -> None:
    # invert(writer) fails when the writer succeeded: the next fallback child has it.
    assert problems(write, data_registry, composite(
        "fallback", "invert: {child: {Measure: {id: m}}}", READ)) == []
    assert problems(write, data_registry, composite(
        "fallback", "force_failure: {child: {Measure: {id: m}}}", READ)) != []


def test_include_reads_through_an_include_parameter(write, data_registry) -> None:
    write("bt_cable: 1\nparams:\n  dir: left\nroot:\n  Comb: {direction: \"${dir}\"}\n",
          name="sub.yaml")
    site = "include: {file: sub.yaml, params: {dir: {from: m.across}}}"
    ok = composite("sequence", MEASURE, site)
    assert problems(write, data_registry, ok) == []
    early = composite("sequence", site, MEASURE)
    found = problems(write, data_registry, early)
    assert len(found) == 1 and found[0].startswith("6:56: parameter 'direction' of Comb")


# -- load time: names, types and units ---------------------------------------------------

def test_missing_writer_and_missing_key(write, data_registry) -> None:
    assert problems(write, data_registry, composite(
        "sequence", MEASURE, "Comb: {direction: {from: n.across}}")) == [
        "7:34: parameter 'direction' of Comb reads n.across: no leaf with id 'n' in the tree"]
    assert problems(write, data_registry, composite(
        "sequence", MEASURE, "Comb: {direction: {from: m.acros}}")) == [
        "7:34: parameter 'direction' of Comb reads m.acros: Measure 'm' has no output "
        "'acros'; did you mean 'm.across'?"]


def test_wrong_type_and_wrong_unit(write, data_registry) -> None:
    assert problems(write, data_registry, composite(
        "sequence", MEASURE, "Comb: {direction: right, length: {from: m.across}}")) == [
        "7:49: parameter 'length' of Comb reads m.across: Measure's output 'across' is a "
        "choice, expected a length [m]"]
    assert problems(write, data_registry, composite(
        "sequence", MEASURE, "Comb: {direction: right, length: {from: m.heading}}")) == [
        "7:49: parameter 'length' of Comb reads m.heading: Measure's output 'heading' is an "
        "angle [rad], expected a length [m]"]
    assert problems(write, data_registry, composite(
        "sequence", MEASURE, "Comb: {direction: right, length: {from: m.occlusion}}")) == [
        "7:49: parameter 'length' of Comb reads m.occlusion: Measure's output 'occlusion' is "
        "a fraction [1], expected a length [m]"]


def test_malformed_reference(write, data_registry) -> None:
    assert problems(write, data_registry, composite(
        "sequence", MEASURE, "Comb: {direction: {from: across}}")) == [
        "7:34: parameter 'direction' of Comb: 'from' must name a leaf's output as "
        "<id>.<output> (such as clutter.across), got 'across'"]
    assert problems(write, data_registry, composite(
        "sequence", MEASURE, "Comb: {direction: {from: m.across, x: 1}}")) == [
        "7:44: parameter 'direction' of Comb: a data reference is {from: <id>.<output>} "
        "alone; unexpected key 'x'"]


# -- run time -------------------------------------------------------------------------------

def _run(root: py_trees.behaviour.Behaviour, cell: SimpleNamespace, ticks: int = 10):
    py_trees.trees.setup(root, robot=cell)
    tracker = TickTracker(root)
    events = []
    for tick in range(ticks):
        tracker.begin(tick, cell.clock.t)
        for node in root.tick():
            tracker.run(node)
        tracker.finalise()
        events.extend(tracker.events)
        cell.clock.t += 0.5
        if root.status != Status.RUNNING:
            break
    return tracker, events


def test_the_value_is_carried_recorded_and_attributed(write, data_registry, cell) -> None:
    path = write(HEAD + composite("sequence", "Flag: {id: f, key: never}", MEASURE, READ,
                                  extra="    memory: true\n")
                 .replace("Flag: {id: f, key: never}", "RunFor: {duration: 1 s}"))
    root = build_tree(load_tree(path, registry=data_registry))
    tracker, events = _run(root, cell)
    assert root.status == Status.SUCCESS
    comb = next(n for n in root.iterate() if n.name == "Comb")
    assert comb.params["direction"] == "right"
    written = next(e for e in events if e.node_type == "Measure" and e.new == "SUCCESS")
    assert written.outputs == {"across": "right", "offset": 0.03, "occlusion": 0.2,
                               "heading": 0.1}
    read = next(e for e in events if e.node_type == "Comb" and e.new == "SUCCESS")
    assert read.to_dict()["inputs"] == {"direction": {
        "from": "m.across", "value": "right", "writer": "Measure", "writer_path": "/t/Measure",
        "t": 1.0}}
    node = tracker.snapshot().find("/t/Comb")
    assert "direction=right (from m.across)" in node.param_text
    assert tracker.snapshot().find("/t/Measure").outputs["across"] == "right"


def test_a_read_value_out_of_range_fails_the_reader_and_is_attributed(
        write, data_registry, cell) -> None:
    # Measure's offset is a length, as Comb's length is, but this one (0.1 mm) is below
    # Comb's 1 mm minimum: a range the loader cannot know in advance.
    path = write(HEAD + composite("sequence", "Measure: {id: m, offset: 0.1 mm}",
                                  "Comb: {direction: {from: m.across}, length: {from: m.offset}}"))
    root = build_tree(load_tree(path, registry=data_registry))
    tracker, events = _run(root, cell)
    assert root.status == Status.FAILURE
    attribution = attribute(events, tracker.index, "failure")
    assert attribution.failure is not None
    assert attribution.failure.reason == (
        "parameter 'length' from m.offset = 0.0001 (written by Measure at 0.00 s): "
        "0.0001 m is below the minimum 0.001 m")
    assert TestComb.runs == []  # nothing was commanded


def test_attribution_names_the_writer_of_a_failing_readers_parameter(
        write, data_registry, cell) -> None:
    class Refuse(TestComb):
        """Always held back."""

        __test__ = False

        def step(self) -> Any:
            return self.fail("held back")

    add_leaf(data_registry, "RefuseComb", Refuse)
    path = write(HEAD + composite("sequence", MEASURE,
                                  "RefuseComb: {direction: {from: m.across}}"))
    root = build_tree(load_tree(path, registry=data_registry))
    tracker, events = _run(root, cell)
    text = format_attribution(attribute(events, tracker.index, "failure"))
    assert ("direction=right (from m.across = right, written by Measure at 0.00 s)"
            in text)


def test_a_leaf_that_succeeds_without_its_outputs_fails(write, data_registry, cell) -> None:
    path = write(HEAD + composite("sequence", "Lazy: {id: z}"))
    root = build_tree(load_tree(path, registry=data_registry))
    _run(root, cell)
    lazy = next(n for n in root.iterate() if n.name == "Lazy")
    assert lazy.outcome is not None and lazy.outcome.reason == (
        "Lazy succeeded without its declared outputs: missing output(s) x")


def test_two_trees_do_not_share_values(write, data_registry, cell) -> None:
    path = write(HEAD + composite("sequence", MEASURE, READ))
    first = build_tree(load_tree(path, registry=data_registry))
    _run(first, cell)
    second = build_tree(load_tree(path, registry=data_registry))
    comb = next(n for n in second.iterate() if n.name == "Comb")
    comb.setup(robot=cell)
    comb.initialise()  # before its own Measure ran: the first tree's value is not seen
    assert comb.outcome is not None and "has no value yet" in comb.outcome.reason
