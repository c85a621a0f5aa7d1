"""The base class of every leaf: declared parameters, robot binding and failure evidence."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar

import py_trees

from bt_cable.autonomy import AutonomyPolicy, Confirmation, ConfirmState
from bt_cable.data import DataBoard, Datum, InputRecord, Output
from bt_cable.errors import BackendError, BtCableError, ParameterError
from bt_cable.params import DataRef, ParamValues
from bt_cable.registry import DeclaredNode
from bt_cable.robots.interface import Cell

if TYPE_CHECKING:
    from bt_cable.operator import Operator

Status = py_trees.common.Status


@dataclass
class LeafOutcome:
    """What a leaf reported when it finished.

    Attributes:
        status: SUCCESS or FAILURE.
        reason: Why (for failures, the cause; for successes, a short summary).
        evidence: Measured values [SI] that support the reason.
        time: Backend clock time when it finished [s].
    """

    status: Status
    reason: str
    evidence: dict[str, float] = field(default_factory=dict)
    time: float = 0.0


class Leaf(py_trees.behaviour.Behaviour, DeclaredNode):
    """A behaviour-tree leaf over the robot abstraction.

    Lifecycle (py_trees contract): `__init__` stores parameters only (enough to draw
    the tree offline); `setup(robot=cell)` binds the robot abstraction; `initialise`
    starts an activation (subclasses override `start`, which returns a status as
    BehaviorTree.CPP's onStart does); `update` never blocks (subclasses override
    `step`); `terminate` stops what the leaf commanded (subclasses override `halt`).

    Subclasses declare `PARAMS` (and `OUTPUTS`), are registered with
    `@register_node("Name")` (bt_cable/registry.py), and finish with
    `return self.succeed(...)` / `return self.fail(...)` (a reason and evidence) from
    `start` or `step`.

    Parameters: `params` is a ParamValues from the tree loader, taken as it is (every
    value was parsed and checked once, with its location), or, for a leaf built by
    hand, a mapping of YAML-like values ("5 cm") parsed here against PARAMS.

    Data between leaves (bt_cable/data.py): a leaf that declares `OUTPUTS` gives every
    one of them with `set_outputs(...)` before `succeed(...)`; they are written to the tree's board
    then, and only on success. A parameter given as `{from: id.key}` (a DataRef) is read
    from the board when the activation starts, parsed against its declaration (units,
    range) and recorded in `inputs`; a missing or out-of-range value fails the leaf
    before it commands anything.
    """

    OUTPUTS: ClassVar[tuple[Output, ...]] = ()

    def __init__(self, name: str, params: Mapping[str, Any] | None = None) -> None:
        super().__init__(name=name)
        self._base_params: ParamValues = self.parse_params(params or {})
        # Read every tick: a plain dict to merge from, and the data-bound ones found once.
        self._base_dict: dict[str, Any] = dict(self._base_params)
        self._data_refs: dict[str, DataRef] = self._base_params.data_refs()
        self._overrides: dict[str, Any] = {}
        self._inputs: dict[str, InputRecord] = {}
        self.written: dict[str, Any] = {}
        self._outputs_given: dict[str, Any] = {}
        self._board: DataBoard | None = None
        self._robot: Cell | None = None
        self.outcome: LeafOutcome | None = None
        self.measurements: dict[str, float] = {}
        self.started_at: float | None = None
        # Confirmation hook (bt_cable/autonomy.py): inactive unless a policy is given.
        self._autonomy: AutonomyPolicy | None = None
        self._confirmer: Operator | None = None
        self._confirmation: Confirmation | None = None

    # -- parameters -----------------------------------------------------------------
    @property
    def base_params(self) -> ParamValues:
        """The parameters the leaf was built with [SI] (a DataRef where bound to data)."""
        return self._base_params

    @property
    def params(self) -> dict[str, Any]:
        """Effective parameters [SI]: declared values, the values read from the board in
        this activation (a DataRef until then), and any active overrides."""
        taken = {name: record.value for name, record in self._inputs.items()}
        return {**self._base_dict, **taken, **self._overrides}

    @property
    def inputs(self) -> dict[str, InputRecord]:
        """The parameters read from the board in this activation, by parameter name."""
        return {k: v for k, v in self._inputs.items() if k not in self._overrides}

    def data_refs(self) -> dict[str, DataRef]:
        """Parameters bound to another leaf's output (`{from: id.key}`), by name."""
        return self._data_refs

    def set_overrides(self, overrides: Mapping[str, Any]) -> None:
        """Replace the active overrides (already-parsed SI values); {} restores the base."""
        unknown = set(overrides) - set(self._base_params)
        if unknown:
            raise KeyError(f"{self.name}: unknown parameter(s) {sorted(unknown)}")
        merged = {**self._base_dict, **overrides}
        if not any(isinstance(v, DataRef) for v in merged.values()):
            self.check_params(merged)
        self._overrides = dict(overrides)

    def bind_board(self, board: DataBoard) -> None:
        """Use `board` for this leaf's outputs and data-bound parameters (build_tree does)."""
        self._board = board

    @property
    def board(self) -> DataBoard:
        if self._board is None:  # built by hand: a board of its own
            self._board = DataBoard()
        return self._board

    def _take_inputs(self) -> str | None:
        """Read the data-bound parameters from the board; the reason if one cannot be."""
        self._inputs = {}
        declared = {p.name: p for p in self.PARAMS}  # a board value is parsed when read
        for name, ref in self.data_refs().items():
            if name in self._overrides:
                continue
            datum = self.board.read(ref)
            if datum is None:
                return (f"parameter '{name}' reads {ref.text}, which has no value yet "
                        f"(no leaf with id '{ref.writer}' has succeeded)")
            try:
                value = declared[name].parse(datum.value)
            except ParameterError as error:
                return (f"parameter '{name}' from {ref.text} = {datum.value!r} (written by "
                        f"{datum.writer_type} at {datum.time:.2f} s): {error}")
            self._inputs[name] = InputRecord(ref.text, value, datum.writer_type,
                                             datum.writer_path, datum.time)
        if self._inputs:
            try:
                self.check_params(self.params)
            except ParameterError as error:
                return f"parameters read from the board: {error}"
        return None

    # -- robot binding ----------------------------------------------------------------
    def setup(self, **kwargs: Any) -> None:
        robot = kwargs.get("robot")
        if robot is None:
            raise BackendError(f"{self.name}: setup() needs robot=<Cell>")
        self._robot = robot
        if "operator" in kwargs:
            self._confirmer = kwargs["operator"]
        if kwargs.get("autonomy") is not None:
            self.set_autonomy(kwargs["autonomy"])

    def set_autonomy(self, policy: AutonomyPolicy | str | None) -> None:
        """Ask the operator before acting when `policy` requires it (None: never ask)."""
        self._autonomy = None if policy is None else AutonomyPolicy.parse(policy)

    @property
    def robot(self) -> Cell:
        if self._robot is None:
            raise BackendError(f"{self.name}: leaf used before setup(robot=...)")
        return self._robot

    def now(self) -> float:
        return self.robot.clock.now()

    @property
    def type_name(self) -> str:
        """The leaf's tree-language type (`Comb`), or its class name when unregistered."""
        meta = getattr(self, "bt_meta", None)
        if meta is not None:
            return str(meta.node_type)
        return self.NODE_TYPE or type(self).__name__

    @property
    def node_path(self) -> str:
        """The leaf's path in the built tree (its name when built by hand)."""
        meta = getattr(self, "bt_meta", None)
        return meta.path if meta is not None else self.name

    # -- lifecycle --------------------------------------------------------------------
    def initialise(self) -> None:
        self.outcome = None
        self.measurements = {}
        self.written = {}
        self._outputs_given = {}
        self.started_at = self.now()
        self.feedback_message = ""
        self._confirmation = None
        if self.data_refs():
            problem = self._take_inputs()
            if problem is not None:
                self.fail(problem)
                return
        if self._autonomy is not None:
            self._confirmation = self._autonomy.confirm(self, self._confirmer)
            if self._confirmation is not None:
                self.feedback_message = "waiting for operator confirmation"
                return  # start() once confirmed
        self._start()

    def _start(self) -> None:
        """Call `start()` and hold it to its contract: RUNNING, or the finished status."""
        status = self.start()
        if status is Status.RUNNING and self.outcome is None:
            return
        finished = self.outcome.status if self.outcome is not None else None
        if status is not finished:
            what = (f"finished it with {finished.name}" if finished is not None
                    else "did not call succeed() or fail()")
            raise BtCableError(f"{self.type_name} '{self.name}': start() returned "
                               f"{getattr(status, 'name', repr(status))} but {what}; it "
                               "returns Status.RUNNING, or self.succeed(...) / "
                               "self.fail(...)")

    def update(self) -> Status:
        if self.outcome is not None:
            return self.outcome.status
        if self._confirmation is not None:
            confirmation = self._confirmation
            state = confirmation.poll(self.elapsed())
            if state is ConfirmState.WAITING:
                return Status.RUNNING
            self._confirmation = None
            if state is not ConfirmState.GRANTED:
                return self.fail(confirmation.reason, waited=self.elapsed())
            self.started_at = self.now()  # the activation starts once confirmed
            self.feedback_message = ""
            self._start()
            if self.outcome is not None:
                return self.outcome.status
        return self.step()

    def terminate(self, new_status: Status) -> None:
        # py_trees also sends INVALID to children that finished long ago when a parent
        # resets; only an activation that is still running has anything to stop.
        if new_status == Status.INVALID and self.status == Status.RUNNING:
            if self._confirmation is not None:  # nothing commanded yet: withdraw the question
                self._confirmation.cancel()
                self._confirmation = None
                return
            self.halt()

    def elapsed(self) -> float:
        """Backend time since this activation started [s]."""
        return self.now() - (self.started_at if self.started_at is not None else self.now())

    # -- for subclasses -----------------------------------------------------------------
    def start(self) -> Status:
        """Begin an activation (send the first commands), like BehaviorTree.CPP's onStart.

        Returns:
            RUNNING to go on with `step` (called in the same tick), or the status of
            `self.succeed(...)` / `self.fail(...)` when the activation ends at once (a
            fault before anything was commanded, nothing to do).
        """
        return Status.RUNNING

    def step(self) -> Status:
        """One non-blocking tick; return RUNNING or finish with succeed()/fail()."""
        raise NotImplementedError

    def halt(self) -> None:
        """Stop whatever this leaf commanded (called when interrupted)."""

    def measure(self, **values: float) -> None:
        """Record measured values for the tick log."""
        self.measurements.update({k: float(v) for k, v in values.items()})

    def set_outputs(self, **values: Any) -> None:
        """Give this activation's outputs; they are written to the board on success."""
        self._outputs_given.update(values)

    def succeed(self, summary: str = "", **evidence: float) -> Status:
        """Finish with SUCCESS; a leaf with OUTPUTS must have given all of them
        (`set_outputs`), else it fails saying which are missing."""
        declared = [o.name for o in self.OUTPUTS]
        given, self._outputs_given = self._outputs_given, {}
        missing = [name for name in declared if name not in given]
        unknown = sorted(set(given) - set(declared))
        if missing or unknown:
            problem = (f"missing output(s) {', '.join(missing)}" if missing
                       else f"undeclared output(s) {', '.join(unknown)}")
            return self.fail(f"{self.type_name} succeeded without its "
                             f"declared outputs: {problem}", **evidence)
        self.measure(**evidence)
        if given:
            meta = getattr(self, "bt_meta", None)
            writer = meta.node_id if meta is not None and meta.node_id else self.name
            now = self.now()
            for name in declared:
                self.board.write(writer, name, Datum(given[name], self.type_name,
                                                     self.node_path, now))
            self.written = {name: given[name] for name in declared}
        self.outcome = LeafOutcome(Status.SUCCESS, summary, dict(self.measurements), self.now())
        self.feedback_message = summary
        return Status.SUCCESS

    def fail(self, reason: str, **evidence: float) -> Status:
        self.measure(**evidence)
        self.outcome = LeafOutcome(Status.FAILURE, reason, dict(self.measurements), self.now())
        self.feedback_message = reason
        return Status.FAILURE
