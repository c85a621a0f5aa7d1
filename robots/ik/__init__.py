"""Differential inverse kinematics: one small QP per control step over Pinocchio Jacobians."""

from bt_cable.robots.ik.diff_ik import DiffIK, IKInfeasibleError
from bt_cable.robots.ik.qp_backends import available_solvers

__all__ = ["DiffIK", "IKInfeasibleError", "available_solvers"]
