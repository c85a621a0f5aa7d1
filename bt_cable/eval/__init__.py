"""Policy evaluation over randomized scenes: sweeps, executors, the result store, reports."""

from bt_cable.eval.executors import (
    Executor,
    LocalPoolExecutor,
    RayExecutor,
    SerialExecutor,
    make_executor,
)
from bt_cable.eval.record import SceneKey, TrialKey, TrialRecord
from bt_cable.eval.report import load_summary, write_report
from bt_cable.eval.run import SweepSummary, run_sweep
from bt_cable.eval.store import ResultStore
from bt_cable.eval.summary import Summary, summarize
from bt_cable.eval.sweep import SceneGroup, Sweep, SweepSettings, TreeTask, load_tree_task
from bt_cable.eval.sweep_file import read_sweep_file, sweep_from_mapping

__all__ = [
    "Executor", "LocalPoolExecutor", "RayExecutor", "ResultStore", "SceneGroup", "SceneKey",
    "SerialExecutor", "Summary", "Sweep", "SweepSettings", "SweepSummary", "TreeTask",
    "TrialKey", "TrialRecord", "load_summary", "load_tree_task", "make_executor",
    "read_sweep_file", "run_sweep", "summarize", "sweep_from_mapping", "write_report",
]
