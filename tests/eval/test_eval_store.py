"""The result store: schema, WAL mode, unique keys, round trips, resume checks."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import pytest

from bt_cable.errors import ConfigurationError
from bt_cable.eval.record import TrialKey, TrialRecord
from bt_cable.eval.store import SCHEMA_VERSION, ResultStore


def _record(seed: int, **kw: object) -> TrialRecord:
    key = TrialKey("s", "p1_empty", "empty", "semi-chaotic", "small", seed)
    return TrialRecord(key=key, policy="p1", outcome="success", cleared=True,
                       cleared_before=False, occlusion_before=0.3, occlusion_after=0.0,
                       threshold=0.01, density_before=[[0.25, 1.0]], result={"a": [1, 2]},
                       wall_time=1.5, worker="h:1", **kw)  # type: ignore[arg-type]


def test_schema_wal_and_unique_key(tmp_path: Path) -> None:
    path = tmp_path / "eval.sqlite"
    with ResultStore(path) as store:
        assert store.journal_mode == "wal"
        assert store.add(_record(0))
        assert not store.add(_record(0, reason="again"))  # same key: ignored
        assert store.count("s") == 1
    conn = sqlite3.connect(path)
    columns = [r[1] for r in conn.execute("PRAGMA table_info(trials)")]
    assert columns[:7] == ["id", "sweep", "tree", "port_state", "env_class", "preset", "seed"]
    assert {"cleared", "occlusion_after", "density_after", "failed_path", "error"} <= \
        set(columns)
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert conn.execute("SELECT value FROM meta WHERE key='schema_version'").fetchone()[0] == \
        str(SCHEMA_VERSION)
    with pytest.raises(sqlite3.IntegrityError):
        conn.execute("INSERT INTO trials (sweep, tree, port_state, env_class, preset, seed, "
                     "policy, outcome, reason, sim_time, ticks, tree_sha, result, wall_time, "
                     "settle_wall_time, worker, finished_at) SELECT sweep, tree, port_state, "
                     "env_class, preset, seed, policy, outcome, reason, sim_time, ticks, "
                     "tree_sha, result, wall_time, settle_wall_time, worker, finished_at "
                     "FROM trials")


def test_round_trip_keeps_every_field(tmp_path: Path) -> None:
    record = _record(3, failed_path="/P1/Open", failed_type="Open", failed_reason="stuck")
    with ResultStore(tmp_path / "eval.sqlite") as store:
        store.add(record)
        [back] = store.records("s")
    assert back.finished_at
    assert back.comparable() == record.comparable()
    assert back.cleared is True and back.density_after is None
    assert back.wall_time == 1.5 and back.worker == "h:1"


def test_a_committed_record_is_visible_to_another_connection(tmp_path: Path) -> None:
    path = tmp_path / "eval.sqlite"
    store = ResultStore(path)
    store.add(_record(1))
    reader = sqlite3.connect(path)  # a reader while the writer is open (WAL)
    assert reader.execute("SELECT COUNT(*) FROM trials").fetchone()[0] == 1
    store.close()


def test_resume_refuses_other_settings_but_allows_new_trees(tmp_path: Path) -> None:
    identity = {"settings": {"cables": 4}, "trees": {"p1_empty": {"file": "p1_empty.yaml",
                                                                  "overrides": {}}}}
    with ResultStore(tmp_path / "eval.sqlite") as store:
        assert store.register_sweep("s", identity, {"seeds": [0]})
        assert not store.register_sweep("s", identity, {"seeds": [0, 1]})
        assert store.sweep_spec("s") == {"seeds": [0, 1]}
        grown = {"settings": {"cables": 4}, "trees": {"p2_empty": {"file": "p2_empty.yaml",
                                                                   "overrides": {}}}}
        assert not store.register_sweep("s", grown, {})
        with pytest.raises(ConfigurationError, match="cables: stored 4, now 5"):
            store.register_sweep("s", {"settings": {"cables": 5}, "trees": {}}, {})
        changed = {"settings": {"cables": 4}, "trees": {
            "p1_empty": {"file": "p1_empty.yaml", "overrides": {"open.angle": "30 deg"}}}}
        with pytest.raises(ConfigurationError, match="tree p1_empty"):
            store.register_sweep("s", changed, {})


def test_not_a_store_is_a_clear_error(tmp_path: Path) -> None:
    path = tmp_path / "eval.sqlite"
    path.write_bytes(b"this is not sqlite" * 100)
    with pytest.raises(ConfigurationError, match="not a bt-eval result store"):
        ResultStore(path)
