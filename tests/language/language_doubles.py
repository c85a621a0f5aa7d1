"""Test doubles of the language tests: small leaves, a registry, a fake clock and cell."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from types import SimpleNamespace
from typing import Any, ClassVar

import py_trees
import pytest

from bt_cable.leaf import Leaf
from bt_cable.nodes import control_registry
from bt_cable.params import ANGLE, LENGTH, SPEED, TIME, Kind, Param
from bt_cable.registry import Registry
from bt_cable.robots.interface import Clock

Status = py_trees.common.Status


class FakeClock(Clock):
    """A clock the test advances by hand [s]."""

    def __init__(self) -> None:
        self.t = 0.0

    def now(self) -> float:
        return self.t


class TestComb(Leaf):
    """Succeeds at once; records the length it ran with."""

    __test__ = False
    PARAMS = (
        Param("length", unit=LENGTH, default=0.04, min=0.001, max=0.5, doc="Stroke length."),
        Param("direction", choices=("left", "right"), doc="Which way."),
        Param("speed", unit=SPEED, default=0.02, doc="Stroke speed."),
    )
    runs: ClassVar[list[float]] = []

    def step(self) -> Any:
        TestComb.runs.append(self.params["length"])
        return self.succeed("combed")


class TestNeedsLength(Leaf):
    """Fails unless its length is 8 cm; logs every length it ran with."""

    __test__ = False
    PARAMS = (
        Param("length", unit=LENGTH, doc="Stroke length."),
        Param("angle", unit=ANGLE, default=0.0, doc="Tilt."),
    )
    runs: ClassVar[list[float]] = []

    def step(self) -> Any:
        TestNeedsLength.runs.append(self.params["length"])
        if abs(self.params["length"] - 0.08) < 1e-12:
            return self.succeed("right length")
        return self.fail("wrong length", length=self.params["length"])


class TestRunFor(Leaf):
    """Runs until `duration` of backend time has passed, then succeeds."""

    __test__ = False
    PARAMS = (Param("duration", unit=TIME, default=1.0, doc="How long."),)

    def __init__(self, name: str, params: Any = None) -> None:
        super().__init__(name, params)
        self.halted = 0

    def step(self) -> Any:
        if self.elapsed() >= self.params["duration"]:
            return self.succeed("done")
        return Status.RUNNING

    def halt(self) -> None:
        self.halted += 1


class TestFlag(Leaf):
    """SUCCESS while FLAGS[key] is true, else FAILURE (a condition)."""

    __test__ = False
    PARAMS = (
        Param("key", kind=Kind.STRING, default="ok", doc="Flag name."),
        Param("retries", kind=Kind.INT, default=1, min=0, max=9, doc="Unused integer."),
        Param("enabled", kind=Kind.BOOL, default=True, doc="Unused flag."),
    )
    FLAGS: ClassVar[dict[str, bool]] = {}

    def step(self) -> Any:
        if TestFlag.FLAGS.get(self.params["key"], False):
            return self.succeed("flag set")
        return self.fail("flag clear")


class TestFail(Leaf):
    """Always fails."""

    __test__ = False

    def step(self) -> Any:
        return self.fail("always fails")


LEAVES: dict[str, type[Leaf]] = {
    "Comb": TestComb,
    "NeedsLength": TestNeedsLength,
    "RunFor": TestRunFor,
    "Flag": TestFlag,
    "Fail": TestFail,
}


def add_leaf(registry: Registry, name: str, cls: type[Leaf]) -> None:
    """Register a Leaf subclass in a private registry (what register_node does for REGISTRY)."""
    registry.register(cls, name)


def make_registry() -> Registry:
    """Composites, decorators and the test leaves, separate from the global REGISTRY."""
    registry = control_registry()
    for name, cls in LEAVES.items():
        add_leaf(registry, name, cls)
    return registry


@pytest.fixture
def registry() -> Registry:
    TestComb.runs.clear()
    TestNeedsLength.runs.clear()
    TestFlag.FLAGS.clear()
    return make_registry()


@pytest.fixture
def write(tmp_path: Path) -> Callable[..., Path]:
    """write(text, name="tree.yaml") -> the written file's path."""

    def _write(text: str, name: str = "tree.yaml") -> Path:
        path = tmp_path / name
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text, encoding="utf-8")
        return path

    return _write


@pytest.fixture
def cell() -> SimpleNamespace:
    """A stand-in for a Cell: only the clock (what leaves and timeout read)."""
    return SimpleNamespace(clock=FakeClock())
