"""Runner: how runs end (success, failure, budget, fault, error, interrupt) and what is recorded."""

from __future__ import annotations

import json

import pytest
from run_doubles import NoopCell, Scripted, seq

from bt_cable.errors import ConfigurationError
from bt_cable.nodes.decorators import Retry
from bt_cable.recording.run_folder import RunFolder
from bt_cable.runner import Runner


def test_success_ticks_on_backend_clock_and_stops_cell() -> None:
    a, b = Scripted("A", "RS"), Scripted("B", "S")
    cell = NoopCell()
    record = Runner(seq("Root", a, b), cell, tick_rate_hz=50).run()
    assert record.outcome == "success" and record.ok
    assert record.ticks == 2
    assert record.duration_s == pytest.approx(0.02)
    assert cell.advances == [pytest.approx(0.02)]
    assert cell.safe_stops == 1
    assert record.nodes["/Root/A"].status == "SUCCESS"
    assert record.nodes["/Root/A"].successes == 1
    assert record.attribution.failure is None


def test_setup_binds_robot_and_operator() -> None:
    leaf = Scripted("A", "S")
    cell = NoopCell()
    operator = object()
    Runner(seq("Root", leaf), cell, operator=operator).run()
    assert leaf.setup_kwargs["robot"] is cell
    assert leaf.setup_kwargs["operator"] is operator


def test_failure_names_the_failing_leaf() -> None:
    leaf = Scripted("Comb", "RRF", reason="prongs stuck", evidence={"fz": -16.5})
    record = Runner(seq("Root", Scripted("Insert", "S"), leaf), NoopCell()).run()
    assert record.outcome == "failure"
    assert record.ticks == 3
    trace = record.attribution.failure
    assert trace is not None
    assert trace.path == "/Root/Comb"
    assert trace.reason == "prongs stuck (attempt 1)"
    assert trace.evidence["fz"] == -16.5
    assert record.nodes["/Root/Comb"].failures == 1


def test_budget_ends_run_and_halts_running_leaf() -> None:
    leaf = Scripted("Forever", "R")
    cell = NoopCell()
    record = Runner(seq("Root", leaf), cell, tick_rate_hz=50, budget_s=0.5).run()
    assert record.outcome == "budget"
    assert record.ticks == 25
    assert record.duration_s == pytest.approx(0.5)
    assert leaf.halts == 1  # the tree was stopped
    assert cell.safe_stops == 1
    assert record.attribution.running == ["/Root/Forever"]


def test_fault_ends_run_without_raising() -> None:
    cell = NoopCell(fault_at=0.1)
    record = Runner(seq("Root", Scripted("Forever", "R")), cell, tick_rate_hz=50).run()
    assert record.outcome == "fault"
    assert record.reason == "protective stop (test)"
    assert record.ticks == 5
    assert cell.safe_stops == 1
    assert "protective stop" in record.attribution.note


def test_leaf_exception_is_an_error_with_the_node_path() -> None:
    cell = NoopCell()
    runner = Runner(seq("Root", Scripted("Ok", "S"), Scripted("Bad", "RX")), cell)
    record = runner.run()
    assert record.outcome == "error"
    assert record.error is not None
    assert record.error.path == "/Root/Bad"
    assert "RuntimeError: Bad blew up" in record.error.message
    assert "Traceback" in record.error.traceback
    assert cell.safe_stops == 1
    assert runner.tracker.snapshot().find("/Root/Bad").status == "ERROR"


def test_backend_exception_is_an_error_without_a_node() -> None:
    record = Runner(seq("Root", Scripted("A", "R")), NoopCell(raise_at=0.04)).run()
    assert record.outcome == "error"
    assert record.error is not None and record.error.path is None
    assert "physics diverged" in record.reason


def test_keyboard_interrupt_writes_record_and_calls_safe_stop(tmp_path) -> None:
    cell = NoopCell(interrupt_at=0.1)
    folder = RunFolder(tmp_path / "run", metadata={"seed": 3})
    record = Runner(seq("Root", Scripted("A", "R")), cell, recorder=folder).run()
    assert record.outcome == "interrupted"
    assert cell.safe_stops == 1
    data = json.loads((tmp_path / "run" / "record.json").read_text())
    assert data["outcome"] == "interrupted" and data["finished"] is True
    assert data["run"]["seed"] == 3
    lines = (tmp_path / "run" / "ticks.jsonl").read_text().splitlines()
    assert [json.loads(x)["new"] for x in lines] == ["RUNNING", "RUNNING"]  # leaf, root


def test_keyboard_interrupt_inside_a_leaf() -> None:
    cell = NoopCell()
    record = Runner(seq("Root", Scripted("A", "RK")), cell).run()
    assert record.outcome == "interrupted"
    assert record.ticks == 2
    assert cell.safe_stops == 1


def test_safe_stop_failure_is_recorded_not_raised() -> None:
    class Grumpy(NoopCell):
        def safe_stop(self) -> None:
            raise OSError("link lost")

    record = Runner(seq("Root", Scripted("A", "S")), Grumpy()).run()
    assert record.outcome == "success"
    assert record.stop_errors == ["cell.safe_stop(): OSError: link lost"]


def test_retry_counts_and_recovered_failure_in_one_tick() -> None:
    leaf = Scripted("Comb", "F", "F", "S", reason="missed")
    retry = Retry("RetryComb", leaf, attempts=3)
    record = Runner(seq("Root", retry), NoopCell()).run()
    assert record.outcome == "success"
    assert record.ticks == 1  # bt_cable's retry restarts in the same tick
    assert record.nodes["/Root/RetryComb/Comb"].failures == 2
    assert record.nodes["/Root/RetryComb/Comb"].successes == 1
    recovered = record.attribution.recovered
    assert [t.reason for t in recovered] == ["missed (attempt 1)", "missed (attempt 2)"]
    assert all(t.recovered for t in recovered)


def test_record_to_dict_is_json() -> None:
    record = Runner(seq("Root", Scripted("A", "F")), NoopCell()).run()
    data = json.loads(json.dumps(record.to_dict()))
    assert data["outcome"] == "failure"
    assert data["attribution"]["failure"]["path"] == "/Root/A"
    assert "chain_text" in data["attribution"]["failure"]


@pytest.mark.parametrize("kwargs", [{"tick_rate_hz": 0}, {"budget_s": -1.0}])
def test_bad_runner_arguments(kwargs: dict[str, float]) -> None:
    with pytest.raises(ConfigurationError):
        Runner(seq("Root", Scripted("A")), NoopCell(), **kwargs)
