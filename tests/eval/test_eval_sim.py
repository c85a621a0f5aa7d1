"""bt-eval on real MuJoCo scenes (small preset, 4 cables): executors agree, kill -9 resumes."""

from __future__ import annotations

import io
import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from bt_cable.cli.bt_eval import main
from bt_cable.eval.executors import LocalPoolExecutor
from bt_cable.eval.record import TrialKey
from bt_cable.eval.run import run_sweep
from bt_cable.eval.store import ResultStore
from bt_cable.eval.sweep_file import sweep_from_mapping

pytestmark = pytest.mark.sim

AXES = ["--trees", "p1_empty", "p2_empty", "--port-states", "empty", "--seeds", "0:2",
        "--cables", "4", "--name", "simtest"]
SWEEP = {"name": "simtest", "trees": ["p1_empty", "p2_empty"], "port_states": ["empty"],
         "seeds": "0:2", "cables": 4}


def _comparable(folder: Path) -> list[dict[str, object]]:
    with ResultStore(folder / "eval.sqlite") as store:
        return [r.comparable() for r in store.records("simtest")]


@pytest.fixture(scope="module")
def pool_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    folder = tmp_path_factory.mktemp("pool")
    summary = run_sweep(sweep_from_mapping(SWEEP), folder, LocalPoolExecutor(jobs=2),
                        stream=io.StringIO())
    assert (summary.ran, summary.errors) == (4, 0)
    return folder


def test_scenes_are_shared_and_records_complete(pool_run: Path) -> None:
    with ResultStore(pool_run / "eval.sqlite") as store:
        records = store.records("simtest")
    assert len(records) == 4
    for seed in (0, 1):  # common random numbers: both trees start from the same scene
        same = [r for r in records if r.key.seed == seed]
        assert same[0].occlusion_before == same[1].occlusion_before
        assert same[0].density_before == same[1].density_before
    assert records[0].occlusion_before != records[1].occlusion_before  # seeds differ
    for r in records:
        assert r.measured and r.outcome in ("success", "failure", "budget")
        assert r.density_before is not None and len(r.density_before) == 16
        assert len(r.density_before[0]) == 32
        assert r.result["backend"]["seed"] == r.key.seed
        assert r.result["backend"]["scene"]["n_cables"] == 4


def test_ray_gives_the_local_pool_records(pool_run: Path, tmp_path: Path) -> None:
    pytest.importorskip("ray")
    status = main(["run", *AXES, "--executor", "ray", "--jobs", "1", "--out", str(tmp_path)])
    assert status == 0
    assert _comparable(tmp_path) == _comparable(pool_run)


def test_sigkill_mid_sweep_then_resume_records_each_trial_once(pool_run: Path,
                                                               tmp_path: Path) -> None:
    store = tmp_path / "eval.sqlite"
    process = subprocess.Popen(
        [sys.executable, "-m", "bt_cable.cli.bt_eval", "run", *AXES, "--jobs", "1",
         "--out", str(tmp_path)], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
        start_new_session=True)
    seen: set[tuple[object, ...]] = set()
    deadline = time.monotonic() + 120
    try:
        while time.monotonic() < deadline and process.poll() is None:
            if store.exists():
                try:
                    with sqlite3.connect(store) as conn:
                        seen = set(conn.execute(
                            "SELECT sweep, tree, port_state, env_class, preset, seed "
                            "FROM trials"))
                except sqlite3.OperationalError:
                    seen = set()
                if seen:
                    break
            time.sleep(0.2)
    finally:
        alive = process.poll() is None
        if alive:
            os.killpg(process.pid, signal.SIGKILL)  # the CLI and its worker, mid-sweep
        process.wait()
    assert alive and seen, process.stderr.read().decode() if process.stderr else ""
    with ResultStore(store) as opened:
        after_kill = {tuple(k) for k in opened.finished_keys("simtest")}
    assert seen <= after_kill and len(after_kill) < 4
    assert main(["run", *AXES, "--jobs", "1", "--out", str(tmp_path)]) == 0
    with ResultStore(store) as opened:
        keys = [r.key for r in opened.records("simtest")]
    assert sorted(keys) == sorted(TrialKey("simtest", t, "empty", "semi-chaotic", "small", s)
                                  for t in ("p1_empty", "p2_empty") for s in (0, 1))
    assert _comparable(tmp_path) == _comparable(pool_run)
