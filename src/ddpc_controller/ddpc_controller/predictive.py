"""Model-free predictive control, eqs. 29-32 with input bounds (40) and soft
output constraints (section 4.2).

Each sample the network weights X_hat_k are realized as the state-space model
(19), augmented with the constant reference (30):

    xt_{k+1} = [Abar 0; 0 I_l] xt_k + [Nbar; 0] u_k,  xt_k = [xbar_k; z_ref_k]
    e_k = [L 0 ... 0 -I_l] xt_k

The tracking errors e_k .. e_{k+n_p-1} are predicted as F xt_k + Phi u_np (31),
where u_np = [u_k; ...; u_{k+n_p-2}] = M u and u = [u_k; ...; u_{k+n_c-1}]
(move blocking: u_{k+j} = u_{k+n_c-1} for j >= n_c). The QP (32) is

    min 1/2 u^T G u + f^T u,  G = M^T Phi^T Qt Phi M + Rt,  f = M^T Phi^T Qt F xt_k

with Qt = I_{n_p} kron Q^PC and Rt = I_{n_c} kron R^PC. The decision variables
are scaled by the input range (flows are ~1e-4 m^3/s) so the QP is well
conditioned. Soft output bounds add slacks eps >= 0 (m), one per predicted
sample by default, penalised by 1/2 w2 eps^2 + w1 eps each. Optional, off by
default (issue 23): a penalty on the moves u_k+j - u_k+j-1 and a weight on the
steady-state error of the last move (tracking_qp.py). The QP itself is
assembled by :class:`~ddpc_controller.tracking_qp.TrackingQp`.
"""

from __future__ import annotations

import numpy as np

from ddpc_estimator.network import NetworkDimensions
from ddpc_estimator.realization import realize, state_vector

from .errors import ControllerParameterError, QpError
from .law import ControlResult
from .minls import MinNormLeastSquaresController
from .qp import DaqpBackend, QpSolution
from .tracking_qp import QpData, SoftOutputBound, TrackingQp, blocking_matrix, prediction_matrices
from .validation import check_bounds, check_selection

__all__ = ["PredictiveController", "blocking_matrix", "prediction_matrices"]


def _symmetric(matrix: np.ndarray, size: int) -> bool:
    """Square of ``size`` and symmetric (eigvalsh alone reads one triangle and would accept any matrix)."""
    return matrix.shape == (size, size) and np.allclose(matrix, matrix.T, rtol=1e-12, atol=0.0)


class PredictiveController:
    """Linear MPC on the adapted network (eqs. 29-32), solved with OSQP or DAQP.

    ``make_step`` returns the first move u_k; with ``move_max`` (m,) every free move keeps
    |u_k+j - u_k+j-1| <= move_max (hard rows of the QP, the first one against u_k-1). If the QP fails, it falls back
    to the min-LS law (eq. 28) and reports why in ``fallback_reason``.
    """

    def __init__(self, dims: NetworkDimensions, selection, lower, upper, horizon: int,
                 control_horizon: int | None = None, output_weight=None, input_weight=None,
                 soft_bounds: tuple[SoftOutputBound, ...] = (), backend_factory=DaqpBackend,
                 rank_tolerance: float = 1e-9, move_weight=None, steady_state_weight: float = 0.0, move_max=None):
        self.dims = dims
        self.selection = check_selection(selection, dims.outputs)
        self.lower, self.upper = check_bounds(lower, upper, dims.inputs)
        control_horizon = horizon - 1 if control_horizon is None else control_horizon
        if not (isinstance(horizon, (int, np.integer)) and horizon >= 2):
            raise ControllerParameterError(f"horizon n_p={horizon!r} is invalid: integer >= 2")
        if not (isinstance(control_horizon, (int, np.integer)) and 1 <= control_horizon <= horizon - 1):
            raise ControllerParameterError(
                f"control horizon n_c={control_horizon!r} is invalid: valid range 1..n_p-1 = 1..{horizon - 1}"
            )
        self.horizon, self.control_horizon = int(horizon), int(control_horizon)
        l, m = self.selection.shape[0], dims.inputs
        self.output_weight = np.eye(l) if output_weight is None else np.asarray(output_weight, float)
        self.input_weight = np.eye(m) if input_weight is None else np.asarray(input_weight, float)
        if not _symmetric(self.output_weight, l) or np.any(np.linalg.eigvalsh(self.output_weight) < -1e-12):
            raise ControllerParameterError(f"Q^PC must be symmetric positive semidefinite of shape ({l}, {l})")
        if not _symmetric(self.input_weight, m) or np.any(np.linalg.eigvalsh(self.input_weight) <= 0):
            raise ControllerParameterError(f"R^PC must be symmetric positive definite of shape ({m}, {m})")
        for bound in soft_bounds:
            bound.check(dims.outputs)
            if bound.relative_degree > self.horizon - 1:
                raise ControllerParameterError(f"soft bound relative_degree={bound.relative_degree} is invalid for "
                                               f"n_p={self.horizon}: valid range 1..n_p-1 = 1..{self.horizon - 1}")
        self.soft_bounds = tuple(soft_bounds)
        if move_weight is not None:
            move_weight = np.asarray(move_weight, float)
            if not _symmetric(move_weight, m) or np.any(np.linalg.eigvalsh(move_weight) < -1e-12):
                raise ControllerParameterError(f"the move weight must be symmetric positive semidefinite of shape "
                                               f"({m}, {m})")
            if dims.input_lags < 2:
                raise ControllerParameterError("a move penalty needs u_k-1 in the history: n_u >= 2")
        if not (np.isfinite(steady_state_weight) and steady_state_weight >= 0):
            raise ControllerParameterError(f"steady_state_weight={steady_state_weight!r} is invalid: valid is a "
                                           "finite value >= 0")
        self.problem = TrackingQp(self.horizon, self.control_horizon, self.selection, self.lower, self.upper,
                                  self.output_weight, self.input_weight, self.soft_bounds, move_weight,
                                  steady_state_weight, bias_states=dims.outputs, move_max=move_max)
        self.blocking = self.problem.blocking
        self.scale = self.problem.scale
        self._fallback = MinNormLeastSquaresController(dims, self.selection, self.lower, self.upper, rank_tolerance)
        self.backend = backend_factory(*self.problem.masks)
        self.last_qp: QpData | None = None

    def build_qp(self, weights, outputs_history, inputs_history, reference) -> QpData:
        """The scaled QP (P, q, A, l, u) of eq. 32 plus the soft bounds for X_hat_k, ybar_k and ubar_k-1."""
        model = realize(self.dims, weights)  # (19)
        xbar = state_vector(self.dims, outputs_history, inputs_history, weights)
        previous = np.asarray(inputs_history, dtype=float)[: self.dims.inputs]  # u_k-1 heads ubar_k-1 (19)
        return self.problem.update(model, xbar, reference, previous)

    def unconstrained_solution(self, *qp) -> QpSolution | None:
        """The exact unconstrained minimiser, if it is feasible (see :meth:`TrackingQp.unconstrained_point`)."""
        point = self.problem.unconstrained_point(QpData(*qp))
        return None if point is None else QpSolution(point, "unconstrained", 0, 0.0)

    def make_step(self, weights, outputs_history, inputs_history, reference) -> ControlResult:
        """u_k from X_hat_k, ybar_k, ubar_{k-1} and the reference: z_ref (l,) held over the horizon (eq. 30),
        or one row per predicted output y_k .. y_k+n_p-1, (n_p, l) (preview)."""
        m = self.dims.inputs
        qp = self.build_qp(weights, outputs_history, inputs_history, reference)
        self.last_qp = qp  # (P, q, A, l, u) of this step, for inspection (conditioning, residuals)
        try:
            # an exact backend (DAQP) finds the unconstrained minimiser itself; ADMM (OSQP) would stop short of it
            solution = (None if self.backend.exact else self.unconstrained_solution(*qp)) or self.backend.solve(*qp)
        except QpError as error:
            held = np.asarray(reference, dtype=float)
            held = held[1] if held.ndim == 2 else held  # min-LS aims at y_k+1 only
            result = self._fallback.make_step(weights, outputs_history, inputs_history, held)
            result.fallback_reason = str(error)
            result.status = "fallback"
            return result
        flows = self.lower + self.scale * solution.x[:m]
        flows = np.clip(flows, self.lower, self.upper)  # remove solver round-off at the bounds
        slack = max((float(np.max(eps)) for eps in self.problem.violations(solution.x)), default=0.0)
        return ControlResult(flows=flows, law="mpc", status=solution.status, iterations=solution.iterations,
                             solve_time=solution.solve_time, slack=slack)
