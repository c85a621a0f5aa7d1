"""The insertion states in MuJoCo, each on its own, on a small scene with a real QSFP cage.

The cage has 0.2 mm of side and 0.05 mm of top/bottom clearance and a 0.8 mm lead-in;
the believed port is exact here unless a test offsets the start (the Search test) or
asks for calibration noise (the whole sequence). The scene has one cable: the
neighbour below the target has its transceiver; cables do not touch the gripper arm.
"""

from __future__ import annotations

import dataclasses
import json
from collections.abc import Iterator
from importlib.resources import files
from pathlib import Path
from typing import Any

import numpy as np
import py_trees
import pytest

import bt_cable.leaves  # noqa: F401  (registers the leaves)
from bt_cable.backends import BackendOptions
from bt_cable.cli.bt_run import main
from bt_cable.leaf import Leaf, Status
from bt_cable.leaves import Align, Approach, InsertTransceiver, MoveToPreInsert, Search
from bt_cable.sim.backend import SettledScene, SimCell, create_backend_from, settle_scene
from bt_cable.sim.scene.switch import LEAD_IN, PORT_DEPTH, PORT_HEIGHT, XCVR_HEIGHT, StaticBox

pytestmark = pytest.mark.sim

#: Lateral play of a centred module in the cage along port y [m].
PLAY_Y = 0.5 * (PORT_HEIGHT - XCVR_HEIGHT)


@pytest.fixture(scope="module")
def settled() -> SettledScene:
    return settle_scene(BackendOptions(seed=5, scene="small", cables=1,
                                       extra={"settle_time": 0.3}))


@pytest.fixture
def cell(settled: SettledScene) -> Iterator[SimCell]:
    cell = create_backend_from(settled, BackendOptions(
        seed=5, scene="small", cables=1,
        extra={"settle_time": 0.3, "port_noise": 0.0, "cable_contact": False}))
    yield cell
    cell.close()


def _leaf(cls: type[Leaf], cell: SimCell, **params: Any) -> Leaf:
    leaf = cls(cls.NODE_TYPE, params)
    leaf.setup(robot=cell)
    return leaf


def _run(behaviour: py_trees.behaviour.Behaviour, cell: SimCell,
         max_time: float = 90.0) -> Status:
    """Tick at 50 Hz of simulated time until the behaviour leaves RUNNING."""
    t_end = cell.clock.now() + max_time
    behaviour.tick_once()
    while behaviour.status == Status.RUNNING:
        if cell.clock.now() > t_end:
            raise RuntimeError(f"{behaviour.name} still RUNNING after {max_time} s")
        cell.advance(0.02)
        behaviour.tick_once()
    status: Status = behaviour.status
    return status


def _tip(cell: SimCell) -> np.ndarray:
    """The transceiver tip in the true port frame [m]."""
    result: np.ndarray = cell.true_port_pose().inverse().apply(
        cell.gripper_arm.tool_pose().translation)
    return result


def _pre_insert(cell: SimCell, standoff: str, lateral: str = "0 mm",
                vertical: str = "0 mm") -> None:
    """Bring the tip onto the port axis beyond the neighbours' boots, then in along it.

    The target is a bottom-row port: the row above has modules, connectors and boots
    standing 6.2 cm out of the face 13 mm above its axis, so the tip comes in along the
    axis from 10 cm out, where nothing stands out that far.
    """
    for leaf in (_leaf(MoveToPreInsert, cell, standoff="10 cm", speed="10 cm/s"),
                 _leaf(MoveToPreInsert, cell, standoff=standoff, lateral=lateral,
                       vertical=vertical, speed="3 cm/s")):
        assert _run(leaf, cell) == Status.SUCCESS, leaf.outcome.reason


def test_approach_stops_at_the_face_with_the_contact_force(cell: SimCell) -> None:
    # 3 mm above the opening: the module's top edge meets the cage wall and face.
    _pre_insert(cell, "1.5 cm", vertical="-3 mm")
    leaf = _leaf(Approach, cell, speed="5 mm/s", contact_force="3 N", max_travel="3 cm")
    assert _run(leaf, cell) == Status.SUCCESS, leaf.outcome.reason
    x, y, z = _tip(cell)
    assert -1e-3 < z < 0.2e-3  # stopped at the face plane, not in the port
    assert abs(x) < 0.5e-3 and y == pytest.approx(-3e-3, abs=0.5e-3)
    assert leaf.outcome.evidence["contact_travel"] == pytest.approx(0.015, abs=1.5e-3)
    assert abs(cell.gripper_arm.wrench_tool()[2]) > 1.0  # still pressing after the stop
    assert cell.gripper_arm.fault() is None


def test_search_finds_an_offset_port_and_enters_it(cell: SimCell) -> None:
    # Start the sweep 2 mm left and 2.5 mm above the opening (a calibration error).
    _pre_insert(cell, "1 cm", lateral="-2 mm", vertical="-2.5 mm")
    assert _run(_leaf(Approach, cell, contact_force="3 N"), cell) == Status.SUCCESS
    assert _tip(cell)[2] < 0.5e-3  # on the face (contact penetration aside)
    search = _leaf(Search, cell, step="1 mm", radius="4 mm", speed="5 mm/s",
                   press_force="4 N")
    assert _run(search, cell) == Status.SUCCESS, search.outcome.reason
    x, y, z = _tip(cell)
    assert z >= 1.5e-3  # past the face plane: inside the cage
    assert abs(x) < 0.2e-3 + 0.1e-3 and abs(y) < PLAY_Y + 0.1e-3
    ev = search.outcome.evidence
    assert ev["offset_x"] == pytest.approx(2e-3, abs=LEAD_IN)
    assert ev["offset_y"] == pytest.approx(2.5e-3, abs=LEAD_IN)


def test_align_seats_in_the_corner_inside_the_cage(cell: SimCell) -> None:
    _pre_insert(cell, "1 cm")
    assert _run(_leaf(InsertTransceiver, cell, depth="1.2 cm"), cell) == Status.SUCCESS
    align = _leaf(Align, cell, direction="down_left", lateral_force="3 N")
    assert _run(align, cell) == Status.SUCCESS, align.outcome.reason
    x, y, _ = _tip(cell)
    assert x < -0.1e-3 and y > 0.0  # moved into the lower-left corner of the play


def test_insert_detects_a_jam_in_a_blocked_port(settled: SettledScene) -> None:
    # Something stuck in the cage 2.2 cm deep: a box added to the switch body.
    spec = settled.spec
    block_world = spec.target_pose_world.apply(np.array([0.0, 0.0, 0.026]))
    center = block_world - spec.layout.face_center_world  # the switch body is not rotated
    block = StaticBox("debris", center, np.array([0.004, 0.004, 0.002]), (0.5, 0.5, 0.5, 1.0))
    blocked = dataclasses.replace(settled, spec=dataclasses.replace(spec, debris=(block,)))
    cell = create_backend_from(blocked, BackendOptions(
        seed=5, scene="small", cables=1,
        extra={"settle_time": 0.3, "port_noise": 0.0, "cable_contact": False}))
    try:
        _pre_insert(cell, "5 mm")
        leaf = _leaf(InsertTransceiver, cell, depth="5 cm", speed="5 mm/s", jam_force="20 N")
        assert _run(leaf, cell) == Status.FAILURE
        reason = leaf.outcome.reason
        assert reason.startswith("InsertTransceiver jammed at 2."), reason  # 2.2 cm + 5 mm
        ev = leaf.outcome.evidence
        assert ev["pressing"] >= 20.0 and ev["depth"] < ev["goal_depth"]
        assert 0.02 < _tip(cell)[2] < 0.0225  # stopped at the block
        assert cell.gripper_arm.fault() is None  # the jam, not the protective stop, ended it
    finally:
        cell.close()


def test_whole_sequence_seats_the_module_despite_calibration_noise(
        settled: SettledScene) -> None:
    cell = create_backend_from(settled, BackendOptions(
        seed=5, scene="small", cables=1,
        extra={"settle_time": 0.3, "port_noise": 0.002, "cable_contact": False}))
    try:
        error = cell.true_port_pose().inverse().apply(
            cell.target_port().pose_world.translation)
        assert np.hypot(error[0], error[1]) > 1e-3  # the belief is off by more than the lead-in
        _pre_insert(cell, "2.5 cm")
        fsm = py_trees.composites.Sequence("Insertion", memory=True, children=[
            _leaf(Approach, cell, contact_force="3 N", max_travel="4 cm"),
            _leaf(Search, cell, step="1 mm", radius="6 mm", speed="5 mm/s",
                  press_force="4 N"),
            _leaf(Align, cell),
            _leaf(InsertTransceiver, cell, depth="5.1 cm", seat_window="3 mm"),
        ])
        status = _run(fsm, cell, max_time=150.0)
        reasons = [c.outcome.reason for c in fsm.children if c.outcome is not None]
        assert status == Status.SUCCESS, reasons
        x, y, z = _tip(cell)
        assert z > PORT_DEPTH - 2e-3  # seated: within 2 mm of the end stop
        assert abs(x) < 0.3e-3 and abs(y) < PLAY_Y + 0.1e-3
    finally:
        cell.close()


def _bt_run(tmp_path: Path, *args: str, seed: int = 0) -> tuple[int, dict[str, Any]]:
    tree = Path(str(files("bt_cable.trees"))) / "full_task.yaml"
    code = main([str(tree), "--backend", "sim", "--scene", "small", "--seed", str(seed),
                 "--budget", "200", "--out", str(tmp_path), "--operator", "auto-abort",
                 *args])
    return code, json.loads((tmp_path / "record.json").read_text())


def test_full_task_inserts_on_the_small_preset(tmp_path: Path,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    # Development seed 1001: the first P4 leaves the port occluded, a later attempt clears
    # it; then the gripper arm comes past the open prongs, the chopstick leaves and the
    # module is seated. Every free-space move of both arms passes the collision check
    # (a refusal would fail the tree).
    code, record = _bt_run(tmp_path, seed=1001)
    assert code == 0 and record["outcome"] == "success", record["reason"]
    nodes = record["nodes"]
    fsm = "/FullTask/InsertTransceiverFSM"
    for state in ("BackOutAbovePort", "MoveOntoAxis", "InBetweenTheProngs",
                  "ChopstickOutOfTheWay", "Approach", "Search", "Align", "InsertTransceiver"):
        assert nodes[f"{fsm}/{state}"]["successes"] == 1, state
    out = capsys.readouterr().out
    assert "InsertTransceiver: seated at" in out  # progress shown stage by stage
    assert "outcome: success" in out and f"run folder: {tmp_path}" in out


def test_an_escalated_run_still_writes_its_complete_run_folder(
        tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    # o_th = 0: the port never counts as clear, so the three P4 attempts are spent and
    # the operator (auto-abort) is asked. Two cables keep it short.
    code, record = _bt_run(tmp_path, "--set", "clearance.threshold=0 %", "--cables", "2")
    assert code == 1 and record["outcome"] == "failure"
    failure = record["attribution"]["failure"]
    assert failure["path"] == "/FullTask/Declutter/AskOperator/EscalateToOperator"
    approach = record["nodes"].get("/FullTask/InsertTransceiverFSM/Approach", {})
    assert approach.get("successes", 0) == approach.get("failures", 0) == 0  # never ran
    for name in ("record.json", "result.json", "ticks.jsonl", "snapshot_final.svg",
                 "operator_audit.jsonl", "clearance_before_overlay.png",
                 "clearance_after_overlay.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    result = json.loads((tmp_path / "result.json").read_text())
    assert result["outcome"] == "failure" and result["clearance"] is not None
    out = capsys.readouterr().out
    assert "failed: EscalateToOperator" in out and f"snapshot: {tmp_path}" in out


def test_cables_cleared_means_no_gripper_arm_geom_meets_a_cable(settled: SettledScene,
                                                                cell: SimCell) -> None:
    m = cell.model  # the `cell` fixture has cable_contact: false
    arm_root = m.body(settled.spec.gripper.base_body).id if settled.spec.gripper else -1

    def in_arm(g: int) -> bool:
        b = int(m.geom_bodyid[g])
        while b > 0 and b != arm_root:
            b = int(m.body_parentid[b])
        return b == arm_root

    arm = [g for g in range(m.ngeom) if in_arm(g) and m.geom_contype[g] | m.geom_conaffinity[g]]
    assert len(arm) > 10
    scenery = m.geom("port15_wall_top").id
    for g in arm:
        for f in range(m.nflex):
            assert not (m.geom_contype[g] & m.flex_conaffinity[f]
                        or m.flex_contype[f] & m.geom_conaffinity[g])
        # ... while it still meets the switch.
        assert m.geom_contype[g] & m.geom_conaffinity[scenery] or \
            m.geom_contype[scenery] & m.geom_conaffinity[g]
    normal = create_backend_from(settled)  # the default: cables touch the gripper
    try:
        module = normal.model.geom("grip_xcvr_module").id
        assert normal.model.geom_contype[module] & normal.model.flex_conaffinity[0]
    finally:
        normal.close()
