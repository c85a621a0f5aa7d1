"""The core logs through named loggers; only the modules that print a transcript print.

A module may call print(), write to sys.stdout / sys.stderr or print a traceback only if
it is listed in TRANSCRIPT with the reason; everything else says what it does through
`logging.getLogger(__name__)` (bt_cable/logs.py), which `--log-level` controls.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest
from import_graph import module_files

import bt_cable

#: Module (or package prefix) -> why it prints.
TRANSCRIPT: dict[str, str] = {
    "bt_cable.cli": "the command lines: the run's transcript, located errors, usage",
    "bt_cable.exchange.commands": "bt-run --export-xml / --import-xml: the converted tree "
                                  "on stdout, the files written",
    "bt_cable.view.draw": "bt-run --draw: the drawing on stdout",
    "bt_cable.view.options": "bt-run --draw / --view: the transcript's lines about them",
    "bt_cable.eval.progress": "bt-eval: the progress line of a sweep",
    "bt_cable.eval.run": "bt-eval run: the sweep's transcript",
    "bt_cable.eval.paper": "bt-eval paper: the report on stdout",
    "bt_cable.reference": "python -m bt_cable.reference: docs/nodes.md on stdout",
    "bt_cable.perception.segmentation": "its training command's result line",
    "bt_cable.robots.hardware.emulator.__main__": "the controller emulator's command line",
}
_STREAMS = {"stdout", "stderr"}


def _allowed(module: str) -> bool:
    return any(module == m or module.startswith(m + ".") for m in TRANSCRIPT)


def _prints(path: Path) -> list[str]:
    """'line: what' for every print, stream write and traceback print in the file."""
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if not isinstance(node, ast.Call):
            continue
        func = node.func
        what = None
        if isinstance(func, ast.Name) and func.id == "print":
            what = "print()"
        elif isinstance(func, ast.Attribute):
            owner = func.value
            if (func.attr in ("write", "writelines") and isinstance(owner, ast.Attribute)
                    and owner.attr in _STREAMS and isinstance(owner.value, ast.Name)
                    and owner.value.id == "sys"):
                what = f"sys.{owner.attr}.{func.attr}()"
            elif (isinstance(owner, ast.Name) and owner.id == "traceback"
                  and func.attr.startswith("print")):
                what = f"traceback.{func.attr}()"
        if what is not None:
            found.append(f"{node.lineno}: {what}")
    return found


@pytest.fixture(scope="module")
def modules() -> dict[str, Path]:
    return module_files(Path(bt_cable.__file__).parent, "bt_cable")


def test_only_the_transcript_modules_print(modules: dict[str, Path]) -> None:
    offenders = [f"{module} ({path}:{line})" for module, path in modules.items()
                 if not _allowed(module) for line in _prints(path)]
    assert not offenders, ("print in the core; log through logging.getLogger(__name__) or "
                           "list the module in TRANSCRIPT with why:\n" + "\n".join(offenders))


def test_every_listed_module_exists_and_prints(modules: dict[str, Path]) -> None:
    for prefix in TRANSCRIPT:
        mine = [p for m, p in modules.items() if m == prefix or m.startswith(prefix + ".")]
        assert mine, f"{prefix} is listed in TRANSCRIPT but is no module"
        assert any(_prints(p) for p in mine), f"{prefix} prints nothing: take it off the list"


def test_the_check_sees_a_print(tmp_path: Path) -> None:
    source = tmp_path / "m.py"
    source.write_text("import sys, traceback\nprint('x')\nsys.stderr.write('y')\n"
                      "traceback.print_exc()\nlog.info('fine')\n")
    assert _prints(source) == ["2: print()", "3: sys.stderr.write()",
                               "4: traceback.print_exc()"]
