"""The vocabulary shared by export and import: BT.CPP 4 built-in nodes and bt-cable's marks.

Facts from BehaviorTree.CPP 4.10's sources (src/xml_parsing.cpp, src/basic_types.cpp,
src/controls, src/decorators): an attribute whose name does not start with a letter (such
as `_id`) is not a port, so BT.CPP keeps it without checking it against the node's model;
`Sequence` resumes from its running child, `ReactiveSequence` re-ticks every child on each
tick (py_trees' `memory` true / false); `Parallel` counts `success_count` (-1: all
children) and `failure_count`.
"""

from __future__ import annotations

from typing import Final

FORMAT: Final = "4"  # BTCPP_format
ID_ATTR: Final = "_id"  # a bt-cable leaf's `id` (the key of retry `vary` overrides)
VARY_ATTR: Final = "_vary"  # retry's per-attempt overrides, JSON
DURATION_ATTR: Final = "_duration"  # timeout's exact duration [s] when `msec` rounds it
KIND_ATTR: Final = "_bt_cable"  # the bt-cable node a BT.CPP built-in stands for ("guard")
DOC_ATTR: Final = "_description"  # on <BehaviorTree>: the tree's one-line doc
AUTONOMY_ATTR: Final = "_autonomy"  # on <BehaviorTree>: the tree's autonomy level

# bt-cable control node (canonical name, memory or policy) -> BT.CPP element and ports.
SEQUENCE: Final = {True: "Sequence", False: "ReactiveSequence"}
FALLBACK: Final = {True: "Fallback", False: "ReactiveFallback"}
PARALLEL: Final = "Parallel"
RETRY: Final = "RetryUntilSuccessful"
TIMEOUT: Final = "Timeout"
REPEAT: Final = "Repeat"
SIMPLE_DECORATORS: Final = {
    "invert": "Inverter",
    "force_success": "ForceSuccess",
    "force_failure": "ForceFailure",
}
SUBTREE: Final = "SubTree"

# BT.CPP built-ins that bt-cable has no equivalent for, with what to use instead.
NO_EQUIVALENT: Final = {
    "SequenceWithMemory": "bt-cable's sequence restarts after a failure; use Sequence",
    "ParallelAll": "use Parallel with success_count=-1 failure_count=1",
    "IfThenElse": "write it as a fallback of a sequence (condition, then) and the else",
    "WhileDoElse": "write it as a guard (a ReactiveSequence of condition and child)",
    "Switch2": "",
    "Switch3": "",
    "Switch4": "",
    "Switch5": "",
    "Switch6": "",
    "ManualSelector": "",
    "KeepRunningUntilFailure": "",
    "RepeatUntilFailure": "",
    "RunOnce": "",
    "Delay": "a timeout fails its child instead",
    "Precondition": "use a guard (a ReactiveSequence of condition and child)",
    "LoopDouble": "",
    "LoopString": "",
    "AlwaysSuccess": "use force_success around a leaf",
    "AlwaysFailure": "use force_failure around a leaf",
    "Script": "bt-cable has no scripting language or blackboard",
    "ScriptCondition": "bt-cable has no scripting language or blackboard",
    "SetBlackboard": "bt-cable has no blackboard",
    "UnsetBlackboard": "bt-cable has no blackboard",
    "Sleep": "",
    "WasEntryUpdated": "bt-cable has no blackboard",
    "SkipUnlessUpdated": "bt-cable has no blackboard",
    "WaitValueUpdate": "bt-cable has no blackboard",
    "EntryUpdated": "bt-cable has no blackboard",
}
# Element names that wrap a node in BT.CPP 3's style: <Action ID="Insert" .../>.
WRAPPERS: Final = ("Action", "Condition", "Control", "Decorator")
