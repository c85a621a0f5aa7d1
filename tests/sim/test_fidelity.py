"""Fidelity check on the small preset: exact replay, a real difference found, bad input refused."""

from __future__ import annotations

import math

import numpy as np
import pytest

from bt_cable.backends import BackendOptions
from bt_cable.sim import fidelity
from bt_cable.sim.fidelity import FidelityError, PhysicsConfig, Recording, Trace
from bt_cable.sim.scene.cell import PRESETS, SceneConfig

pytestmark = pytest.mark.sim

OPTIONS = BackendOptions(seed=1001, scene="small", cables=4, segments=15)
"""Uniform rods, so that another seed's scene has as many cable vertices to compare."""
BUDGET_S = 9.0
"""Sim time recorded [s]: the chopstick reaches the cables and pushes them (from ~7.5 s)."""


@pytest.fixture(scope="module")
def recording() -> Recording:
    return fidelity.record(OPTIONS, fidelity.tree_task("p4_empty"), budget_s=BUDGET_S)


@pytest.fixture(scope="module")
def reference(recording: Recording) -> Trace:
    return fidelity.replay(recording, fidelity.REFERENCE)


def test_replay_under_the_reference_reproduces_the_run_exactly(recording: Recording,
                                                                reference: Trace) -> None:
    assert len(recording.times) == round((recording.end_time - recording.times[0]) / 0.004)
    assert np.array_equal(reference.final_qpos, recording.final_qpos)
    # A sample at the start, every 0.5 s, and one at the end when that falls between two.
    steps = round(reference.sim_time / 0.004)
    per_sample = round(fidelity.SAMPLE_PERIOD / 0.004)
    assert len(reference.samples) == 1 + math.ceil(steps / per_sample)
    again = fidelity.replay(recording, fidelity.REFERENCE)
    result = fidelity.compare(reference, again)
    assert result.passed and result.max_vertex_deviation == 0.0
    assert set(result.contact_differences) == {0}
    # The chopstick touched the cables: the comparison has something to compare.
    assert any(any("chop_" in a or "chop_" in b for a, b in s.contacts)
               for s in reference.samples)
    assert max(s.force_peaks["chopstick"] for s in reference.samples) > 0.0


def test_cg_at_the_reference_step_stays_within_the_thresholds(recording: Recording,
                                                              reference: Trace) -> None:
    candidate = fidelity.replay(recording, fidelity.CANDIDATES["cg 4 ms"])
    result = fidelity.compare(reference, candidate)
    assert 0.0 < result.max_vertex_deviation <= fidelity.Thresholds().vertex_deviation, \
        result.failures
    assert result.passed, result.failures


def test_the_same_controls_on_another_scene_fail_the_check(recording: Recording,
                                                           reference: Trace) -> None:
    other = fidelity.settle_under(BackendOptions(seed=1002, scene="small", cables=4,
                                                 segments=15),
                                  fidelity.REFERENCE)
    trace = fidelity.replay(recording, fidelity.REFERENCE, settled=other)
    result = fidelity.compare(reference, trace)
    assert not result.passed
    assert result.max_vertex_deviation > 0.01
    assert result.failures[0].startswith("vertex deviation ")


def test_a_tick_period_that_is_not_whole_steps_is_refused(recording: Recording) -> None:
    with pytest.raises(FidelityError, match="tick period 20 ms is not a whole number of "
                                            "3 ms physics steps"):
        fidelity.replay(recording, PhysicsConfig("newton 3 ms", "newton", 0.003))


def test_a_bad_configuration_names_the_valid_solvers() -> None:
    with pytest.raises(FidelityError, match=r"x: solver must be one of \['cg', 'newton'\]"):
        PhysicsConfig("x", "pgs", 0.004)


@pytest.mark.parametrize("preset", sorted(PRESETS))
def test_every_preset_ticks_at_50_hz_on_whole_physics_steps(preset: str) -> None:
    timestep = float(SceneConfig(preset=preset).resolved().timestep)
    steps = 0.02 / timestep
    assert steps == pytest.approx(round(steps), abs=1e-9) and round(steps) >= 1
