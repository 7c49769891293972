"""The linear "neural network" of eq. 5: a local ARX model with bias.

    y_{k+1} ~ X_k p_k,   X_k = [A_k  N_k  B_k  b_k]  (r x n),
    p_k = [ybar_k; u_k; ubar_{k-1}; 1]                (n,),  n = r n_y + m n_u + 1

with ybar_k = [y_k; ...; y_{k-n_y+1}] and ubar_{k-1} = [u_{k-1}; ...; u_{k-n_u+1}]
(eqs. 2, 5, 6). The weights are vectorized column-major, x = vec(X) (eq. 7),
so ``x[j * r + i] == X[i, j]`` and ``H_{k+1} x = X p_k`` with H = p^T kron I_r (eq. 15).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ddpc_common.ordered import matmul

from .errors import NetworkShapeError


@dataclass(frozen=True)
class NetworkDimensions:
    """Sizes of the network: r outputs, m inputs, n_y output lags, n_u input lags."""

    outputs: int  # r
    inputs: int  # m
    output_lags: int  # n_y >= 1
    input_lags: int  # n_u >= 1

    def __post_init__(self) -> None:
        for name in ("outputs", "inputs", "output_lags", "input_lags"):
            value = getattr(self, name)
            if not (isinstance(value, (int, np.integer)) and value >= 1):
                raise NetworkShapeError(f"network dimension {name}={value!r} is invalid: integer >= 1")

    @property
    def regressor_size(self) -> int:
        """n = r n_y + m n_u + 1 (text after eq. 6)."""
        return self.outputs * self.output_lags + self.inputs * self.input_lags + 1

    @property
    def weight_count(self) -> int:
        """n r, the length of x = vec(X)."""
        return self.regressor_size * self.outputs

    # Column slices of X = [A N B b] (eq. 5).
    @property
    def past_output_columns(self) -> slice:
        """Columns of A: y_k ... y_{k-n_y+1} (eq. 5)."""
        return slice(0, self.outputs * self.output_lags)

    @property
    def input_columns(self) -> slice:
        """Columns of N: the input u_k being chosen (eq. 5)."""
        start = self.outputs * self.output_lags
        return slice(start, start + self.inputs)

    @property
    def past_input_columns(self) -> slice:
        """Columns of B: u_{k-1} ... u_{k-n_u+1} (eq. 5)."""
        start = self.outputs * self.output_lags + self.inputs
        return slice(start, start + self.inputs * (self.input_lags - 1))

    @property
    def bias_column(self) -> int:
        """Column of b, the bias (eq. 5)."""
        return self.regressor_size - 1

    def split(self, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """X (r x n) -> (A (r x r n_y), N (r x m), B (r x m(n_u-1)), b (r,))."""
        weights = self.check_weights(weights)
        return (
            weights[:, self.past_output_columns],
            weights[:, self.input_columns],
            weights[:, self.past_input_columns],
            weights[:, self.bias_column],
        )

    def check_weights(self, weights) -> np.ndarray:
        """``weights`` as a finite (r, n) array X = [A N B b] (eq. 5), else NetworkShapeError naming the shape."""
        weights = np.asarray(weights, dtype=float)
        shape = (self.outputs, self.regressor_size)
        if weights.shape != shape:
            raise NetworkShapeError(f"weights have shape {weights.shape}, expected X of shape {shape} (r x n)")
        return weights


def vec(matrix: np.ndarray) -> np.ndarray:
    """Column-major vectorization, eq. 7."""
    return np.asarray(matrix, dtype=float).reshape(-1, order="F")


def unvec(vector: np.ndarray, rows: int) -> np.ndarray:
    """Inverse of :func:`vec` for a matrix with ``rows`` rows."""
    vector = np.asarray(vector, dtype=float)
    return vector.reshape(rows, -1, order="F")


class RegressorHistory:
    """Keeps the past outputs and inputs and builds p_k (eqs. 2, 5, 6).

    The history starts at rest (all zeros), matching initial levels and flows
    of zero in the paper's example. ``push_output(y_k)`` must be called before
    ``regressor(u_k)``; ``push_input(u_k)`` then shifts the input history.
    """

    def __init__(self, dims: NetworkDimensions, initial_output=None, initial_input=None):
        self.dims = dims
        y0 = np.zeros(dims.outputs) if initial_output is None else np.asarray(initial_output, float)
        u0 = np.zeros(dims.inputs) if initial_input is None else np.asarray(initial_input, float)
        self.outputs = np.tile(y0, dims.output_lags)  # ybar: [y_k; ...; y_{k-n_y+1}]
        self.inputs = np.tile(u0, dims.input_lags - 1)  # ubar_{k-1}: [u_{k-1}; ...; u_{k-n_u+1}]

    def push_output(self, output) -> None:
        """Shift in the newest measurement y_k (shape (r,))."""
        output = np.asarray(output, dtype=float)
        if output.shape != (self.dims.outputs,):
            raise NetworkShapeError(f"output has shape {output.shape}, expected ({self.dims.outputs},)")
        r = self.dims.outputs
        self.outputs = np.concatenate([output, self.outputs[: len(self.outputs) - r]])

    def push_input(self, flows) -> None:
        """Shift in the input u_k (shape (m,)) that was applied after y_k."""
        flows = np.asarray(flows, dtype=float)
        if flows.shape != (self.dims.inputs,):
            raise NetworkShapeError(f"input has shape {flows.shape}, expected ({self.dims.inputs},)")
        m = self.dims.inputs
        if self.dims.input_lags > 1:
            self.inputs = np.concatenate([flows, self.inputs[: len(self.inputs) - m]])

    def regressor(self, flows) -> np.ndarray:
        """p_k = [ybar_k; u_k; ubar_{k-1}; 1] (eq. 5), shape (n,)."""
        flows = np.asarray(flows, dtype=float)
        if flows.shape != (self.dims.inputs,):
            raise NetworkShapeError(f"input has shape {flows.shape}, expected ({self.dims.inputs},)")
        return np.concatenate([self.outputs, flows, self.inputs, [1.0]])


def predict(dims: NetworkDimensions, weights: np.ndarray, regressor: np.ndarray) -> np.ndarray:
    """One-step-ahead prediction y_hat_{k+1} = X_hat_k p_k (eq. 18), shape (r,)."""
    weights = dims.check_weights(weights)
    regressor = np.asarray(regressor, dtype=float)
    if regressor.shape != (dims.regressor_size,):
        raise NetworkShapeError(f"regressor has shape {regressor.shape}, expected ({dims.regressor_size},)")
    return matmul(weights, regressor)
