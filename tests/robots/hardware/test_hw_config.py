"""Cell configuration files: the example parses; every problem is located and explained."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from bt_cable.robots.hardware.config import (
    CellConfigError,
    load_cell_config,
    parse_cell_config,
    port_pose_world,
    rpy_rotation,
)

EXAMPLE = Path(__file__).resolve().parents[3] / "examples" / "cell.yaml"


def _example_text() -> str:
    return EXAMPLE.read_text()


def _errors(text: str, tmp_path: Path) -> list[str]:
    path = tmp_path / "cell.yaml"
    path.write_text(text)
    (tmp_path / "segmentation_sim.yaml").write_text("version: 1\n")
    with pytest.raises(CellConfigError) as info:
        load_cell_config(path)
    return [str(d) for d in info.value.diagnostics]


def _line_of(text: str, needle: str) -> int:
    return next(i for i, line in enumerate(text.splitlines(), 1) if needle in line)


def test_the_example_cell_parses_into_the_drivers_configs() -> None:
    cell = load_cell_config(EXAMPLE)
    chop, grip = cell.arms()
    assert chop.arm.name == "chopstick" and chop.arm.host == "192.168.1.101"
    assert grip.arm.host == "192.168.1.102" and chop.arm.frequency_hz == 500.0
    np.testing.assert_allclose(chop.arm.base_pose_world.translation, [0.0, 0.26, 0.0])
    np.testing.assert_allclose(chop.arm.base_pose_world.rotation, np.diag([-1.0, -1.0, 1.0]),
                               atol=1e-12)
    assert chop.arm.tcp_offset.translation[2] == pytest.approx(0.213)
    assert chop.limits.max_tcp_speed == pytest.approx(0.25)
    assert chop.limits.max_tcp_angular_speed == pytest.approx(math.radians(60))
    assert chop.limits.workspace_max == (0.80, 0.55, 0.60)
    assert chop.envelope().arm == "chopstick"
    assert cell.gripper.host == "192.168.1.102" and cell.gripper.port == 63352
    assert cell.gripper.speed == pytest.approx(0.05)
    assert cell.hinge.port == "/dev/ttyUSB0" and cell.hinge.dxl_id == 1
    assert cell.hinge.max_angle == pytest.approx(math.pi / 2)
    assert cell.camera.camera.serial == "123456789012"
    assert cell.camera.segmentation == EXAMPLE.parent / "segmentation_sim.yaml"
    np.testing.assert_allclose(cell.camera.camera.T_tool_camera.translation,
                               [0.0, -0.07, -0.1174])
    assert cell.task.target_port == 15 and cell.task.port_state == "empty"
    # The port pose follows the switch layout: port 15 is in the top row, near the middle.
    port = port_pose_world(cell.task)
    assert port.translation[0] == pytest.approx(0.72)
    assert port.translation[2] > 0.32
    assert cell.describe()["hinge"] == "/dev/ttyUSB0@1000000#1"


def test_rpy_is_fixed_axis_xyz() -> None:
    r = rpy_rotation(0.1, 0.2, 0.3)
    rx = rpy_rotation(0.1, 0, 0)
    ry = rpy_rotation(0, 0.2, 0)
    rz = rpy_rotation(0, 0, 0.3)
    np.testing.assert_allclose(r, rz @ ry @ rx)
    np.testing.assert_allclose(rz @ [1, 0, 0], [math.cos(0.3), math.sin(0.3), 0], atol=1e-12)


def test_misspelt_key_is_located_with_a_suggestion(tmp_path: Path) -> None:
    text = _example_text().replace("    host: 192.168.1.101", "    hots: 192.168.1.101")
    errors = _errors(text, tmp_path)
    line = _line_of(text, "hots:")
    assert f"cell.yaml:{line}:5: unknown key 'hots' in arms.chopstick; did you mean " \
           f"'host'?" in errors[0]
    assert any("arms.chopstick is missing 'host'" in e for e in errors)


def test_every_problem_is_reported_at_once_with_choices(tmp_path: Path) -> None:
    text = (_example_text()
            .replace("port_state: empty", "port_state: half")
            .replace("max_force: 60 N              # the sim", "max_force: 60 deg  # the sim")
            .replace("target_port: 15", "target_port: 40")
            .replace("  baudrate: 1000000", "  baudrate: fast"))
    errors = _errors(text, tmp_path)
    joined = "\n".join(errors)
    assert f":{_line_of(text, 'port_state: half')}:15: task.port_state must be one of " \
           "empty, occupied; got 'half'" in joined
    assert "arms.chopstick.safety.max_force: unit 'deg' is an angle, expected a force" in joined
    assert "task.target_port must be an integer in 1..32, got 40" in joined
    assert "chopstick.baudrate must be an integer in 9600..4500000, got 'fast'" in joined
    assert len(errors) == 4


def test_driver_validation_errors_carry_the_section_location(tmp_path: Path) -> None:
    text = (_example_text().replace("open_position: 0 ", "open_position: 255 ")
            .replace("workspace_min: [0.10, -0.30, 0.0]", "workspace_min: [0.90, -0.30, 0.0]"))
    errors = _errors(text, tmp_path)
    section = _line_of(text, "host: 192.168.1.102              # the controller running")
    assert any(f":{section}:3: gripper: gripper positions need 0 <= open_position < "
               "closed_position" in e for e in errors), errors
    assert any("arms.chopstick.safety: SafetyLimits: workspace_min.x = 0.9 must be below"
               in e for e in errors), errors


def test_syntax_error_missing_file_and_sections(tmp_path: Path) -> None:
    errors = _errors("bt_cable_cell: 1\nname: [oops\n", tmp_path)
    assert errors[0].startswith(f"{tmp_path / 'cell.yaml'}:") and "invalid YAML" in errors[0]
    errors = _errors("bt_cable_cell: 2\nname: x\n", tmp_path)
    assert any(":1:16: bt_cable_cell must be 1, got 2" in e for e in errors)
    assert any("the cell file is missing 'arms'" in e for e in errors)
    text = _example_text().replace("segmentation_sim.yaml", "nothing.yaml")
    errors = _errors(text, tmp_path)
    assert any("camera.segmentation: no such file" in e and "nothing.yaml" in e
               for e in errors)
    with pytest.raises(CellConfigError, match="cannot read the cell configuration"):
        load_cell_config(tmp_path / "absent.yaml")


def test_gripper_host_defaults_to_the_gripper_arm_and_port_pose_override() -> None:
    text = _example_text().replace("  host: 192.168.1.102              # the controller", "  #")
    text = text.replace("  # port_pose: {xyz: [...], rpy: [...]}",
                        "  port_pose: {xyz: [0.7, 0.01, 33 cm], rpy: [90 deg, 0, -90 deg]}")
    cell = parse_cell_config(text, EXAMPLE)
    assert cell.gripper.host == cell.gripper_arm.arm.host
    assert cell.task.port_pose is not None
    np.testing.assert_allclose(port_pose_world(cell.task).translation, [0.7, 0.01, 0.33])


def test_camera_depth_is_on_unless_switched_off(tmp_path: Path) -> None:
    assert load_cell_config(EXAMPLE).camera.camera.depth
    assert parse_cell_config(_example_text().replace("  depth: true ", "  # "),
                             EXAMPLE).camera.camera.depth  # default: on
    cell = parse_cell_config(_example_text().replace("depth: true ", "depth: false "), EXAMPLE)
    assert not cell.camera.camera.depth and cell.describe()["camera_depth"] is False
    text = _example_text().replace("depth: true ", "depth: maybe ")
    assert any(f":{_line_of(text, 'depth: maybe')}:10: camera.depth must be true or false"
               in e for e in _errors(text, tmp_path))
