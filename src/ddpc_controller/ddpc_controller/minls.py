"""Min-norm least-squares one-step inverse, eqs. 22-28.

From the one-step prediction (23) the input must solve c_k = L N_hat u_k (24)
with c_k = z_ref_{k+1} - L A_hat ybar_k - L B_hat ubar_{k-1} - L b_hat (25).
Among its least-squares solutions (26) the one of minimum norm is taken,
via the SVD L N_hat = U1 Sigma1 V1^T (27):

    u_k* = V1 Sigma1^-1 U1^T c_k                                     (28)

(the paper prints U1 Sigma1^-1 V1^T, which has the wrong shape for l != m;
the pseudo-inverse of Demmel's Proposition 3.3 is V1 Sigma1^-1 U1^T).
Singular values at or below ``rank_tolerance * sigma_max`` count as zero.
The result is then clipped to the input bounds (eq. 40).
"""

from __future__ import annotations

import numpy as np

from ddpc_common.ordered import matmul
from ddpc_estimator.network import NetworkDimensions

from .errors import ControllerParameterError
from .law import ControlResult
from .validation import check_bounds, check_selection


def min_norm_solution(matrix: np.ndarray, rhs: np.ndarray, rank_tolerance: float) -> tuple[np.ndarray, int]:
    """Minimum-norm least-squares solution of matrix u = rhs (eqs. 26-28) and the rank used."""
    left, sigma, right_t = np.linalg.svd(matrix, full_matrices=False)  # (27)
    if sigma.size == 0 or sigma[0] == 0.0:
        return np.zeros(matrix.shape[1]), 0
    rank = int(np.sum(sigma > rank_tolerance * sigma[0]))
    u1, s1, v1 = left[:, :rank], sigma[:rank], right_t[:rank].T
    return matmul(v1, matmul(u1.T, rhs) / s1), rank  # (28)


class MinNormLeastSquaresController:
    """One-step inverse of the network, eq. 28, clipped to [lower, upper]."""

    def __init__(self, dims: NetworkDimensions, selection, lower, upper, rank_tolerance: float = 1e-9):
        self.dims = dims
        self.selection = check_selection(selection, dims.outputs)
        self.lower, self.upper = check_bounds(lower, upper, dims.inputs)
        if not (np.isfinite(rank_tolerance) and 0 <= rank_tolerance < 1):
            raise ControllerParameterError(f"rank_tolerance={rank_tolerance!r} is invalid: valid range is [0, 1)")
        self.rank_tolerance = rank_tolerance

    def make_step(self, weights, outputs_history, inputs_history, reference) -> ControlResult:
        """u_k from X_hat_k, ybar_k, ubar_{k-1} and z_ref_{k+1} (l,)."""
        a_hat, n_hat, b_hat, bias = self.dims.split(weights)
        sel = self.selection
        free = matmul(a_hat, outputs_history) + matmul(b_hat, inputs_history) + bias
        target = np.asarray(reference, dtype=float) - matmul(sel, free)  # c_k (25)
        flows, rank = min_norm_solution(matmul(sel, n_hat), target, self.rank_tolerance)
        clipped = np.clip(flows, self.lower, self.upper)
        status = "ok" if rank == min(sel.shape[0], self.dims.inputs) else "rank_deficient"
        return ControlResult(
            flows=clipped, law="minls", status=status, rank=rank, saturated=bool(np.any(clipped != flows))
        )
