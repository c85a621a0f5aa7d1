"""Session-wide test setup: headless rendering before anything imports mujoco; shared trees."""

import os
from pathlib import Path

import pytest
from tree_texts import PRONGS_TREE

# MuJoCo picks its GL backend when it is first imported; every test renders offscreen.
os.environ.setdefault("MUJOCO_GL", "egl")


@pytest.fixture
def prongs_tree(tmp_path: Path) -> Path:
    """PRONGS_TREE written to a file."""
    path = tmp_path / "prongs.yaml"
    path.write_text(PRONGS_TREE)
    return path
