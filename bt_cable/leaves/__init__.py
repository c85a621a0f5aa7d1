"""The leaves: chopstick primitives, force-guided insertion states, checks and escalation.

Importing this package registers every leaf type in `bt_cable.registry.REGISTRY`.
"""

from bt_cable.leaves.assess import AssessClutter
from bt_cable.leaves.checks import IsPortClear
from bt_cable.leaves.chopstick import Comb, Insert, MoveToPort, Rotate, Withdraw
from bt_cable.leaves.escalate import EscalateToOperator
from bt_cable.leaves.gripper_motion import (
    MoveToPreInsert,
    ReleaseTransceiver,
    RetractGripper,
    ViewPort,
)
from bt_cable.leaves.insertion import Align, Approach, InsertTransceiver, Search
from bt_cable.leaves.prongs import Close, Open
from bt_cable.leaves.recover import RecoverArm

__all__ = [
    "Align",
    "Approach",
    "AssessClutter",
    "Close",
    "Comb",
    "EscalateToOperator",
    "Insert",
    "InsertTransceiver",
    "IsPortClear",
    "MoveToPort",
    "MoveToPreInsert",
    "Open",
    "RecoverArm",
    "ReleaseTransceiver",
    "RetractGripper",
    "Rotate",
    "Search",
    "ViewPort",
    "Withdraw",
]
