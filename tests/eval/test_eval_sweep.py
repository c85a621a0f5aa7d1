"""Sweeps: seeds syntax, the port-state rule, grouping by scene, sweep-file validation."""

from __future__ import annotations

from pathlib import Path

import pytest

from bt_cable.errors import ConfigurationError
from bt_cable.eval.record import TrialKey
from bt_cable.eval.sweep import parse_seeds, policy_label, port_state_of
from bt_cable.eval.sweep_file import SweepFileError, read_sweep_file, sweep_from_mapping


def test_parse_seeds_forms() -> None:
    assert parse_seeds("0:4") == (0, 1, 2, 3)
    assert parse_seeds("0:10:5") == (0, 5)
    assert parse_seeds("1,4, 9,4") == (1, 4, 9)
    assert parse_seeds("2:4,7") == (2, 3, 7)
    assert parse_seeds(3) == (3,)
    assert parse_seeds([5, 6]) == (5, 6)


@pytest.mark.parametrize(("text", "match"), [
    ("a:b", "START:STOP"), ("5:2", "selects no seed"), ("0:4:0", "positive step"),
    ("-1", ">= 0"), ([1.5], "integers"),
])
def test_parse_seeds_rejects(text: object, match: str) -> None:
    with pytest.raises(ConfigurationError, match=match):
        parse_seeds(text)  # type: ignore[arg-type]


def test_port_state_rule_and_policy_labels() -> None:
    assert port_state_of("p4_empty") == "empty"
    assert port_state_of("p4_occupied") == "occupied"
    assert port_state_of("full_task") is None
    assert policy_label("p4_occupied") == "p4"
    assert policy_label("full_task") == "full_task"


def test_groups_share_scenes_across_trees_and_follow_the_port_rule() -> None:
    sweep = sweep_from_mapping({"trees": ["p1_empty", "p1_occupied", "full_task"],
                                "seeds": "0:2"}, default_name="s")
    states = {t.name: t.port_states for t in sweep.trees}
    assert states == {"p1_empty": ("empty",), "p1_occupied": ("occupied",),
                      "full_task": ("empty", "occupied")}
    groups = sweep.groups()
    assert len(groups) == 4  # 2 seeds x 2 port states, one group per scene
    by_scene = {(g.scene.seed, g.scene.port_state): [t.name for t in g.trees] for g in groups}
    assert by_scene[(0, "empty")] == ["p1_empty", "full_task"]
    assert by_scene[(1, "occupied")] == ["p1_occupied", "full_task"]
    assert len(sweep.keys()) == 8
    done = {TrialKey("s", "full_task", "empty", "semi-chaotic", "small", 0)}
    assert [t.name for t in sweep.groups(skip=done)[0].trees] == ["p1_empty"]


def test_all_port_states_and_per_tree_override(tmp_path: Path) -> None:
    sweep = sweep_from_mapping({"trees": ["p1_empty"], "all_port_states": True})
    assert sweep.trees[0].port_states == ("empty", "occupied")
    sweep = sweep_from_mapping({"trees": [{"file": "p4_empty", "name": "p4_long",
                                           "set": {"comb.length": "6 cm"},
                                           "port_states": ["occupied"]}]})
    tree = sweep.trees[0]
    assert (tree.name, tree.policy, tree.port_states) == ("p4_long", "p4_long", ("occupied",))
    assert tree.overrides == (("comb.length", "6 cm"),)


def test_sweep_file_is_validated_with_named_keys(tmp_path: Path) -> None:
    path = tmp_path / "s.yaml"
    path.write_text("bt_eval: 1\ntrees: [p1_empty]\nseedz: 3\n")
    with pytest.raises(ConfigurationError,
                       match=r"s.yaml:3:1: unknown key 'seedz'; did you mean 'seeds'\?"):
        sweep_from_mapping(read_sweep_file(path), where=str(path))
    path.write_text("trees: [p1_empty]\n")
    with pytest.raises(ConfigurationError, match="expected `bt_eval: 1`"):
        read_sweep_file(path)
    path.write_text("bt_eval: 1\ntrees: [p1_empty\nseeds: 3\n")
    with pytest.raises(ConfigurationError,
                       match=r"s\.yaml:3:6: invalid YAML: expected ',' or '\]', but got ':' "
                             r"\(while parsing a flow sequence started at 2:8\)$"):
        read_sweep_file(path)
    with pytest.raises(ConfigurationError, match="env_classes: unknown 'messy'"):
        sweep_from_mapping({"trees": ["p1_empty"], "env_classes": ["messy"]})
    with pytest.raises(ConfigurationError, match=r"clearance\.threshold"):
        sweep_from_mapping({"trees": ["p1_empty"], "clearance": {"threshold": "1 cm"}})
    with pytest.raises(ConfigurationError, match="run on no port state"):
        sweep_from_mapping({"trees": ["p1_empty"], "port_states": ["occupied"]})
    with pytest.raises(ConfigurationError, match="share the name p1_empty"):
        sweep_from_mapping({"trees": ["p1_empty", "trees/p1_empty.yaml"]})
    with pytest.raises(ConfigurationError, match=r"not found .*packaged: .*full_task\.yaml"):
        sweep_from_mapping({"trees": ["nope"]})


def test_sweep_file_quantities_and_relative_trees(tmp_path: Path) -> None:
    (tmp_path / "mine.yaml").write_text(Path("trees/p1_empty.yaml").read_text())
    path = tmp_path / "s.yaml"
    path.write_text("bt_eval: 1\nname: t2\ntrees: [mine.yaml]\nseeds: '0:3'\nbudget: 30 s\n"
                    "clearance: {region_width: 4 cm, threshold: 2 %}\npresets: [default]\n")
    sweep = sweep_from_mapping(read_sweep_file(path), base=tmp_path)
    assert sweep.name == "t2" and sweep.seeds == (0, 1, 2) and sweep.presets == ("default",)
    s = sweep.settings
    assert (s.budget_s, s.region_width, s.threshold) == (30.0, pytest.approx(0.04), 0.02)


def test_invalid_tree_is_reported_before_anything_runs(tmp_path: Path) -> None:
    bad = tmp_path / "bad_empty.yaml"
    bad.write_text("bt_cable: 1\nroot:\n  sequence:\n    children: [Cmob]\n")
    with pytest.raises(SweepFileError, match=r"bad_empty\.yaml:4:16: unknown node type 'Cmob'"):
        sweep_from_mapping({"trees": [str(bad)]})
