"""DiffIK: convergence, hard joint limits, whole-step scaling, infeasibility, solvers."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from robot_fixtures import Q_HOME

from bt_cable.errors import BtCableError, ConfigurationError
from bt_cable.robots.ik import DiffIK, IKInfeasibleError, available_solvers
from bt_cable.robots.pose import Pose
from bt_cable.robots.ur5e import dh

SOLVERS = ["daqp", "osqp", "qpsolvers:daqp", "qpsolvers:osqp"]
DT = 0.002
VMAX_STEP = dh.V_MAX * DT  # [rad] per step


def test_available_solvers_lists_the_native_ones() -> None:
    names = available_solvers()
    assert names[:2] == ("daqp", "osqp")
    assert "qpsolvers:daqp" in names


@pytest.mark.parametrize("solver", SOLVERS)
def test_converges_to_reachable_targets(pin_model: pin.Model, solver: str) -> None:
    rng = np.random.default_rng(10)
    ik = DiffIK(pin_model, frame="tcp", solver=solver, dt=DT)
    for _ in range(3):
        q_goal = Q_HOME + rng.uniform(-0.4, 0.4, 6)
        target = ik.fk(q_goal)
        q = q_goal + rng.uniform(-0.2, 0.2, 6)
        for _ in range(200):
            q = q + ik.step(q, target)
        dp, dr = ik.fk(q).error_to(target)
        assert dp < 1e-9 and dr < 1e-9


def test_solve_finds_a_goal_configuration_or_says_it_cannot(pin_model: pin.Model) -> None:
    ik = DiffIK(pin_model, frame="tcp", dt=DT)
    q_goal = Q_HOME + np.array([0.3, -0.2, 0.25, 0.1, -0.3, 0.2])
    target = ik.fk(q_goal)
    q = ik.solve(Q_HOME, target)
    assert q is not None
    dp, dr = ik.fk(q).error_to(target)
    assert dp < 1e-5 and dr < 1e-4
    # Two metres out of reach: no configuration, no exception.
    assert ik.solve(Q_HOME, target.translated_local([0.0, 0.0, 2.0])) is None


def test_twist_moves_the_frame_along_its_own_axes(pin_model: pin.Model) -> None:
    ik = DiffIK(pin_model, frame="tcp", dt=DT)
    start = ik.fk(Q_HOME)
    twist = np.array([0.05, -0.02, 0.03, 0.1, 0.0, -0.2])
    q = Q_HOME + ik.step(Q_HOME, twist_frame=twist)
    moved = ik.fk(q)
    expect = start @ Pose.from_matrix(pin.exp6(twist * DT).homogeneous)
    dp, dr = moved.error_to(expect)
    assert dp < 2e-7 and dr < 2e-7  # second order in dt: the step is 1.3e-4 m, 4.5e-4 rad


@pytest.mark.parametrize("solver", SOLVERS)
def test_respects_velocity_limits(pin_model: pin.Model, solver: str) -> None:
    ik = DiffIK(pin_model, frame="tcp", solver=solver, dt=DT)
    far = ik.fk(Q_HOME).translated_local([0.3, -0.2, 0.1]).rotated_local([0, 1, 0], 1.0)
    q = Q_HOME.copy()
    binding = 0
    for _ in range(300):
        dq = ik.step(q, far)
        assert np.all(np.abs(dq) / DT <= dh.V_MAX + 1e-6)
        binding += int(np.max(np.abs(dq) / VMAX_STEP) > 1.0 - 1e-6)
        q = q + dq
    assert binding > 10  # the limit did bind on many steps


@pytest.mark.parametrize("solver", SOLVERS)
def test_respects_position_limits(pin_model: pin.Model, solver: str) -> None:
    margin = 0.01
    ik = DiffIK(pin_model, frame="tcp", solver=solver, dt=DT, position_margin=margin)
    upper = dh.Q_UPPER[5] - margin
    q = Q_HOME.copy()
    q[5] = upper - 0.05
    spin = np.array([0.0, 0.0, 0.0, 0.0, 0.0, 2.0])  # about the tool axis: wrist 3 turns
    for _ in range(100):
        q = q + ik.step(q, twist_frame=spin)
        assert q[5] <= upper + 1e-6 * DT
        assert np.all(q >= dh.Q_LOWER + margin - 1e-9)
        assert np.all(q <= dh.Q_UPPER - margin + 1e-9)
    assert q[5] == pytest.approx(upper, abs=1e-6)  # it went right up to the bound


def _singular_q() -> np.ndarray:
    q = Q_HOME.copy()
    q[4] = 1e-3  # wrist 2 near zero: wrist 1 and wrist 3 axes almost aligned
    return q


@pytest.mark.parametrize("solver", SOLVERS)
def test_scales_the_whole_step_near_a_singularity(pin_model: pin.Model, solver: str) -> None:
    damping = 1e-6
    ik = DiffIK(pin_model, frame="tool0", solver=solver, dt=DT, damping=damping)
    q = _singular_q()
    J = ik.jacobian(q)
    # The tool0 twist that needs the singular direction: rotation about the axis
    # perpendicular to the (nearly aligned) wrist axes.
    _, _, vt = np.linalg.svd(J)
    twist = J @ vt[-1]
    twist = 0.05 * twist / np.linalg.norm(twist[:3]) if np.linalg.norm(twist[:3]) > 0 else twist
    twist = np.r_[0.0, 0.05, 0.0, 0.3, 0.0, 0.0] + twist
    H = J.T @ J + damping * np.eye(6)
    unscaled = np.linalg.solve(H, J.T @ twist) * DT
    assert np.max(np.abs(unscaled) / VMAX_STEP) > 2.0  # the request exceeds the limits

    dq = ik.step(q, twist_frame=twist)
    assert ik.last_scale < 0.5
    assert np.max(np.abs(dq) / VMAX_STEP) == pytest.approx(1.0, abs=1e-6)
    cos = dq @ unscaled / (np.linalg.norm(dq) * np.linalg.norm(unscaled))
    assert cos > 1.0 - 1e-9  # same direction as the unscaled step
    np.testing.assert_allclose(dq, ik.last_scale * unscaled, rtol=1e-6, atol=1e-9)
    clipped = np.clip(unscaled, -VMAX_STEP, VMAX_STEP)
    cos_clipped = clipped @ unscaled / (np.linalg.norm(clipped) * np.linalg.norm(unscaled))
    assert cos_clipped < cos - 1e-3  # clipping joint by joint would have turned the step


@pytest.mark.parametrize("solver", SOLVERS)
def test_raises_when_limits_make_the_step_infeasible(pin_model: pin.Model,
                                                     solver: str) -> None:
    ik = DiffIK(pin_model, frame="tcp", solver=solver, dt=DT)
    q = Q_HOME.copy()
    q[2] = dh.Q_UPPER[2] + 0.1  # elbow far past its limit: one step cannot get back
    with pytest.raises(IKInfeasibleError, match=r"joint\(s\) \[2\]") as info:
        ik.step(q, ik.fk(Q_HOME))
    err = info.value
    assert isinstance(err, BtCableError)
    assert err.H.shape == (6, 6) and err.c.shape == (6,)
    assert err.lb[2] > err.ub[2]
    assert err.solver == solver
    assert err.result is not None and not err.result.ok
    np.testing.assert_array_equal(err.q, q)


def test_all_solvers_give_the_same_step(pin_model: pin.Model) -> None:
    rng = np.random.default_rng(11)
    iks = {s: DiffIK(pin_model, frame="tcp", solver=s, dt=DT) for s in SOLVERS}
    for trial in range(30):
        q = Q_HOME + rng.uniform(-0.5, 0.5, 6)
        offset = rng.uniform(-1.0, 1.0, 3) * (0.002 if trial % 2 else 0.1)  # small or far
        target = iks["daqp"].fk(q).translated_local(offset).rotated_local(
            rng.normal(size=3), float(rng.uniform(0.0, 0.3)))
        steps = {s: ik.step(q, target) for s, ik in iks.items()}
        for s in SOLVERS[1:]:
            np.testing.assert_allclose(steps[s], steps["daqp"], atol=1e-6 * DT, rtol=0,
                                       err_msg=s)


def test_tracks_a_moving_target_closed_on_the_measured_pose(pin_model: pin.Model) -> None:
    ik = DiffIK(pin_model, frame="tcp", dt=DT)
    start = ik.fk(Q_HOME)
    q = Q_HOME.copy()
    rng = np.random.default_rng(12)
    for k in range(1, 501):
        target = start.translated_local([0.05 * k / 500, 0.0, 0.0])
        # The "measured" q carries noise: each step corrects from where the arm is.
        q = q + ik.step(q, target) + rng.normal(scale=1e-5, size=6)
    dp, _ = ik.fk(q).error_to(start.translated_local([0.05, 0.0, 0.0]))
    assert dp < 2e-5


def test_constructor_and_step_validate_their_input(pin_model: pin.Model) -> None:
    with pytest.raises(ConfigurationError, match=r"unknown frame 'nope'; the model has .*tool0"):
        DiffIK(pin_model, frame="nope")
    with pytest.raises(ConfigurationError, match="unknown QP solver 'cvx'; expected one of"):
        DiffIK(pin_model, solver="cvx")
    with pytest.raises(ConfigurationError, match="gain must be in"):
        DiffIK(pin_model, gain=0.0)
    with pytest.raises(ConfigurationError, match="dt must be > 0"):
        DiffIK(pin_model, dt=0.0)
    with pytest.raises(ConfigurationError, match="velocity_limit must be 6"):
        DiffIK(pin_model, velocity_limit=np.ones(5))
    ik = DiffIK(pin_model)
    with pytest.raises(ConfigurationError, match="give target_pose_world, twist_frame"):
        ik.step(Q_HOME)
    with pytest.raises(ConfigurationError, match=r"q must have shape \(6,\)"):
        ik.step(np.zeros(7), twist_frame=np.zeros(6))
    with pytest.raises(ConfigurationError, match=r"twist_frame must have shape \(6,\)"):
        ik.step(Q_HOME, twist_frame=np.zeros(3))
