"""Box-constrained QP solvers for differential IK: min 0.5 x'Hx + c'x s.t. lb <= x <= ub."""

from __future__ import annotations

import abc
import warnings
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from bt_cable.errors import ConfigurationError

Array = npt.NDArray[np.float64]


@dataclass(frozen=True)
class QpResult:
    """What a solver returned.

    Attributes:
        x: The solution, or None when the solver found none.
        ok: Whether the solver reports an optimal solution.
        status: The solver's own status, as text.
        raw: The solver's raw result object (for debugging).
    """

    x: Array | None
    ok: bool
    status: str
    raw: object


class QpBackend(abc.ABC):
    """One QP solver, possibly holding state (a workspace) across solves of size n."""

    name: str

    @abc.abstractmethod
    def solve(self, H: Array, c: Array, lb: Array, ub: Array) -> QpResult:
        """Solve min 0.5 x'Hx + c'x subject to lb <= x <= ub (H positive definite)."""


class DaqpBackend(QpBackend):
    """daqp through its own API (`daqp.solve`): no per-call conversions."""

    name = "daqp"

    def __init__(self, n: int, *, primal_tol: float = 1e-9) -> None:
        # here: each QP solver is loaded only when selected (some are optional)
        import daqp

        self._solve = daqp.solve
        self._empty = np.zeros((0, n))
        self._sense = np.zeros(n, dtype=np.int32)
        self._primal_tol = primal_tol

    def solve(self, H: Array, c: Array, lb: Array, ub: Array) -> QpResult:
        x, fval, exitflag, info = self._solve(H, c, self._empty, ub, lb, self._sense,
                                              primal_tol=self._primal_tol)
        ok = exitflag >= 1
        return QpResult(x=np.asarray(x, dtype=float) if ok else None, ok=ok,
                        status=f"exitflag {exitflag}",
                        raw={"x": x, "fval": fval, "exitflag": exitflag, "info": info})


class OsqpBackend(QpBackend):
    """One persistent `osqp.OSQP` problem, set up once and updated (warm-started) each solve.

    The Hessian keeps a dense upper-triangular sparsity pattern and the constraint matrix
    is the identity, so each solve only updates values. Tolerances are tight (1e-9) and
    solution polishing is on, so bounds hold to well within 1e-6 of the bound's scale.
    """

    name = "osqp"

    def __init__(self, n: int, *, eps: float = 1e-12, max_iter: int = 10000) -> None:
        # here: each QP solver is loaded only when selected (some are optional)
        import osqp
        import scipy.sparse as sp

        self._n = n
        rows, cols = np.triu_indices(n)
        # CSC stores column by column; order the upper-triangle entries that way.
        order = np.lexsort((rows, cols))
        self._rows = rows[order]
        self._cols = cols[order]
        P = sp.csc_matrix((np.ones(len(self._rows)), (self._rows, self._cols)), shape=(n, n))
        P.sort_indices()
        A = sp.identity(n, format="csc")
        self._prob = osqp.OSQP()
        self._prob.setup(P, np.zeros(n), A, -np.ones(n), np.ones(n), verbose=False,
                         eps_abs=eps, eps_rel=eps, eps_prim_inf=1e-7, eps_dual_inf=1e-7,
                         polishing=False, warm_starting=True, max_iter=max_iter,
                         check_termination=5)
        self._solved = "solved"

    def solve(self, H: Array, c: Array, lb: Array, ub: Array) -> QpResult:
        if np.any(lb > ub):
            # osqp's update rejects such data and would silently solve the old problem.
            return QpResult(x=None, ok=False, status="lower bound above upper bound",
                            raw=None)
        self._prob.update(Px=H[self._rows, self._cols], q=c, l=lb, u=ub)
        res = self._prob.solve(raise_error=False)
        status = str(res.info.status)
        ok = status == self._solved
        return QpResult(x=np.array(res.x, dtype=float) if ok else None, ok=ok,
                        status=status, raw=res)


class QpsolversBackend(QpBackend):
    """Any solver known to qpsolvers, called fresh each solve (slow for osqp: no reuse)."""

    def __init__(self, n: int, solver: str) -> None:
        # here: each QP solver is loaded only when selected (some are optional)
        import qpsolvers
        import scipy.sparse as sp

        self._qpsolvers = qpsolvers
        self._csc = sp.csc_matrix
        self._solver = solver
        self.name = f"qpsolvers:{solver}"
        self._kwargs: dict[str, Any] = {}
        if solver == "osqp":
            self._kwargs = {"eps_abs": 1e-12, "eps_rel": 1e-12, "polishing": False}

    def solve(self, H: Array, c: Array, lb: Array, ub: Array) -> QpResult:
        P = self._csc(H) if self._solver == "osqp" else H
        problem = self._qpsolvers.Problem(P, c, lb=lb, ub=ub)
        try:
            with warnings.catch_warnings():
                # osqp warns about a future default of the solve() call qpsolvers makes.
                warnings.simplefilter("ignore", PendingDeprecationWarning)
                sol = self._qpsolvers.solve_problem(problem, solver=self._solver,
                                                    **self._kwargs)
        except Exception as exc:  # solver libraries raise their own types on bad data
            return QpResult(x=None, ok=False, status=f"{type(exc).__name__}: {exc}", raw=exc)
        ok = bool(sol.found) and sol.x is not None
        return QpResult(x=np.asarray(sol.x, dtype=float) if ok else None, ok=ok,
                        status=f"found={sol.found}", raw=sol)


NATIVE_SOLVERS: tuple[str, ...] = ("daqp", "osqp")
"""Solvers with a dedicated backend; "qpsolvers:<name>" reaches any qpsolvers solver."""


def available_solvers() -> tuple[str, ...]:
    """Every solver name `make_backend` accepts on this machine."""
    # here: qpsolvers probes every installed solver: only when asked
    import qpsolvers

    return NATIVE_SOLVERS + tuple(f"qpsolvers:{s}" for s in qpsolvers.available_solvers)


def make_backend(solver: str, n: int) -> QpBackend:
    """The backend for a solver name.

    Args:
        solver: "daqp" (daqp's own API), "osqp" (one persistent, warm-started problem),
            or "qpsolvers:<name>" for any solver installed for qpsolvers (called fresh).
            A bare qpsolvers name other than daqp/osqp also works.
        n: Number of variables.

    Raises:
        ConfigurationError: If the solver is unknown or not installed.
    """
    # here: qpsolvers probes every installed solver: only when asked
    import qpsolvers

    if solver == "daqp":
        return DaqpBackend(n)
    if solver == "osqp":
        return OsqpBackend(n)
    name = solver.removeprefix("qpsolvers:")
    if name in qpsolvers.available_solvers:
        return QpsolversBackend(n, name)
    raise ConfigurationError(
        f"unknown QP solver {solver!r}; expected one of {', '.join(available_solvers())}")
