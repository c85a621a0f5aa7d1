"""10,000 fuzzed primitive parameter sets: no command outside the safety envelope reaches an arm.

Each draw picks a leaf that moves an arm (the four primitives, the insertion states, the
approach and retreat moves), draws every declared parameter across its whole declared
range, runs the leaf for a few ticks on the kinematic FakeCell with both arms behind an
EnvelopeGuardedArm, and checks every command that got through to the arm itself.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import py_trees
from fake_cell import FakeCell

from bt_cable.errors import ParameterError
from bt_cable.nodes import default_registry
from bt_cable.params import Kind, Param
from bt_cable.robots.hardware.safety import EnvelopeGuardedArm, SafetyEnvelope, SafetyLimits
from bt_cable.robots.interface import Arm

MOVING_LEAVES = ("MoveToPort", "Insert", "Rotate", "Comb", "Withdraw", "ViewPort",
                 "MoveToPreInsert", "Approach", "Search", "Align", "InsertTransceiver",
                 "RetractGripper")
DRAWS = 10_000
TICKS = 6
DT = 0.02


def _limits(cell: FakeCell) -> SafetyLimits:
    centre = cell.port_pose.translation
    half = np.full(3, 0.35)
    return SafetyLimits(workspace_min=tuple(centre - half), workspace_max=tuple(centre + half),
                        max_tcp_speed=0.15, max_tcp_angular_speed=0.8)


def _draw(param: Param, rng: np.random.Generator) -> Any:
    """A value anywhere in the parameter's declared range (SI floats, as YAML numbers)."""
    if param.kind is Kind.CHOICE:
        return str(rng.choice(param.choices))
    if param.kind is Kind.BOOL:
        return bool(rng.integers(2))
    if param.kind is Kind.INT:
        lo = int(param.minimum if param.minimum is not None else 0)
        hi = int(param.maximum if param.maximum is not None else lo + 10)
        return int(rng.integers(lo, hi + 1))
    if param.kind is Kind.QUANTITY:
        default = 0.05 if param.required else float(param.default)
        lo = param.minimum if param.minimum is not None else min(0.0, default)
        hi = param.maximum if param.maximum is not None else max(1.0, 10.0 * abs(default))
        return float(rng.uniform(lo, hi))
    return param.default


def _record(arm: Arm, log: list[tuple[str, Any, float, float]]) -> None:
    """Log every motion command that reaches `arm` (behind the guard)."""
    move, joint_move, servo = arm.move_tool, arm.move_tool_joint_space, arm.servo_twist

    def move_tool(target: Any, *, linear_speed: float, angular_speed: float) -> None:
        log.append(("move", target, linear_speed, angular_speed))
        move(target, linear_speed=linear_speed, angular_speed=angular_speed)

    def move_joint(target: Any, *, linear_speed: float, angular_speed: float) -> None:
        log.append(("joint", target, linear_speed, angular_speed))
        joint_move(target, linear_speed=linear_speed, angular_speed=angular_speed)

    def servo_twist(twist: Any) -> None:
        log.append(("twist", np.array(twist, dtype=float), 0.0, 0.0))
        servo(twist)

    arm.move_tool = move_tool  # type: ignore[method-assign]
    arm.move_tool_joint_space = move_joint  # type: ignore[method-assign]
    arm.servo_twist = servo_twist  # type: ignore[method-assign]


def test_fuzzed_primitive_parameters_send_no_command_outside_the_envelope() -> None:
    rng = np.random.default_rng(2026)
    registry = default_registry()
    kinds = [registry.get(name) for name in MOVING_LEAVES]
    forwarded = refused = invalid = 0
    for _ in range(DRAWS):
        node_type = kinds[int(rng.integers(len(kinds)))]
        params = {p.name: _draw(p, rng) for p in node_type.params if p.kind is not Kind.STRING}
        cell = FakeCell(port_offset=tuple(rng.uniform(-0.003, 0.003, size=2)))
        limits = _limits(cell)
        log: list[tuple[str, Any, float, float]] = []
        guarded = []
        for name in ("chopstick_arm", "gripper_arm"):
            inner = getattr(cell, name)
            _record(inner, log)
            arm = EnvelopeGuardedArm(inner, SafetyEnvelope(limits))
            setattr(cell, name, arm)
            guarded.append(arm)
        try:
            leaf = node_type.node_class(node_type.name, params)
        except ParameterError:
            invalid += 1  # a combination the loader refuses too (e.g. a sweep step > 2 r)
            continue
        leaf.setup(robot=cell)
        for _ in range(TICKS):
            leaf.tick_once()
            if leaf.status is not py_trees.common.Status.RUNNING:
                break
            cell.advance(DT)
        refused += sum(len(arm.violations) for arm in guarded)
        for kind, what, linear, angular in log:
            forwarded += 1
            if kind == "twist":
                assert np.linalg.norm(what[:3]) <= limits.max_tcp_speed * (1 + 1e-9)
                assert np.linalg.norm(what[3:]) <= limits.max_tcp_angular_speed * (1 + 1e-9)
            else:
                p = what.translation
                assert np.all(p >= np.array(limits.workspace_min) - 1e-9), (node_type.name, p)
                assert np.all(p <= np.array(limits.workspace_max) + 1e-9), (node_type.name, p)
                assert 0.0 < linear <= limits.max_tcp_speed * (1 + 1e-9), (node_type.name, linear)
                assert 0.0 < angular <= limits.max_tcp_angular_speed * (1 + 1e-9)
    # Both outcomes were exercised: the draws reach outside the envelope, and most of
    # what the primitives send with their declared ranges is inside it.
    assert refused > 100
    assert forwarded > DRAWS
    assert invalid < DRAWS // 10
