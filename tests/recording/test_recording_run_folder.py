"""Run folder: record.json (also provisional), tick log, snapshots, images, atomic writes."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from pathlib import Path

import cv2
import numpy as np
import pytest
from run_doubles import Camera, NoopCell, Scripted, seq

from bt_cable.errors import BtCableError, ConfigurationError
from bt_cable.recording.run_folder import RunFolder
from bt_cable.recording.snapshot import TickTracker
from bt_cable.recording.tick_log import TickEvent, TickLogWriter, read_tick_log
from bt_cable.runner import Runner


def _run(tmp_path: Path, *children, snapshots: str = "end"):
    folder = RunFolder(tmp_path / "run", snapshots=snapshots, title="t",
                       metadata={"tree_file": "trees/x.yaml", "seed": 7,
                                 "backend_options": {"cables": 8}})
    record = Runner(seq("Root", *children), NoopCell(), recorder=folder).run()
    return folder, record


def test_layout_and_record_contents(tmp_path: Path) -> None:
    folder, record = _run(tmp_path, Scripted("A", "RS"), Scripted("B", "RF", reason="nope"))
    names = sorted(p.name for p in folder.path.iterdir())
    assert names == ["record.json", "snapshot_final.svg", "snapshot_final.txt", "ticks.jsonl"]
    data = json.loads(folder.record_path.read_text())
    assert data["finished"] is True
    assert data["outcome"] == "failure" == record.outcome
    assert data["run"] == {"tree_file": "trees/x.yaml", "seed": 7,
                           "backend_options": {"cables": 8}}
    assert data["attribution"]["failure"]["path"] == "/Root/B"
    assert data["nodes"]["/Root/B"] == {"status": "FAILURE", "successes": 0, "failures": 1}
    assert data["files"]["snapshot_svg"] == "snapshot_final.svg"
    ET.fromstring(folder.svg_path.read_text())
    assert "✘ Scripted 'B'" in folder.text_path.read_text()


def test_tick_log_lines_are_json_status_changes(tmp_path: Path) -> None:
    folder, record = _run(tmp_path, Scripted("A", "RRS"), Scripted("B", "S"))
    lines = folder.ticks_path.read_text().splitlines()
    rows = [json.loads(line) for line in lines]
    assert len(rows) == record.events
    a = [(r["tick"], r["old"], r["new"]) for r in rows if r["path"] == "/Root/A"]
    assert a == [(0, "INVALID", "RUNNING"), (2, "RUNNING", "SUCCESS")]
    done = next(r for r in rows if r["path"] == "/Root/A" and r["new"] == "SUCCESS")
    assert done["t"] == pytest.approx(0.04)
    assert done["reason"] == "A done"
    assert done["measurements"] == {"step": 3.0}
    assert done["params"] == {"depth": 0.05, "direction": "left"}
    events = list(read_tick_log(folder.ticks_path))
    assert all(isinstance(e, TickEvent) for e in events) and len(events) == len(rows)


def test_provisional_record_is_written_at_start(tmp_path: Path) -> None:
    folder = RunFolder(tmp_path / "run")
    folder.start(TickTracker(seq("Root", Scripted("A"))))
    data = json.loads(folder.record_path.read_text())
    assert data["outcome"] == "running" and data["finished"] is False


def test_every_change_snapshots(tmp_path: Path) -> None:
    folder, _ = _run(tmp_path, Scripted("A", "RRS"), Scripted("B", "RS"),
                     snapshots="every-change")
    files = sorted(p.name for p in (folder.path / "snapshots").iterdir())
    # Leaf changes at ticks 0 (A starts), 2 (A done, B starts), 3 (B done).
    assert files == ["0001.svg", "0002.svg", "0003.svg"]
    for name in files:
        ET.fromstring((folder.path / "snapshots" / name).read_text())


def test_snapshots_none_writes_no_snapshot(tmp_path: Path) -> None:
    folder, _ = _run(tmp_path, Scripted("A", "S"), snapshots="none")
    assert not folder.svg_path.exists() and not folder.text_path.exists()
    assert folder.record_path.exists()


def test_camera_frames_saved_as_png(tmp_path: Path) -> None:
    folder, _ = _run(tmp_path, Camera("Check"))
    images = sorted(p.name for p in (folder.path / "images").iterdir())
    assert images == ["0000-Check-cable_mask.png", "0000-Check-region_mask.png",
                      "0000-Check-rgb.png"]
    rgb = cv2.imread(str(folder.path / "images" / "0000-Check-rgb.png"))
    assert rgb.shape == (8, 12, 3)
    assert tuple(rgb[0, 0]) == (0, 0, 200)  # BGR on disk: red channel last
    mask = cv2.imread(str(folder.path / "images" / "0000-Check-cable_mask.png"),
                      cv2.IMREAD_GRAYSCALE)
    assert int(np.count_nonzero(mask)) == 12
    data = json.loads(folder.record_path.read_text())
    assert len(data["files"]["images"]) == 3


def test_no_temporary_files_left(tmp_path: Path) -> None:
    folder, _ = _run(tmp_path, Scripted("A", "S"), snapshots="every-change")
    assert not [p for p in folder.path.rglob("*") if p.name.endswith(".tmp")]


def test_refuses_a_folder_holding_a_run(tmp_path: Path) -> None:
    _run(tmp_path, Scripted("A", "S"))
    with pytest.raises(ConfigurationError, match="already holds a run"):
        RunFolder(tmp_path / "run")


def test_unknown_snapshot_mode(tmp_path: Path) -> None:
    with pytest.raises(ConfigurationError, match="every-change, end, none"):
        RunFolder(tmp_path / "run", snapshots="always")


def test_tick_log_reader_names_bad_line(tmp_path: Path) -> None:
    path = tmp_path / "ticks.jsonl"
    with TickLogWriter(path) as writer:
        writer.write([TickEvent(0, 0.0, "/R", "sequence", "INVALID", "RUNNING")])
    with path.open("a") as file:
        file.write("{not json\n")
    with pytest.raises(BtCableError, match=r"ticks.jsonl:2: not a tick event"):
        list(read_tick_log(path))
