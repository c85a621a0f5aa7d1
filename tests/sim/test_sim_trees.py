"""Every tree in trees/ runs in MuJoCo on the small preset, and trials are deterministic."""

from __future__ import annotations

import json
from importlib.resources import files
from pathlib import Path

import pytest

from bt_cable.cli.bt_run import main

pytestmark = pytest.mark.sim

TREES = sorted(p.name for p in Path(str(files("bt_cable.trees"))).glob("*.yaml"))


def _run(tree: str, out: Path, seed: int = 3, *extra: str) -> tuple[int, dict, dict]:
    path = Path(str(files("bt_cable.trees"))) / tree
    port_state = "occupied" if "occupied" in tree else "empty"
    code = main([str(path), "--backend", "sim", "--scene", "small", "--seed", str(seed),
                 "--port-state", port_state, "--budget", "90", "--out", str(out), *extra])
    record = json.loads((out / "record.json").read_text())
    result = json.loads((out / "result.json").read_text())
    return code, record, result


def test_the_trees_folder_is_not_empty() -> None:
    assert {"full_task.yaml", "p1_empty.yaml", "p4_occupied.yaml"} <= set(TREES)


@pytest.mark.parametrize("tree", TREES)
def test_every_tree_runs_to_an_end_in_physics(tree: str, tmp_path: Path,
                                              capsys: pytest.CaptureFixture[str]) -> None:
    code, record, result = _run(tree, tmp_path)
    # The tree ran to its own end: no crash, no diverged physics, no exhausted budget.
    assert record["outcome"] in ("success", "failure"), record["reason"]
    assert code == (0 if record["outcome"] == "success" else 1)
    clearance = result["clearance"]
    assert 0.0 <= clearance["after"] <= 1.0 and 0.0 <= clearance["before"] <= 1.0
    assert result["backend"]["scene"]["preset"] == "small"
    for stage in ("before", "after"):
        assert (tmp_path / f"clearance_{stage}_overlay.png").stat().st_size > 0
    assert (tmp_path / "snapshot_final.svg").exists()
    assert "Traceback" not in capsys.readouterr().err
    if tree.startswith("p") and record["outcome"] == "success":
        # A policy that completed moved cables: the region is not as it was.
        assert clearance["after"] != clearance["before"]


def test_same_seed_same_trial_new_seed_new_scene(tmp_path: Path) -> None:
    _, rec_a, res_a = _run("p2_empty.yaml", tmp_path / "a", 11)
    _, rec_b, res_b = _run("p2_empty.yaml", tmp_path / "b", 11)
    _, _, res_c = _run("p2_empty.yaml", tmp_path / "c", 12)
    for key in ("outcome", "sim_time", "ticks", "clearance"):
        assert res_a[key] == res_b[key], key
    assert rec_a["nodes"] == rec_b["nodes"]
    ticks_a = (tmp_path / "a" / "ticks.jsonl").read_text().splitlines()
    ticks_b = (tmp_path / "b" / "ticks.jsonl").read_text().splitlines()
    assert ticks_a == ticks_b  # every status change, measurement and evidence, bit for bit
    assert res_a["backend"]["randomization"] == res_b["backend"]["randomization"]
    assert res_a["backend"]["randomization"] != res_c["backend"]["randomization"]
    assert res_a["clearance"]["before"] != res_c["clearance"]["before"]
