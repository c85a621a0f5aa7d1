"""Test doubles for bt-eval: trial functions that need no simulation (spawn-importable)."""

from __future__ import annotations

import os
import time

from bt_cable.eval.record import TrialRecord
from bt_cable.eval.sweep import SceneGroup, TreeTask
from bt_cable.eval.worker import SceneCache

#: Seeds on which the fake trial raises / kills its worker process.
RAISE_SEED = 1
EXIT_SEED = 2


def fake_trial(scene: SceneCache, tree: TreeTask, group: SceneGroup) -> TrialRecord:
    """A deterministic record from the key alone: cleared when (seed + len(tree)) is even."""
    key = group.key(tree)
    after = 0.0 if (key.seed + len(tree.name)) % 2 == 0 else 0.05
    return TrialRecord(key=key, policy=tree.policy, outcome="success", cleared=after < 0.01,
                       cleared_before=False, occlusion_before=0.4, occlusion_after=after,
                       threshold=0.01, sim_time=1.0 + key.seed, ticks=50 + key.seed,
                       density_before=[[0.5, 0.5]], density_after=[[after, 0.0]],
                       tree_sha=tree.sha, result={"outcome": "success", "wall_time": 0.1})


def crashing_trial(scene: SceneCache, tree: TreeTask, group: SceneGroup) -> TrialRecord:
    """Like fake_trial, but raises on seed RAISE_SEED."""
    if group.scene.seed == RAISE_SEED:
        raise RuntimeError(f"injected crash on seed {RAISE_SEED}")
    return fake_trial(scene, tree, group)


def dying_trial(scene: SceneCache, tree: TreeTask, group: SceneGroup) -> TrialRecord:
    """Like fake_trial, but the worker process exits hard on the first tree of EXIT_SEED."""
    if group.scene.seed == EXIT_SEED and tree is group.trees[0] and tree.name == "p1_empty":
        os._exit(3)
    return fake_trial(scene, tree, group)


def slow_trial(scene: SceneCache, tree: TreeTask, group: SceneGroup) -> TrialRecord:
    """fake_trial after 0.4 s of wall time (for kill tests)."""
    time.sleep(0.4)
    return fake_trial(scene, tree, group)
