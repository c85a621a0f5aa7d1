"""The assembled scene is the model the MJCF text template compiled, and settles the same.

The reference (`tests/support/scene_reference.py`, `tests/sim/data/scene_reference.*`)
was recorded from the text-template scene before the MjSpec assembly replaced it: three
small scenes and one default scene, each settled once the way the backend settles
(`settle_scene`, its default 1.5 s).

Counts and element names must be equal (element order is part of the model: ids are
what the backend, the segmentation and the solver's ordering see). The settled state is
compared to 1e-12 (metres, radians and their rates, the warm start's accelerations
relative): on the recorded MuJoCo version the assembly compiles bit for bit the same
model and the settled state comes out bit-equal; the tolerance leaves room for nothing
but last-digit rounding, four orders below the 1e-8 m that has been seen to turn a trial
into another (`SETTLED_STATE_SPEC`). Another MuJoCo version is not expected to step
the same bits, so the state is only compared on the recorded one.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from scene_reference import CASES, NAMED, key, load, record

pytestmark = pytest.mark.sim

TOLERANCE = 1e-12


@pytest.fixture(scope="module")
def reference() -> tuple[dict, dict]:
    return load()


@pytest.mark.parametrize(
    ("preset", "seed"),
    [pytest.param(p, s, marks=[pytest.mark.slow] if p == "default" else [])
     for p, s in CASES])
def test_scene_matches_the_text_template_model_and_settled_state(
        reference: tuple[dict, dict], preset: str, seed: int) -> None:
    meta_all, arrays_all = reference
    expected = meta_all["scenes"][key(preset, seed)]
    meta, arrays = record(preset, seed)
    assert meta["counts"] == expected["counts"]
    for what in NAMED:
        assert meta[what] == expected[what], what
    if mujoco.__version__ != meta_all["mujoco"]:
        pytest.skip(f"settled state recorded with MuJoCo {meta_all['mujoco']}, "
                    f"running {mujoco.__version__}")
    for name, value in arrays.items():
        ref = arrays_all[f"{key(preset, seed)}/{name}"]
        assert value.shape == ref.shape, name
        np.testing.assert_allclose(value, ref, rtol=TOLERANCE, atol=TOLERANCE, err_msg=name)
