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
conditioned. Soft output bounds add one slack eps >= 0 (m) per bound, shared
over the horizon, penalised by 1/2 w2 eps^2 + w1 eps.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddpc_estimator.network import NetworkDimensions
from ddpc_estimator.realization import realize, state_vector

from .errors import ControllerParameterError, QpError
from .law import ControlResult
from .minls import MinNormLeastSquaresController, check_bounds, check_selection
from .qp import OsqpBackend, QpSolution


@dataclass(frozen=True)
class SoftOutputBound:
    """Soft bound on one measured output y[output] (m): lower or upper, or both."""

    output: int
    upper: float | None = None
    lower: float | None = None
    quadratic_weight: float = 1e4  # w2, per m^2 (Q^PC = I weighs errors per m^2)
    linear_weight: float = 1e2  # w1, per m

    def check(self, outputs: int) -> None:
        if not (0 <= self.output < outputs):
            raise ControllerParameterError(f"soft bound output index {self.output} is invalid: valid range 0..{outputs - 1}")
        if self.upper is None and self.lower is None:
            raise ControllerParameterError("soft bound needs an upper or a lower value")
        for name in ("upper", "lower"):
            value = getattr(self, name)
            if value is not None and not np.isfinite(value):
                raise ControllerParameterError(f"soft bound {name}={value!r} must be finite")
        if self.upper is not None and self.lower is not None and self.lower >= self.upper:
            raise ControllerParameterError(f"soft bound lower={self.lower} must be < upper={self.upper}")
        if not (self.quadratic_weight > 0 and self.linear_weight >= 0):
            raise ControllerParameterError("soft bound weights need quadratic_weight > 0 and linear_weight >= 0")


def _symmetric(matrix: np.ndarray, size: int) -> bool:
    """Square of ``size`` and symmetric (eigvalsh alone reads one triangle and would accept any matrix)."""
    return matrix.shape == (size, size) and np.allclose(matrix, matrix.T, rtol=1e-12, atol=0.0)


def blocking_matrix(horizon: int, control_horizon: int, inputs: int) -> np.ndarray:
    """M of eq. 32: ((n_p - 1) m x n_c m), u_{k+j} = u_{k+min(j, n_c-1)}."""
    moves = horizon - 1
    blocking = np.zeros((moves * inputs, control_horizon * inputs))
    for j in range(moves):
        block = min(j, control_horizon - 1)
        blocking[j * inputs : (j + 1) * inputs, block * inputs : (block + 1) * inputs] = np.eye(inputs)
    return blocking


def prediction_matrices(state_matrix, input_matrix, output_matrix, horizon):
    """Stacked free and forced responses of w_i = C A^i x + sum_j C A^{i-1-j} B u_j, i = 0..n_p-1 (eq. 31).

    Returns (F ((n_p q) x ns), Phi ((n_p q) x ((n_p - 1) m))) for C of q rows.
    Phi is block lower-triangular Toeplitz in the Markov parameters C A^i B,
    assembled with one gather instead of a loop over its blocks.
    """
    q = output_matrix.shape[0]
    m = input_matrix.shape[1]
    moves = max(horizon - 1, 0)
    ns = state_matrix.shape[0]
    powers = np.empty((horizon, q, ns))
    powers[0] = output_matrix
    # C A^i for i < horizon by doubling: rows [C; ...; C A^(h-1)] times A^h give the next h powers
    done, square = 1, state_matrix
    while done < horizon:
        take = min(done, horizon - done)
        powers[done : done + take] = (powers[:take].reshape(take * q, ns) @ square).reshape(take, q, ns)
        done += take
        if done < horizon:
            square = square @ square
    markov = np.zeros((horizon, q, m))  # markov[i] = C A^i B; the last one stays zero (the "no effect" block)
    markov[: horizon - 1] = powers[: horizon - 1] @ input_matrix
    rows, cols = np.indices((horizon, moves))
    index = np.where(cols < rows, rows - 1 - cols, horizon - 1)
    forced = markov[index].transpose(0, 2, 1, 3).reshape(horizon * q, moves * m)
    return powers.reshape(horizon * q, -1), forced


class PredictiveController:
    """Linear MPC on the adapted network (eqs. 29-32), solved with OSQP.

    ``make_step`` returns the first move u_k. If the QP fails, it falls back
    to the min-LS law (eq. 28) and reports why in ``fallback_reason``.
    """

    def __init__(self, dims: NetworkDimensions, selection, lower, upper, horizon: int = 20,
                 control_horizon: int | None = None, output_weight=None, input_weight=None,
                 soft_bounds: tuple[SoftOutputBound, ...] = (), backend_factory=OsqpBackend,
                 rank_tolerance: float = 1e-9):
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
        self.soft_bounds = tuple(soft_bounds)
        self.blocking = blocking_matrix(self.horizon, self.control_horizon, m)
        self.scale = self.upper - self.lower  # u = diag(scale) v per input
        # Constant parts of the QP, built once
        self._scale_matrix = np.diag(np.tile(self.scale, self.control_horizon))
        self._blocked_scaled = self.blocking @ self._scale_matrix  # M D
        self._offset = np.tile(self.lower, self.control_horizon)  # u = D v + offset keeps v in [0, 1]
        self._offset_moves = self.blocking @ self._offset
        self._weight_q = np.kron(np.eye(self.horizon), self.output_weight)  # Qt
        self._input_cost = self._scale_matrix @ np.kron(np.eye(self.control_horizon), self.input_weight)
        self._hessian_r = self._input_cost @ self._scale_matrix  # D Rt D
        self._linear_r = self._input_cost @ self._offset  # D Rt offset
        self._fallback = MinNormLeastSquaresController(dims, self.selection, self.lower, self.upper, rank_tolerance)
        self._rows = self._constraint_rows()
        n_var = self.control_horizon * m + len(self._rows)
        hessian_mask = np.ones((n_var, n_var), dtype=bool)
        hessian_mask[self.control_horizon * m :, :] = False
        hessian_mask[:, self.control_horizon * m :] = False
        hessian_mask[np.diag_indices(n_var)] = True
        n_soft_rows = len(self._rows) * (self.horizon - 1)
        constraint_mask = np.zeros((n_var + n_soft_rows, n_var), dtype=bool)
        constraint_mask[:n_var, :n_var] = np.eye(n_var, dtype=bool)
        for index in range(len(self._rows)):
            rows = slice(n_var + index * (self.horizon - 1), n_var + (index + 1) * (self.horizon - 1))
            constraint_mask[rows, : self.control_horizon * m] = True
            constraint_mask[rows, self.control_horizon * m + index] = True
        self.qp_masks = (hessian_mask, constraint_mask)  # the sparsity of (P, A), fixed for the controller's life
        self.backend = backend_factory(*self.qp_masks)
        self.last_qp = None

    def _constraint_rows(self) -> list[tuple[int, float, float, float, float]]:
        """(output, sign, bound, w2, w1) per soft bound: sign +1 upper, -1 lower."""
        rows = []
        for bound in self.soft_bounds:
            if bound.upper is not None:
                rows.append((bound.output, 1.0, bound.upper, bound.quadratic_weight, bound.linear_weight))
            if bound.lower is not None:
                rows.append((bound.output, -1.0, bound.lower, bound.quadratic_weight, bound.linear_weight))
        return rows

    def build_qp(self, weights, outputs_history, inputs_history, reference):
        """The scaled QP (P, q, A, l, u) of eq. 32 plus the soft bounds; see the module docstring.

        The error prediction (31) of the augmented model (30) is formed from the
        output prediction of (19), since e_i = L y_i - z_ref with z_ref constant
        over the horizon: F xt = (I kron L) F_y xbar - 1 kron z_ref and
        Phi = (I kron L) Phi_y. The same output prediction serves the soft bounds.
        """
        dims, m = self.dims, self.dims.inputs
        l = self.selection.shape[0]
        r = dims.outputs
        model = realize(dims, weights)  # (19)
        xbar = state_vector(dims, outputs_history, inputs_history, weights)
        y_free, y_forced = prediction_matrices(model.state_matrix, model.input_matrix, model.output_matrix,
                                               self.horizon)  # y_k .. y_k+n_p-1
        horizon = self.horizon
        free_outputs = (y_free @ xbar).reshape(horizon, r)
        reference = np.asarray(reference, dtype=float)
        if reference.shape not in ((l,), (horizon, l)):
            raise ControllerParameterError(f"reference of shape {reference.shape}: valid is ({l},) held or "
                                           f"({horizon}, {l}) previewed")
        errors0 = (free_outputs @ self.selection.T - reference).reshape(-1)  # (30), (31); preview: row i - z_ref_k+i
        forced = np.einsum("lr,irj->ilj", self.selection, y_forced.reshape(horizon, r, -1)).reshape(horizon * l, -1)
        forced_blocked = forced @ self._blocked_scaled
        residual0 = errors0 + forced @ self._offset_moves
        weighted = self._weight_q @ forced_blocked
        hessian_u = forced_blocked.T @ weighted + self._hessian_r  # G (32), scaled
        linear_u = weighted.T @ residual0 + self._linear_r  # f (32), scaled
        n_u = self.control_horizon * m
        n_s = len(self._rows)
        n_var = n_u + n_s
        hessian = np.zeros((n_var, n_var))
        hessian[:n_u, :n_u] = hessian_u
        linear = np.zeros(n_var)
        linear[:n_u] = linear_u
        constraints = [np.eye(n_var)]
        lower = [np.zeros(n_u), np.zeros(n_s)]
        upper = [np.ones(n_u), np.full(n_s, np.inf)]
        for index, (output, sign, bound, w2, w1) in enumerate(self._rows):
            hessian[n_u + index, n_u + index] = w2
            linear[n_u + index] = w1
            rows = np.arange(1, horizon) * r + output  # y_{k+1} .. y_{k+n_p-1}
            gain = y_forced[rows] @ self.blocking
            block = np.zeros((horizon - 1, n_var))
            block[:, :n_u] = sign * gain @ self._scale_matrix
            block[:, n_u + index] = -1.0  # sign (y - bound) - eps <= 0
            constraints.append(block)
            predicted = free_outputs[1:, output] + gain @ self._offset
            lower.append(np.full(horizon - 1, -np.inf))
            upper.append(sign * (bound - predicted))
        return hessian, linear, np.vstack(constraints), np.concatenate(lower), np.concatenate(upper)

    def unconstrained_solution(self, hessian, linear, constraints, lower, upper) -> QpSolution | None:
        """The unconstrained minimiser -G^-1 f with zero slacks, if it satisfies every constraint.

        For a convex QP such a point is the solution (no constraint active, and
        eps = 0 is optimal since w1 >= 0). It is exact, where OSQP's ADMM
        stops within its tolerance: with the paper's R^PC the Hessian has
        eigenvalues down to 1e-8 (scaled units) in the Q1 - Q2 direction that
        the training (41) never excites, and ADMM's answer in that flat
        direction is off by up to a few % of Q_max. Returns None otherwise.
        """
        n_u = self.control_horizon * self.dims.inputs
        point = np.zeros(len(linear))
        try:
            point[:n_u] = np.linalg.solve(hessian[:n_u, :n_u], -linear[:n_u])
        except np.linalg.LinAlgError:
            return None
        values = constraints @ point
        if not (np.all(np.isfinite(point)) and np.all(values >= lower) and np.all(values <= upper)):
            return None
        return QpSolution(point, "unconstrained", 0, 0.0)

    def make_step(self, weights, outputs_history, inputs_history, reference) -> ControlResult:
        """u_k from X_hat_k, ybar_k, ubar_{k-1} and the reference: z_ref (l,) held over the horizon (eq. 30),
        or one row per predicted output y_k .. y_k+n_p-1, (n_p, l) (preview)."""
        m = self.dims.inputs
        qp = self.build_qp(weights, outputs_history, inputs_history, reference)
        self.last_qp = qp  # (P, q, A, l, u) of this step, for inspection (conditioning, residuals)
        try:
            solution = self.unconstrained_solution(*qp) or self.backend.solve(*qp)
        except QpError as error:
            held = np.asarray(reference, dtype=float)
            held = held[1] if held.ndim == 2 else held  # min-LS aims at y_k+1 only
            result = self._fallback.make_step(weights, outputs_history, inputs_history, held)
            result.fallback_reason = str(error)
            result.status = "fallback"
            return result
        n_u = self.control_horizon * m
        flows = self.lower + self.scale * solution.x[:m]
        flows = np.clip(flows, self.lower, self.upper)  # remove solver round-off at the bounds
        slack = float(np.max(solution.x[n_u:], initial=0.0))
        return ControlResult(flows=flows, law="mpc", status=solution.status, iterations=solution.iterations,
                             solve_time=solution.solve_time, slack=slack)
