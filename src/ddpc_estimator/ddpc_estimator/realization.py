"""State-space realization of the network, eqs. 19-21.

    xbar_{k+1} = Abar xbar_k + Nbar u_k,   xbar_k = [ybar_k; ubar_{k-1}; b_k]
    y_{k+1}    = [I_r 0 ... 0] ybar_{k+1}

with Abar = [[A11, A12, A13], [0, A22, 0], [0, 0, I_r]] and
A11 = [A_hat; T], A12 = [B_hat; 0], A13 = [I_r; 0], A22 = [0; S],
Nbar = [[N_hat; 0]; [I_m; 0]; 0]. T (eq. 20) shifts the output history,
S (eq. 21) the input history. Sizes: xbar has r n_y + m (n_u - 1) + r entries.
For n_y = 1 T is empty; for n_u = 1 there is no input history and for
n_u = 2 S is empty (A22 = 0).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from .network import NetworkDimensions


def shift_matrix(block: int, lags: int) -> np.ndarray:
    """T of eq. 20 (block=r, lags=n_y) or S of eq. 21 (block=m, lags=n_u - 1).

    Shape (block (lags - 1), block lags): [I 0] that drops the oldest block.
    """
    if lags < 1:
        return np.zeros((0, 0))
    return np.eye(block * (lags - 1), block * lags)


@dataclass
class StateSpaceModel:
    """xbar_{k+1} = A xbar_k + N u_k, y_{k+1} = C xbar_{k+1} (eq. 19)."""

    state_matrix: np.ndarray  # Abar, (ns x ns)
    input_matrix: np.ndarray  # Nbar, (ns x m)
    output_matrix: np.ndarray  # [I_r 0 ... 0], (r x ns)

    @property
    def state_size(self) -> int:
        return self.state_matrix.shape[0]


@functools.lru_cache(maxsize=32)
def _template(dims: NetworkDimensions) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The constant blocks of (Abar, Nbar, C) for ``dims``: T, S, the identities; weights go in per sample."""
    r, m = dims.outputs, dims.inputs
    ny_block = r * dims.output_lags
    nu_block = m * (dims.input_lags - 1)
    ns = ny_block + nu_block + r
    state = np.zeros((ns, ns))
    inputs = np.zeros((ns, m))
    state[r:ny_block, :ny_block] = shift_matrix(r, dims.output_lags)  # T (20)
    state[:r, ny_block + nu_block :] = np.eye(r)  # A13: the bias enters y_{k+1}
    if nu_block:
        state[ny_block + m : ny_block + nu_block, ny_block : ny_block + nu_block] = shift_matrix(
            m, dims.input_lags - 1
        )  # A22 = [0; S] (21)
        inputs[ny_block : ny_block + m, :] = np.eye(m)  # Nbar2
    state[ny_block + nu_block :, ny_block + nu_block :] = np.eye(r)  # b_{k+1} = b_k
    output = np.zeros((r, ns))
    output[:, :r] = np.eye(r)
    for array in (state, inputs, output):
        array.setflags(write=False)
    return state, inputs, output


def realize(dims: NetworkDimensions, weights: np.ndarray) -> StateSpaceModel:
    """Build (Abar, Nbar, C) of eq. 19 from X_hat = [A N B b]."""
    a_hat, n_hat, b_hat, _ = dims.split(weights)
    template_state, template_inputs, output = _template(dims)
    r = dims.outputs
    ny_block = r * dims.output_lags
    nu_block = dims.inputs * (dims.input_lags - 1)
    state = template_state.copy()
    inputs = template_inputs.copy()
    state[:r, :ny_block] = a_hat  # A11 first block row
    state[:r, ny_block : ny_block + nu_block] = b_hat  # A12
    inputs[:r, :] = n_hat  # Nbar1
    return StateSpaceModel(state, inputs, output)


def state_vector(dims: NetworkDimensions, outputs_history, inputs_history, weights) -> np.ndarray:
    """xbar_k = [ybar_k; ubar_{k-1}; b_hat_k] (eq. 19)."""
    *_, bias = dims.split(weights)
    return np.concatenate([np.asarray(outputs_history, float), np.asarray(inputs_history, float), bias])
