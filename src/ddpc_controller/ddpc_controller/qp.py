"""QP backends behind one interface:  min 1/2 z^T P z + q^T z  s.t.  l <= A z <= u.

:class:`OsqpBackend` sets OSQP up once with a fixed (dense-block) sparsity
pattern, then on every sample only updates the numbers and warm-starts from
the previous solution, as the osqp-python documentation recommends.
Polishing is off: OSQP 1.x prints "Polishing not needed" on every solve with
no active constraint even with verbose off (osqp/osqp#785), and a polished
solution is not always better (osqp/osqp#790); tight tolerances are used instead.
Every solution is checked by its primal residual before it is accepted.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import osqp
import scipy.sparse as sparse

from ddpc_common.ordered import matmul

from .errors import QpError

DAQP_INFINITY = 1e30  # DAQP reads a bound beyond this as none


def unconstrained_minimiser(hessian: np.ndarray, linear: np.ndarray) -> np.ndarray | None:
    """argmin 1/2 x^T H x + f^T x = -H^-1 f (n,) for a positive definite H (n x n); None if H is not.

    DAQP with no constraints, i.e. its own Cholesky factorization of H, C code compiled for the
    baseline instruction set: the same bits on every CPU, where ``np.linalg.solve`` (LAPACK on the BLAS
    kernel chosen for the CPU at run time) differs in the last bit from one CPU to another
    (:mod:`ddpc_common.ordered`).
    """
    import daqp  # optional dependency, as in DaqpBackend

    n = linear.size
    unbounded = np.full(n, DAQP_INFINITY)
    x, _, flag, _ = daqp.solve(np.ascontiguousarray(hessian, dtype=float), np.ascontiguousarray(linear, dtype=float),
                               np.zeros((0, n)), unbounded, -unbounded)
    return None if flag < 1 or x is None else np.asarray(x, dtype=float)


@dataclass
class QpSolution:
    x: np.ndarray
    status: str
    iterations: int
    # s, wall time: OSQP's solve() alone (its set-up or update before it is not counted); DAQP's update, with
    # the factorization of H and A when they changed, and solve (the residual is checked afterwards, not counted)
    solve_time: float


def _fixed_pattern(mask: np.ndarray) -> tuple[sparse.csc_matrix, np.ndarray, np.ndarray]:
    """A CSC matrix holding every entry where ``mask`` is True, even zeros."""
    cols, rows = np.nonzero(mask.T)  # column-major order = CSC storage order
    matrix = sparse.csc_matrix((np.ones(rows.size), (rows, cols)), shape=mask.shape)
    matrix.sort_indices()
    return matrix, rows, cols


class OsqpBackend:
    """OSQP, set up once and then updated and warm-started."""

    name = "osqp"
    exact = False  # ADMM stops within its tolerance

    def __init__(self, hessian_mask: np.ndarray, constraint_mask: np.ndarray, eps: float = 1e-10,
                 max_iter: int = 100000, residual_tolerance: float = 1e-6):
        self._p_pattern, self._p_rows, self._p_cols = _fixed_pattern(np.triu(hessian_mask))
        self._a_pattern, self._a_rows, self._a_cols = _fixed_pattern(constraint_mask)
        # eps_prim_inf: the QPs here are always feasible (0 <= v <= 1 is never empty and the slacks are
        # unbounded), so a primal infeasibility certificate is a false alarm of the ill-conditioned early
        # samples (seen at the 3rd and 4th control sample of the paper run); 1e-15 switches that test off.
        self.settings = dict(
            eps_abs=eps, eps_rel=eps, eps_prim_inf=1e-15, max_iter=max_iter, polishing=False, warm_starting=True,
            verbose=False,
        )
        self.residual_tolerance = residual_tolerance
        self._solver = None

    def solve(self, hessian, linear, constraints, lower, upper) -> QpSolution:
        """min 1/2 z^T H z + f^T z s.t. lower <= A z <= upper; set up at the first call, then updated and
        warm-started. QpError unless solved and the residuals check."""
        p_values = hessian[self._p_rows, self._p_cols]
        a_values = constraints[self._a_rows, self._a_cols]
        if self._solver is None:
            p_matrix = self._p_pattern.copy()
            p_matrix.data = p_values
            a_matrix = self._a_pattern.copy()
            a_matrix.data = a_values
            self._solver = osqp.OSQP()
            self._solver.setup(p_matrix, linear, a_matrix, lower, upper, **self.settings)
        else:
            self._solver.update(q=linear, l=lower, u=upper, Px=p_values, Ax=a_values)
        start = time.perf_counter()
        result = self._solver.solve(raise_error=False)  # statuses are checked below
        elapsed = time.perf_counter() - start
        status = str(result.info.status)
        if result.x is None or not np.all(np.isfinite(result.x)):
            raise QpError(f"OSQP returned no finite solution (status {status!r})")
        ax = matmul(constraints, result.x)
        residual = float(max(np.max(lower - ax, initial=0.0), np.max(ax - upper, initial=0.0)))
        if result.info.status_val not in (osqp.SolverStatus.OSQP_SOLVED, osqp.SolverStatus.OSQP_SOLVED_INACCURATE):
            raise QpError(f"OSQP status {status!r} after {result.info.iter} iterations")
        if residual > self.residual_tolerance:
            raise QpError(f"OSQP solution violates its constraints by {residual:.3g} (status {status!r})")
        return QpSolution(result.x.copy(), status, int(result.info.iter), elapsed)


class DaqpBackend:
    """DAQP, a dual active-set solver for small dense QPs (exact up to round-off).

    It needs the first ``n`` rows of A to be the identity (simple bounds), as
    :class:`~ddpc_controller.tracking_qp.TrackingQp` builds them. Like
    :class:`OsqpBackend` it sets its workspace up once (``daqp.Model``) and then
    updates the numbers, starting each solve from the previous active set.
    """

    name = "daqp"
    exact = True  # an active-set method: the minimiser up to round-off

    def __init__(self, hessian_mask: np.ndarray, constraint_mask: np.ndarray, residual_tolerance: float = 1e-6):
        import daqp  # optional dependency, imported only when chosen

        self._daqp = daqp
        self.residual_tolerance = residual_tolerance
        self._n = hessian_mask.shape[0]
        self._model = None
        self._hessian = self._constraints = None

    def solve(self, hessian, linear, constraints, lower, upper) -> QpSolution:
        """As OsqpBackend.solve, exactly (an active-set method); the first n rows of A must be the identity."""
        n = self._n
        if not np.array_equal(constraints[:n], np.eye(n)):
            raise QpError("DAQP backend needs the first n constraint rows to be simple bounds (identity)")
        data = dict(f=linear, bupper=np.minimum(upper, DAQP_INFINITY), blower=np.maximum(lower, -DAQP_INFINITY))
        # H and A only when they changed (a constant H, as DeePC's, is then factorized once)
        if self._model is None or not np.array_equal(hessian, self._hessian):
            data["H"], self._hessian = 0.5 * (hessian + hessian.T), hessian.copy()
        if constraints.shape[0] > n and (self._model is None or not np.array_equal(constraints, self._constraints)):
            data["A"], self._constraints = np.ascontiguousarray(constraints[n:]), constraints.copy()
        elif self._model is None:  # daqp.Model.update fails on an A with no rows (simple bounds only)
            data["A"] = np.zeros((0, n))
        start = time.perf_counter()
        if self._model is None:
            self._model = self._daqp.Model()
            flag, _ = self._model.setup(**data)
        else:
            flag = self._model.update(**data)
        if flag < 0:
            self._model = None
            raise QpError(f"DAQP set-up failed with exit flag {flag}")
        x, _, flag, info = self._model.solve()
        elapsed = time.perf_counter() - start
        if flag < 1 or x is None or not np.all(np.isfinite(x)):
            self._model = None  # a failed active set is not a warm start: set up afresh next sample
            raise QpError(f"DAQP exit flag {flag}")
        ax = matmul(constraints, x)
        residual = float(max(np.max(lower - ax, initial=0.0), np.max(ax - upper, initial=0.0)))
        if residual > self.residual_tolerance:
            raise QpError(f"DAQP solution violates its constraints by {residual:.3g}")
        return QpSolution(np.asarray(x, dtype=float).copy(), "solved", int(info.get("iterations", 0)), elapsed)


BACKENDS = {"osqp": OsqpBackend, "daqp": DaqpBackend}
