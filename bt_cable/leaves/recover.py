"""RecoverArm: bring an arm back after a fault, once the operator agrees."""

from __future__ import annotations

from typing import Any

from bt_cable.errors import RecoveryError
from bt_cable.leaf import Leaf, Status
from bt_cable.leaves.common import fault_evidence, seconds
from bt_cable.operator import AutoOperator, Decision, Operator, PendingDecision
from bt_cable.params import TIME, Kind, Param
from bt_cable.registry import register_node
from bt_cable.robots.interface import Arm, Fault

#: What the operator may answer.
RECOVER_OPTIONS = (Decision.CONTINUE, Decision.ABORT)


@register_node("RecoverArm")
class RecoverArm(Leaf):
    """Clear an arm's latched fault so that the tree can go on with it.

    Succeeds at once when the arm has no fault. Otherwise it asks the operator (unless
    `ask` is false) whether to recover, naming the fault: UR's rule is to inspect the
    cause of a protective stop before unlocking it. On `continue` it calls the arm's
    `recover()` each tick until the arm is ready (a UR controller unlocks a protective
    stop only 5 s after it happened, then the control script is uploaded again; after a
    lost link or an RTDE watchdog stop the arm reconnects and uploads the script again)
    and succeeds; it fails on `abort`, on no answer within `timeout`, when the fault
    cannot be cleared from software (an emergency stop, a controller that stays
    unreachable: the reason says what a person has to do), or when recovery takes
    longer than `recovery_timeout`.

    Put it where a tree goes on after a failure with the same arm, e.g. first in the
    reset step of a retry, so that the next attempt starts from a healthy arm.
    """

    PARAMS = (
        Param("arm", choices=("chopstick", "gripper"), default="chopstick",
              doc="the arm to recover"),
        Param("ask", kind=Kind.BOOL, default=True, doc="ask the operator before clearing a fault"),
        Param("timeout", unit=TIME, default=300.0, min=1.0, max=3600.0,
              doc="how long to wait for the operator's answer [s]"),
        Param("recovery_timeout", unit=TIME, default=30.0, min=1.0, max=300.0,
              doc="longest recovery once agreed [s]"),
    )

    def __init__(self, name: str, params: dict[str, object] | None = None) -> None:
        super().__init__(name, params)
        self._operator: Operator | None = None
        self._pending: PendingDecision | None = None
        self._fault: Fault | None = None
        self._recovering_since: float | None = None

    def setup(self, **kwargs: Any) -> None:
        super().setup(**kwargs)
        self._operator = kwargs.get("operator")

    @property
    def arm(self) -> Arm:
        arm: Arm = getattr(self.robot, f"{self.params['arm']}_arm")
        return arm

    def _question(self, fault: Fault) -> str:
        return (f"The {self.params['arm']} arm stopped: {fault.reason}. Inspect the cell "
                f"(UR: find the cause of a protective stop before unlocking). Recover the "
                f"arm and continue, or abort?")

    def start(self) -> Status:
        self._pending = None
        self._recovering_since = None
        self._fault = self.arm.fault()
        if self._fault is None:
            return self.succeed(f"{self.params['arm']} arm: no fault")
        if not self.params["ask"]:
            self._recovering_since = self.now()
            return Status.RUNNING
        operator = self._operator if self._operator is not None else AutoOperator(Decision.ABORT)
        self._pending = operator.ask(self._question(self._fault), RECOVER_OPTIONS,
                                     self.params["timeout"], node=self.node_path)
        return Status.RUNNING

    def step(self) -> Status:
        assert self._fault is not None  # start() succeeded otherwise
        evidence = fault_evidence(self._fault)
        if self._pending is not None:
            answer = self._pending.poll()
            if answer is None:
                if self.elapsed() < self.params["timeout"]:
                    return Status.RUNNING
                self._pending.cancel()
                self._pending = None
                return self.fail(f"no operator answer within {seconds(self.params['timeout'])}"
                                 f"; the {self.params['arm']} arm stays stopped "
                                 f"({self._fault.reason})", **evidence)
            self._pending = None
            if answer.decision is not Decision.CONTINUE:
                return self.fail(f"operator {answer.operator} chose {answer.decision.value}: "
                                 f"the {self.params['arm']} arm stays stopped "
                                 f"({self._fault.reason})", **evidence)
            self._recovering_since = self.now()
        assert self._recovering_since is not None
        try:
            ready = self.arm.recover()
        except RecoveryError as exc:
            return self.fail(f"cannot recover: {exc}", **evidence)
        waited = self.now() - self._recovering_since
        if ready:
            return self.succeed(f"{self.params['arm']} arm recovered from: "
                                f"{self._fault.reason}", recovery_time=waited, **evidence)
        if waited > self.params["recovery_timeout"]:
            return self.fail(f"{self.params['arm']} arm not recovered within "
                             f"{seconds(self.params['recovery_timeout'])} "
                             f"({self._fault.reason})", recovery_time=waited, **evidence)
        return Status.RUNNING

    def halt(self) -> None:
        if self._pending is not None:
            self._pending.cancel()
            self._pending = None
