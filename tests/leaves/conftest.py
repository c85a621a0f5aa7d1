"""Fixtures for the leaf tests: a fresh FakeCell and a leaf builder bound to it."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import pytest
from fake_cell import FakeCell

import bt_cable.leaves  # noqa: F401  (registers the leaves)
from bt_cable.leaf import Leaf


@pytest.fixture
def cell() -> FakeCell:
    return FakeCell()


@pytest.fixture
def make(cell: FakeCell) -> Callable[..., Any]:
    """make(LeafClass, **yaml_params) -> leaf set up on `cell` (values like "5 cm")."""

    def build(cls: type[Leaf], robot: FakeCell | None = None, **params: Any) -> Any:
        leaf = cls(cls.NODE_TYPE, params)
        leaf.setup(robot=robot if robot is not None else cell)
        return leaf

    return build
