"""Renderers: SVG (well-formed, failing node red), text (glyphs, colour switch), DOT."""

from __future__ import annotations

import io
import xml.etree.ElementTree as ET

import pytest
from run_doubles import NoopCell, Scripted, seq

from bt_cable.nodes.decorators import Retry
from bt_cable.recording.render_svg import COLOURS, render_svg, to_dot
from bt_cable.recording.render_text import colour_enabled, render_text
from bt_cable.recording.snapshot import Snapshot
from bt_cable.runner import Runner

SVG = "{http://www.w3.org/2000/svg}"


def _failed_snapshot() -> Snapshot:
    tree = seq("Task", Scripted("Insert", "S", params={"depth": "6 cm"}),
               Retry("Again", Scripted("Comb", "RRF", reason="prongs <stuck> & bent",
                                       evidence={"fz": -16.5}), attempts=2),
               Scripted("Open", "S"))
    runner = Runner(tree, NoopCell())
    assert runner.run().outcome == "failure"
    return runner.tracker.snapshot("demo: failure")


def _groups(svg: str) -> dict[str, ET.Element]:
    root = ET.fromstring(svg)
    assert root.tag == f"{SVG}svg"
    return {g.attrib["data-path"]: g for g in root.iter(f"{SVG}g") if "data-path" in g.attrib}


def test_svg_is_well_formed_with_failing_node_in_red() -> None:
    svg = render_svg(_failed_snapshot())
    groups = _groups(svg)
    assert set(groups) == {"/Task", "/Task/Insert", "/Task/Again", "/Task/Again/Comb",
                           "/Task/Open"}
    comb = groups["/Task/Again/Comb"]
    assert comb.attrib["data-status"] == "FAILURE"
    rect = comb.find(f"{SVG}rect")
    assert rect is not None
    assert (rect.attrib["fill"], rect.attrib["stroke"]) == COLOURS["FAILURE"]
    texts = [t.text or "" for t in comb.iter(f"{SVG}text")]
    assert any("prongs <stuck> & bent" in t for t in texts)  # escaped, parsed back
    assert any("depth=5 cm" in t for t in texts)
    # Never visited: grey; visited earlier: its colour, dashed.
    open_rect = groups["/Task/Open"].find(f"{SVG}rect")
    assert open_rect is not None and open_rect.attrib["fill"] == COLOURS["INVALID"][0]
    insert = groups["/Task/Insert"]
    assert insert.attrib["data-status"] == "SUCCESS"
    assert "faded" in insert.attrib["class"]
    assert "stroke-dasharray" in insert.find(f"{SVG}rect").attrib  # type: ignore[union-attr]


def test_svg_layout_parent_centred_above_children() -> None:
    groups = _groups(render_svg(_failed_snapshot()))

    def box(path: str) -> tuple[float, float, float]:
        rect = groups[path].find(f"{SVG}rect")
        assert rect is not None
        x, y, w = (float(rect.attrib[k]) for k in ("x", "y", "width"))
        return x + w / 2, y, float(rect.attrib["height"])

    task, insert, open_ = box("/Task"), box("/Task/Insert"), box("/Task/Open")
    assert task[0] == pytest.approx((insert[0] + open_[0]) / 2)
    assert insert[1] > task[1] + task[2]  # children below the parent
    assert insert[0] < box("/Task/Again")[0] < open_[0]


def test_text_render_glyphs_reason_and_no_colour_codes() -> None:
    text = render_text(_failed_snapshot())
    assert "\x1b[" not in text
    lines = text.splitlines()
    assert lines[0] == "demo: failure"
    comb = next(line for line in lines if "Comb" in line)
    assert comb.lstrip("│ └├─").startswith("✘ Scripted 'Comb'")
    assert "prongs <stuck> & bent" in comb
    insert = next(line for line in lines if "Insert" in line)
    assert "✔" in insert and "done before the last tick" in insert and "depth=6 cm" in insert


def test_text_colour_on_request_and_detection(monkeypatch: pytest.MonkeyPatch) -> None:
    coloured = render_text(_failed_snapshot(), colour=True)
    assert "\x1b[31m" in coloured  # failure red

    class Tty(io.StringIO):
        def isatty(self) -> bool:
            return True

    monkeypatch.delenv("NO_COLOR", raising=False)
    assert colour_enabled(Tty()) is True
    assert colour_enabled(io.StringIO()) is False
    monkeypatch.setenv("NO_COLOR", "1")
    assert colour_enabled(Tty()) is False


def test_dot_output_colours_by_status() -> None:
    dot = to_dot(_failed_snapshot())
    assert dot.startswith("digraph snapshot {")
    comb_line = next(line for line in dot.splitlines() if "Comb" in line and "label" in line)
    assert f'fillcolor="{COLOURS["FAILURE"][0]}"' in comb_line
    assert dot.count("->") == 4


def test_svg_stacks_leaf_children_in_a_column() -> None:
    runner = Runner(seq("Part", Scripted("Insert", "S"), Scripted("Comb", "RF"),
                        Scripted("Open", "S")), NoopCell())
    runner.run()
    groups = _groups(render_svg(runner.tracker.snapshot()))
    rects = {p: g.find(f"{SVG}rect") for p, g in groups.items()}
    xs = {float(r.attrib["x"]) for r in rects.values() if r is not None}
    assert len(xs) == 1  # parent and leaves share a column
    tops = [float(rects[p].attrib["y"]) for p in ("/Part", "/Part/Insert", "/Part/Comb",
                                                  "/Part/Open")]  # type: ignore[union-attr]
    heights = [float(rects[p].attrib["height"]) for p in ("/Part", "/Part/Insert",
                                                          "/Part/Comb")]  # type: ignore[union-attr]
    assert all(t1 >= t0 + h for t0, t1, h in zip(tops, tops[1:], heights, strict=False))
