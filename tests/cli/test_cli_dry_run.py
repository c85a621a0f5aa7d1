"""bt-run --dry-run: a tree ticked in sim under the hardware cell file's safety envelope."""

from __future__ import annotations

import json
import os
import shutil
import sys
from pathlib import Path

import pytest

# mujoco picks its GL backend when first imported: if another test module imported it
# before MUJOCO_GL was set, rendering here would abort the whole process instead.
_GL_TOO_LATE = "mujoco" in sys.modules and "MUJOCO_GL" not in os.environ
os.environ.setdefault("MUJOCO_GL", "egl")
needs_gl = pytest.mark.skipif(_GL_TOO_LATE, reason="mujoco was imported before MUJOCO_GL was "
                              "set; run with MUJOCO_GL=egl (as `make test` does)")

from bt_cable.cli.bt_run import main  # noqa: E402 - after MUJOCO_GL is set

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "cell.yaml"

#: A short chopstick tree: reach the port, part the cables, back out.
TREE = """\
bt_cable: 1
name: dry
root:
  sequence:
    name: Dry
    children:
      - MoveToPort
      - Insert: {depth: 3 cm}
      - Open: {angle: 30 deg}
      - Close
"""


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    shutil.copy(EXAMPLE.parent / "segmentation_sim.yaml", tmp_path / "segmentation_sim.yaml")
    tree = tmp_path / "dry.yaml"
    tree.write_text(TREE)
    text = EXAMPLE.read_text()
    slow = tmp_path / "slow.yaml"
    slow.write_text(text.replace("max_tcp_speed: 25 cm/s       # start", "max_tcp_speed: "
                                 "5 cm/s       # start"))
    narrow = tmp_path / "narrow.yaml"
    narrow.write_text(text.replace("max_angle: 90 deg", "max_angle: 20 deg"))
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("port_state: empty", "port_state: full"))
    return {"tree": tree, "slow": slow, "narrow": narrow, "bad": bad}


def _run(*argv: str) -> int:
    return main([*argv, "--scene", "small", "--seed", "3", "--budget", "30"])


@needs_gl
@pytest.mark.sim
def test_the_example_cell_passes_its_dry_run(files: dict[str, Path], tmp_path: Path,
                                             capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "run"
    code = _run(str(files["tree"]), "--cell", str(EXAMPLE), "--dry-run", "--out", str(out))
    stdout = capsys.readouterr().out
    assert "dry run: every command stayed inside the safety envelope" in stdout
    assert code == 0, stdout
    result = json.loads((out / "result.json").read_text())
    assert result["backend"]["backend"] == "hardware dry run (sim)"
    assert result["backend"]["dry_run"]["violations"] == []
    assert result["backend"]["cell"]["name"] == "example-dual-ur5e"
    assert result["backend"]["scene"]["target_port"] == 15


@needs_gl
@pytest.mark.sim
def test_commands_beyond_the_limits_are_reported_and_fail(
        files: dict[str, Path], tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    code = _run(str(files["tree"]), "--cell", str(files["slow"]), "--dry-run", "--out",
                str(tmp_path / "slow"))
    stdout = capsys.readouterr().out
    assert code == 1
    assert "dry run: violation at 1.50 s: chopstick: safety: tcp_speed 0.2 outside limit " \
           "0.05" in stdout
    assert "dry run: 1 command(s) would be refused by the real cell" in stdout
    code = _run(str(files["tree"]), "--cell", str(files["narrow"]), "--dry-run", "--out",
                str(tmp_path / "narrow"))
    stdout = capsys.readouterr().out
    assert code == 1
    assert "chopstick: safety: opening 0.5236 rad outside the servo's calibrated " \
           "[0.0000, 0.3491] rad" in stdout


def test_bad_combinations_and_bad_cell_files_exit_2(
        files: dict[str, Path], capsys: pytest.CaptureFixture[str]) -> None:
    assert main([str(files["tree"]), "--dry-run"]) == 2
    assert "--dry-run needs the hardware cell configuration: --cell FILE" in \
        capsys.readouterr().err
    assert main([str(files["tree"]), "--cell", str(EXAMPLE)]) == 2
    assert "--cell is for --backend hardware (or --dry-run)" in capsys.readouterr().err
    assert main([str(files["tree"]), "--cell", str(files["bad"]), "--dry-run"]) == 2
    err = capsys.readouterr().err
    line = next(i for i, text in enumerate(files["bad"].read_text().splitlines(), 1)
                if "port_state: full" in text)
    assert f"bt-run: error: {files['bad']}:{line}:15: task.port_state must be one of empty, " \
           "occupied; got 'full'" in err
    assert "Traceback" not in err


@needs_gl
@pytest.mark.sim
def test_dry_run_cell_guards_every_device_and_notes_what_the_sim_cannot_model(
        files: dict[str, Path], tmp_path: Path) -> None:
    from bt_cable.backends import BackendOptions
    from bt_cable.robots.hardware.config import parse_cell_config
    from bt_cable.robots.hardware.dry_run import create_dry_run_cell
    from bt_cable.robots.interface import MotionState
    from bt_cable.robots.pose import Pose

    text = EXAMPLE.read_text().replace(
        "base: {xyz: [0.0, 0.26, 0.0], rpy: [0, 0, 180 deg]}",
        "base: {xyz: [0.0, 0.26, 0.0], rpy: [0, 0, 90 deg]}")
    config = parse_cell_config(text, tmp_path / "cell.yaml")
    cell = create_dry_run_cell(config, BackendOptions(scene="small", seed=1))
    try:
        assert any("chopstick arm: the sim mounts the base at yaw 180 deg" in note
                   and "yaw 90.0 deg" in note for note in cell.notes)
        cell.advance(0.1)
        here = cell.chopstick_arm.tool_pose()
        outside = Pose(here.rotation, [1.5, 0.3, 0.3])  # beyond the switch
        cell.chopstick_arm.move_tool(outside, linear_speed=0.1, angular_speed=0.5)
        assert cell.chopstick_arm.motion_state() is MotionState.FAULT
        cell.gripper.grip(force=300.0)
        cell.chopstick.set_opening(0.5, speed=10.0)
        assert cell.chopstick.fault() is not None
        cell.advance(0.1)
        found = cell.violations()
        assert [(v.device, v.check) for v in found] == [
            ("gripper", "force"), ("chopstick", "opening"), ("chopstick arm", "workspace")]
        start = cell.sim.settings.settle_time  # sim time starts after the cables settled
        assert all(v.time == pytest.approx(start + 0.1, abs=0.02) for v in found)
        assert "outside the 2F-85's [20, 235] N" in found[0].message
        record = cell.describe()["dry_run"]
        assert len(record["violations"]) == 3 and record["notes"] == cell.notes
    finally:
        cell.close()



@needs_gl
@pytest.mark.sim
def test_a_move_that_would_hit_the_cell_is_reported_by_the_dry_run(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # The module straight at the neighbouring port below-right of the target (port 18
    # beside target 15), which holds a module: refused before it moves.
    tree = tmp_path / "poke.yaml"
    tree.write_text("bt_cable: 1\nname: poke\nroot:\n"
                    "  MoveToPreInsert: {standoff: 1 cm, lateral: 2.15 cm, vertical: 1.3 cm}\n")
    out = tmp_path / "run"
    code = _run(str(tree), "--cell", str(EXAMPLE), "--dry-run", "--out", str(out))
    stdout = capsys.readouterr().out
    assert code == 1
    assert "dry run: violation at 1.50 s: grip arm: straight-line move refused before it " \
           "started: xcvr_module would pass port18_xcvr_tab" in stdout
    violations = json.loads((out / "result.json").read_text())["backend"]["dry_run"][
        "violations"]
    assert [(v["device"], v["check"]) for v in violations] == [("gripper arm", "collision")]
