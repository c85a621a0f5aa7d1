"""What the viewer page shows of a run, as one JSON-ready mapping built from a run folder.

The page gets the run as a "model": the record (outcome, attribution), every tick event,
the operator's questions and answers, the camera images with the backend time they were
taken at, the videos, and each leaf's parameters in display units. Replay builds it from
the files of a run folder (`load_run`); the live view builds the same mapping from what
the recorder has seen so far (`model_from`), so the page has one code path for both.
"""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from bt_cable.errors import BtCableError, ConfigurationError
from bt_cable.nodes import default_registry
from bt_cable.operator_channels import AUDIT_FILE
from bt_cable.recording.nodes import format_value
from bt_cable.recording.render_svg import COLOURS
from bt_cable.recording.run_folder import _slug
from bt_cable.recording.tick_log import read_tick_log

VIDEO_INDEX = "video.json"
_IMAGE_NAME = re.compile(r"^(\d+)-(.+)-(rgb|cable_mask|ignore_mask|region_mask)\.png$")
_CLEARANCE_NAME = re.compile(r"^clearance_(before|after)_(rgb|mask|overlay)\.png$")
_IMAGE_ORDER = {"rgb": 0, "overlay": 1, "cable_mask": 2, "mask": 2, "region_mask": 3,
                "ignore_mask": 4}


@dataclass
class RunFiles:
    """The parts of a run folder the viewer reads.

    Attributes:
        folder: The run folder.
        record: record.json as a mapping.
        events: Tick events as mappings (the tick log's JSON lines), in order.
        audit: Operator audit lines, in order.
        images: Image files, relative to the folder.
        videos: Entries of video.json (camera, file, fps, t0, size).
    """

    folder: Path
    record: dict[str, Any]
    events: list[dict[str, Any]]
    audit: list[dict[str, Any]] = field(default_factory=list)
    images: list[str] = field(default_factory=list)
    videos: list[dict[str, Any]] = field(default_factory=list)


def read_run_folder(folder: Path) -> RunFiles:
    """Read a run folder (finished or still running).

    Raises:
        ConfigurationError: The folder is missing, is not a run folder, or a file in it
            cannot be read.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigurationError(f"no run folder at {folder}")
    record_path = folder / "record.json"
    if not record_path.is_file():
        raise ConfigurationError(f"{folder} is not a run folder (no record.json); "
                                 "give a folder written by bt-run or bt-eval")
    try:
        record = json.loads(record_path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigurationError(f"cannot read {record_path}: {exc}") from None
    if not isinstance(record, dict):
        raise ConfigurationError(f"{record_path} does not hold a run record")
    ticks = folder / str(record.get("files", {}).get("ticks", "ticks.jsonl"))
    try:
        events = [e.to_dict() for e in read_tick_log(ticks)] if ticks.is_file() else []
    except (OSError, BtCableError) as exc:
        raise ConfigurationError(f"cannot read the tick log: {exc}") from None
    images = [str(p.relative_to(folder)) for p in sorted(folder.glob("clearance_*.png"))]
    images += [str(p.relative_to(folder)) for p in sorted(folder.glob("images/*.png"))]
    return RunFiles(folder, record, events, read_audit(folder / AUDIT_FILE), images,
                    read_video_index(folder))


def read_audit(path: Path) -> list[dict[str, Any]]:
    """The operator audit lines of a run (empty when there is no audit file)."""
    if not path.is_file():
        return []
    lines: list[dict[str, Any]] = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            item = json.loads(line)
        except ValueError:
            continue  # a line being written as we read
        if isinstance(item, dict):
            lines.append(item)
    return lines


def read_video_index(folder: Path) -> list[dict[str, Any]]:
    """The videos recorded with the run (video.json), or an empty list."""
    path = folder / VIDEO_INDEX
    if not path.is_file():
        return []
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return []
    videos = data.get("videos", []) if isinstance(data, dict) else []
    return [v for v in videos if isinstance(v, dict) and (folder / str(v.get("file"))).is_file()]


def node_params(events: Iterable[Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per leaf: type and last recorded parameters, formatted in display units.

    Returns:
        Tree path -> {"type", "params" (SI), "param_text" (["name=value unit", ...])}.
    """
    registry = default_registry()
    nodes: dict[str, dict[str, Any]] = {}
    for event in events:
        params = event.get("params")
        node_type = str(event.get("type", ""))
        entry = nodes.setdefault(str(event["path"]), {"type": node_type, "params": {},
                                                       "param_text": []})
        if not params:
            continue
        declared = {p.name: p for p in registry.get(node_type).params} \
            if node_type in registry else {}
        entry["params"] = dict(params)
        entry["param_text"] = [f"{k}={format_value(v, declared.get(k))}"
                               for k, v in params.items()]
    return nodes


def image_entries(names: Sequence[str], events: Sequence[Mapping[str, Any]],
                  t_start: float, t_end: float) -> list[dict[str, Any]]:
    """Camera images with the backend time they were taken at.

    In-tree images (`images/NNNN-<leaf>-<kind>.png`) take the time of tick NNNN and the
    path of the leaf that finished then; the trial's clearance images
    (`clearance_<before|after>_<kind>.png`) take the run's start and end.
    """
    tick_time: dict[int, float] = {}
    finished: dict[int, list[str]] = {}
    for event in events:
        number = int(event["tick"])
        tick_time.setdefault(number, float(event["t"]))
        if event.get("new") in ("SUCCESS", "FAILURE"):
            finished.setdefault(number, []).append(str(event["path"]))
    out: list[dict[str, Any]] = []
    for name in names:
        base = Path(name).name
        match = _IMAGE_NAME.match(base)
        if match is not None:
            number, slug, kind = int(match[1]), match[2], match[3]
            tick: int | None = number
            node = next((p for p in finished.get(number, [])
                         if _slug(p.rsplit("/", 1)[-1]) == slug), None)
            t = tick_time.get(number, t_start)
            group, label = f"{number}-{slug}", f"{slug} (tick {number})"
        else:
            clearance = _CLEARANCE_NAME.match(base)
            if clearance is None:
                continue
            stage, kind = clearance[1], clearance[2]
            node, tick = None, None
            t = t_start if stage == "before" else t_end
            group, label = f"clearance-{stage}", f"clearance {stage} the run"
        out.append({"file": name, "t": t, "tick": tick, "node": node, "kind": kind,
                    "group": group, "label": label})
    out.sort(key=lambda i: (i["t"], i["group"], _IMAGE_ORDER.get(i["kind"], 9)))
    return out


def model_from(files: RunFiles, *, live: bool = False) -> dict[str, Any]:
    """The page's view of a run (see the module docstring)."""
    record, events = files.record, files.events
    run = record.get("run", {}) if isinstance(record.get("run"), dict) else {}
    t_start = float(events[0]["t"]) if events else 0.0
    duration = record.get("duration_s")
    t_end = float(events[-1]["t"]) if events else t_start
    if isinstance(duration, int | float) and record.get("finished"):
        t_end = max(t_end, t_start + float(duration))
    meta = {
        "title": run.get("tree_name") or Path(str(run.get("tree_file", "run"))).stem,
        "tree_file": run.get("tree_file"), "seed": run.get("seed"),
        "backend": run.get("backend"),
        "scene": (run.get("backend_options") or {}).get("scene"),
        "outcome": record.get("outcome", "running"), "reason": record.get("reason", ""),
        "finished": bool(record.get("finished")), "folder": str(files.folder),
        "tick_rate_hz": run.get("tick_rate_hz") or record.get("tick_rate_hz"),
        "t_start": t_start, "t_end": t_end,
    }
    return {
        "live": live, "meta": meta,
        "colours": {k: {"fill": f, "stroke": s} for k, (f, s) in COLOURS.items()},
        "nodes": node_params(events), "events": events,
        "attribution": record.get("attribution"),
        "audit": files.audit,
        "images": image_entries(files.images, events, t_start, t_end),
        "videos": files.videos,
    }


def load_run(folder: Path) -> dict[str, Any]:
    """`model_from(read_run_folder(folder))`."""
    return model_from(read_run_folder(folder))
