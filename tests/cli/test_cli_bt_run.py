"""bt-run: modes without a run, checks, runs against a test backend, exit codes and errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

import bt_cable.backends as backends
from bt_cable.cli.bt_run import build_parser, main

PRONGS = """\
bt_cable: 1
name: prongs
params:
  open.angle: 30 deg
root:
  sequence:
    name: Prongs
    children:
      - Open: {angle: "${open.angle}"}
      - Close
"""

BAD = """\
bt_cable: 1
root:
  sequence:
    children:
      - Cmob: {length: 4 cm}
"""


@pytest.fixture
def trees(tmp_path: Path) -> dict[str, Path]:
    good = tmp_path / "prongs.yaml"
    good.write_text(PRONGS)
    bad = tmp_path / "bad.yaml"
    bad.write_text(BAD)
    return {"good": good, "bad": bad}


@pytest.fixture
def test_backends(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(backends.BACKENDS, "sim", "run_doubles:create_backend")
    monkeypatch.setitem(backends.BACKENDS, "stuck", "run_doubles:create_stuck_backend")
    monkeypatch.setitem(backends.BACKENDS, "broken", "run_doubles:create_broken_backend")


def test_list_nodes(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--list-nodes"]) == 0
    out = capsys.readouterr().out
    for name in ("Comb", "Insert", "retry", "sequence"):
        assert name in out
    # Outputs are listed with their types, after the parameters of their leaf.
    assess = out[out.index("  AssessClutter (leaf)"):]
    across = next(line for line in assess.splitlines() if "-> across" in line)
    assert "choice (left | right | up | down)" in across and "output" in across
    assert any("-> start_vertical" in line and "length [m]" in line
               for line in assess.splitlines())


def test_schema_is_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--schema"]) == 0
    schema = json.loads(capsys.readouterr().out)
    assert isinstance(schema, dict) and schema
    assess = schema["definitions"]["node.AssessClutter"]
    assert assess["x-bt-cable-outputs"]["open_angle"]["unit"] == "rad"
    assert "Outputs: occlusion" in assess["description"]


def test_check_good_and_bad(trees: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["--check", str(trees["good"])]) == 0
    assert capsys.readouterr().out == f"ok: {trees['good']}\n"
    assert main(["--check", str(trees["good"]), str(trees["bad"])]) == 2
    captured = capsys.readouterr()
    assert f"ok: {trees['good']}" in captured.out
    assert f"{trees['bad']}:5:" in captured.err and "Cmob" in captured.err
    assert "Traceback" not in captured.err


@pytest.mark.usefixtures("test_backends")
def test_successful_run_writes_folder(trees: dict[str, Path], tmp_path: Path,
                                      capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main([str(trees["good"]), "--out", str(out), "--seed", "4",
                 "--set", "open.angle=20deg", "--cables", "8"]) == 0
    stdout = capsys.readouterr().out
    assert "/Prongs/Open: started" in stdout
    assert "outcome: success" in stdout
    assert f"run folder: {out}" in stdout
    record = json.loads((out / "record.json").read_text())
    assert record["outcome"] == "success"
    assert record["run"]["seed"] == 4
    assert record["run"]["overrides"] == {"open.angle": "20deg"}
    assert record["run"]["backend_options"]["cables"] == 8
    opened = next(json.loads(line) for line in (out / "ticks.jsonl").read_text().splitlines()
                  if '"SUCCESS"' in line)
    assert opened["params"]["angle"] == pytest.approx(0.349066, abs=1e-6)  # 20 deg


@pytest.mark.usefixtures("test_backends")
def test_failed_run_exits_1_with_attribution(trees: dict[str, Path], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    status = main([str(trees["good"]), "--backend", "stuck", "--out", str(out),
                   "--snapshots", "every-change"])
    assert status == 1
    stdout = capsys.readouterr().out
    assert "outcome: failure" in stdout
    assert "failed: Open /Prongs/Open" in stdout and "stalled" in stdout
    assert f"snapshot: {out / 'snapshot_final.svg'}" in stdout
    assert (out / "snapshots" / "0001.svg").exists()


@pytest.mark.usefixtures("test_backends")
def test_budget_exhausted_exits_1(trees: dict[str, Path], tmp_path: Path,
                                  capsys: pytest.CaptureFixture[str]) -> None:
    status = main([str(trees["good"]), "--out", str(tmp_path / "r"), "--budget", "0.2"])
    assert status == 1
    assert "outcome: budget" in capsys.readouterr().out


@pytest.mark.parametrize("argv, message", [
    (["--tick-rate", "0", "x.yaml"], "expected a positive number"),
    (["--port-state", "full", "x.yaml"], "invalid choice: 'full'"),
    (["--bogus"], "unrecognized arguments: --bogus"),
    ([], "no tree file given"),
    (["--set", "novalue", "x.yaml"], "--set expects name=value"),
])
def test_bad_arguments_exit_2_without_traceback(argv: list[str], message: str,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "bt-run: error: " in err and message in err
    assert "Traceback" not in err


def test_bad_tree_exits_2(trees: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(trees["bad"])]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"bt-run: error: {trees['bad']}:5:")
    assert "Traceback" not in err


@pytest.mark.usefixtures("test_backends")
def test_unknown_backend_lists_known(trees: dict[str, Path],
                                     capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(trees["good"]), "--backend", "moon"]) == 2
    err = capsys.readouterr().err
    assert "unknown backend 'moon'" in err and "hardware, sim" in err


@pytest.mark.usefixtures("test_backends")
def test_backend_failing_to_start_exits_1_and_debug_shows_traceback(
        trees: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    argv = [str(trees["good"]), "--backend", "broken"]
    assert main([*argv, "--out", str(tmp_path / "a")]) == 1
    err = capsys.readouterr().err
    assert "backend 'broken' failed to start: OSError: no display" in err
    assert "Traceback" not in err
    assert main([*argv, "--out", str(tmp_path / "b"), "--debug"]) == 1
    assert "Traceback" in capsys.readouterr().err


@pytest.mark.parametrize("flags, message", [
    (["--scene", "huge"], "(--scene huge): unknown scene preset 'huge' (presets: small, default)"),
    (["--cables", "40", "--port-state", "empty"],
     "(--cables 40 --port-state empty): n_cables must be an integer in 1..31"),
])
def test_bad_scene_options_exit_2_before_the_run_folder(
        trees: dict[str, Path], tmp_path: Path, flags: list[str], message: str,
        capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    assert main([str(trees["good"]), "--out", str(out), *flags]) == 2
    err = capsys.readouterr().err
    assert err.startswith("bt-run: error: backend 'sim' refuses its options ")
    assert message in err and "Traceback" not in err
    assert not out.exists()


def test_debug_shows_traceback_for_bad_input(trees: dict[str, Path],
                                             capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(trees["bad"]), "--debug"]) == 2
    assert "Traceback" in capsys.readouterr().err


def test_missing_tree_file(tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(tmp_path / "nope.yaml")]) == 2
    err = capsys.readouterr().err
    assert "nope.yaml" in err and "Traceback" not in err


def test_parser_defaults() -> None:
    args = build_parser().parse_args(["t.yaml"])
    assert (args.backend, args.seed, args.tick_rate, args.snapshots) == ("sim", 0, 50.0, "end")


def test_default_run_folder_name(trees: dict[str, Path], tmp_path: Path,
                                 monkeypatch: pytest.MonkeyPatch,
                                 capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setitem(backends.BACKENDS, "sim", "run_doubles:create_backend")
    monkeypatch.chdir(tmp_path)
    assert main([str(trees["good"]), "--seed", "9"]) == 0
    (folder,) = (tmp_path / "runs").iterdir()
    assert folder.name.endswith("-prongs-seed9") and folder.name[:8].isdigit()
    capsys.readouterr()
