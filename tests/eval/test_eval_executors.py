"""Executors with fake trial functions: same records everywhere, crashes recorded, resume."""

from __future__ import annotations

import io
from pathlib import Path

import eval_doubles
import pytest

from bt_cable.errors import ConfigurationError
from bt_cable.eval.executors import LocalPoolExecutor, SerialExecutor, make_executor
from bt_cable.eval.run import run_sweep
from bt_cable.eval.store import ResultStore
from bt_cable.eval.sweep import Sweep
from bt_cable.eval.sweep_file import sweep_from_mapping


def _sweep(function: str, seeds: str = "0:4", name: str = "fake") -> Sweep:
    return sweep_from_mapping({"trees": ["p1_empty", "p2_empty"], "port_states": ["empty"],
                               "seeds": seeds, "trial_function": f"eval_doubles:{function}"},
                              default_name=name)


def _comparable(folder: Path) -> list[dict[str, object]]:
    with ResultStore(folder / "eval.sqlite") as store:
        return [r.comparable() for r in store.records()]


def test_serial_and_local_pool_give_identical_records(tmp_path: Path) -> None:
    sweep = _sweep("fake_trial")
    out = io.StringIO()
    a = run_sweep(sweep, tmp_path / "a", SerialExecutor(), stream=out)
    b = run_sweep(sweep, tmp_path / "b", LocalPoolExecutor(jobs=2), stream=io.StringIO())
    assert (a.ran, b.ran, a.errors) == (8, 8, 0)
    assert _comparable(tmp_path / "a") == _comparable(tmp_path / "b")
    with ResultStore(tmp_path / "b" / "eval.sqlite") as store:
        workers = {r.worker for r in store.records()}
    assert all(w.rsplit(":", 1)[1].isdigit() for w in workers)
    again = run_sweep(sweep, tmp_path / "a", SerialExecutor(), stream=out)
    assert (again.ran, again.skipped) == (0, 8)
    assert "8 already recorded, 0 to run" in out.getvalue()


def test_a_crashing_trial_is_recorded_as_error_and_the_sweep_goes_on(tmp_path: Path) -> None:
    summary = run_sweep(_sweep("crashing_trial"), tmp_path, SerialExecutor(),
                        stream=io.StringIO())
    assert (summary.ran, summary.errors) == (8, 2)
    with ResultStore(tmp_path / "eval.sqlite") as store:
        records = store.records()
    errors = [r for r in records if r.outcome == "error"]
    assert {r.key.seed for r in errors} == {eval_doubles.RAISE_SEED}
    assert errors[0].reason == "RuntimeError: injected crash on seed 1"
    assert "Traceback" in (errors[0].error or "") and errors[0].cleared is None
    assert sum(r.outcome == "success" for r in records) == 6


def test_retry_errors_runs_them_again(tmp_path: Path) -> None:
    run_sweep(_sweep("crashing_trial"), tmp_path, SerialExecutor(), stream=io.StringIO())
    summary = run_sweep(_sweep("crashing_trial"), tmp_path, SerialExecutor(),
                        stream=io.StringIO(), retry_errors=True)
    assert (summary.skipped, summary.ran, summary.errors) == (6, 2, 2)


def test_a_dead_worker_costs_its_running_trial_only(tmp_path: Path) -> None:
    summary = run_sweep(_sweep("dying_trial"), tmp_path, LocalPoolExecutor(jobs=2),
                        stream=io.StringIO())
    assert summary.ran == 8
    with ResultStore(tmp_path / "eval.sqlite") as store:
        records = {(r.key.tree, r.key.seed): r for r in store.records()}
    dead = records[("p1_empty", eval_doubles.EXIT_SEED)]
    assert dead.outcome == "error" and dead.reason == "worker process died (exit code 3)"
    assert records[("p2_empty", eval_doubles.EXIT_SEED)].outcome == "success"
    assert sum(r.outcome == "error" for r in records.values()) == 1


def test_a_locked_run_folder_is_refused(tmp_path: Path) -> None:
    from bt_cable.eval.run import run_lock

    with run_lock(tmp_path), pytest.raises(ConfigurationError, match="another bt-eval run"):
        run_sweep(_sweep("fake_trial"), tmp_path, SerialExecutor(), stream=io.StringIO())


def test_make_executor_names() -> None:
    assert isinstance(make_executor("local", jobs=1), LocalPoolExecutor)
    with pytest.raises(ConfigurationError, match="expected local, ray, serial"):
        make_executor("dask")
    with pytest.raises(ConfigurationError, match="jobs must be at least 1"):
        make_executor("local", jobs=0)


def test_ray_executor_matches_serial(tmp_path: Path) -> None:
    ray = pytest.importorskip("ray")
    from bt_cable.eval.executors import RayExecutor

    sweep = _sweep("fake_trial", seeds="0:2")
    run_sweep(sweep, tmp_path / "a", SerialExecutor(), stream=io.StringIO())
    ray.init(address="local", num_cpus=1, include_dashboard=False, log_to_driver=False,
             runtime_env={"env_vars": {"PYTHONPATH": str(Path(eval_doubles.__file__).parent)}})
    try:
        run_sweep(sweep, tmp_path / "b", RayExecutor(), stream=io.StringIO())
    finally:
        ray.shutdown()
    assert _comparable(tmp_path / "a") == _comparable(tmp_path / "b")
