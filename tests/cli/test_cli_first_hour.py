"""The first hour of a new user (issue 18): each friction, as the user now sees it."""

from __future__ import annotations

import io
import os
import re
import shutil
import tomllib
from importlib import resources
from importlib.metadata import version
from pathlib import Path

import pytest
from tree_texts import PRONGS_TREE

from bt_cable import backends
from bt_cable.cli import bt_eval, bt_run
from bt_cable.cli.common import choose_gl_backend

ROOT = Path(__file__).resolve().parents[2]
PRONGS = PRONGS_TREE
ASKING = PRONGS.replace("      - Close\n", "      - Close\n      - EscalateToOperator\n")


@pytest.fixture
def test_backend(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(backends.BACKENDS, "sim", "run_doubles:create_backend")


def test_egl_is_chosen_when_there_is_no_display() -> None:
    env: dict[str, str] = {}
    note = choose_gl_backend(env, platform="linux")
    assert env["MUJOCO_GL"] == "egl"
    assert note is not None and "no display" in note and "MUJOCO_GL=egl" in note
    assert choose_gl_backend(env, platform="linux") is None  # said once: it is set now
    assert choose_gl_backend({"DISPLAY": ":0"}, platform="linux") is None
    assert choose_gl_backend({"MUJOCO_GL": "osmesa"}, platform="linux") is None
    assert choose_gl_backend({}, platform="darwin") is None


@pytest.mark.usefixtures("test_backend")
def test_bt_run_says_once_that_it_chose_egl(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                            capsys: pytest.CaptureFixture[str]) -> None:
    for name in ("MUJOCO_GL", "DISPLAY", "WAYLAND_DISPLAY"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setattr(bt_run.sys, "platform", "linux")
    tree = tmp_path / "prongs.yaml"
    tree.write_text(PRONGS)
    other = tmp_path / "again.yaml"
    other.write_text(PRONGS)
    assert bt_run.main([str(tree), str(other), "--out", str(tmp_path / "runs")]) == 0
    err = capsys.readouterr().err
    assert err.count("rendering offscreen with EGL") == 1
    assert os.environ["MUJOCO_GL"] == "egl"


def test_help_lists_the_scene_presets(capsys: pytest.CaptureFixture[str]) -> None:
    assert bt_run.main(["--help"]) == 0
    out = " ".join(capsys.readouterr().out.split())
    assert "sim scene preset: small or default (default default)" in out


def test_the_presets_in_help_are_the_scenes(capsys: pytest.CaptureFixture[str]) -> None:
    from bt_cable.sim.scene import PRESETS

    assert tuple(PRESETS) == bt_run.SCENE_PRESETS


def test_a_bad_preset_is_a_clean_message(tmp_path: Path,
                                         capsys: pytest.CaptureFixture[str]) -> None:
    tree = tmp_path / "prongs.yaml"
    tree.write_text(PRONGS)
    assert bt_run.main([str(tree), "--scene", "huge", "--out", str(tmp_path / "r")]) == 2
    err = capsys.readouterr().err
    assert "unknown scene preset 'huge' (presets: small, default)" in err
    assert "[" not in err  # no Python list repr


def test_a_copied_cell_example_still_finds_its_segmentation(tmp_path: Path) -> None:
    from bt_cable.robots.hardware.config import load_cell_config

    shutil.copy(ROOT / "examples" / "cell.yaml", tmp_path / "cell.yaml")
    cell = load_cell_config(tmp_path / "cell.yaml")
    assert cell.camera is not None and cell.camera.segmentation is not None
    packaged = resources.files("bt_cable.perception.models").joinpath("segmentation_sim.yaml")
    assert cell.camera.segmentation == Path(str(packaged))
    assert cell.camera.segmentation.samefile(ROOT / "examples" / "segmentation_sim.yaml")


@pytest.mark.usefixtures("test_backend")
def test_snapshot_and_summary_share_one_clock_and_tick_count(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    tree = tmp_path / "prongs.yaml"
    tree.write_text(PRONGS)
    assert bt_run.main([str(tree), "--out", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    snap = re.search(r"^after (\d+) ticks, t = ([\d.]+) s$", out, re.M)
    summary = re.search(r"^outcome: success  \[(\d+) ticks, [\d.]+ s backend time "
                        r"\(t = [\d.]+ \.\. ([\d.]+) s\)", out, re.M)
    assert snap is not None and summary is not None, out
    assert snap.groups() == summary.groups()
    assert "— earlier" not in out
    svg = (tmp_path / "run" / "snapshot_final.svg").read_text()
    assert f"after {snap.group(1)} ticks, t = {snap.group(2)} s" in svg


@pytest.mark.usefixtures("test_backend")
def test_the_operator_notice_only_for_trees_that_ask(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
        capsys: pytest.CaptureFixture[str]) -> None:
    monkeypatch.setattr(bt_run.sys, "stdin", io.StringIO(""))  # not a TTY, even under -s
    quiet, asking = tmp_path / "quiet.yaml", tmp_path / "asking.yaml"
    quiet.write_text(PRONGS)
    asking.write_text(ASKING)
    notice = "operator questions are answered 'abort'"
    bt_run.main([str(quiet), "--out", str(tmp_path / "q")])
    assert notice not in capsys.readouterr().out
    bt_run.main([str(asking), "--out", str(tmp_path / "a")])
    assert notice in capsys.readouterr().out


@pytest.mark.parametrize("folder", sorted(p for p in (ROOT / "docs" / "results").iterdir()
                                          if p.is_dir()), ids=lambda p: p.name)
def test_bt_eval_status_reads_every_published_result_folder(
        folder: Path, capsys: pytest.CaptureFixture[str]) -> None:
    assert bt_eval.main(["status", str(folder)]) == 0
    out = capsys.readouterr().out
    assert re.search(r"trials recorded|no trials recorded yet \(\d+ planned|not a sweep", out)


def test_py_typed_is_shipped() -> None:
    assert resources.files("bt_cable").joinpath("py.typed").is_file()
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    patterns = data["tool"]["setuptools"]["package-data"]["bt_cable"]
    assert "py.typed" in patterns


@pytest.mark.parametrize("cli", [bt_run, bt_eval], ids=["bt-run", "bt-eval"])
def test_version(cli: object, capsys: pytest.CaptureFixture[str]) -> None:
    assert cli.main(["--version"]) == 0  # type: ignore[attr-defined]
    assert capsys.readouterr().out.strip() == (
        f"{cli.PROG} (bt-cable) {version('bt-cable')}")  # type: ignore[attr-defined]
