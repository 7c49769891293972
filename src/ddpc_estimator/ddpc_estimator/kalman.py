"""Kalman-filter adaptation of the network weights, eqs. 9-15.

Random-walk model of the weights x = vec(X) (nr,), measurement
y_{k+1} = H_{k+1} x + v with H_{k+1} = p_k^T kron I_r (eq. 15):

    x_{k+1|k} = x_{k|k}                                   (9)
    P_{k+1|k} = P_{k|k} + Q,            Q = alpha I_nr    (10)
    K_{k+1}   = P H^T (H P H^T + R)^-1, R = beta I_r      (12)
    x_{k+1|k+1} = x_{k+1|k} + K (y_{k+1} - H x_{k+1|k})   (11)
    P_{k+1|k+1} = K R K^T + (I - K H) P (I - K H)^T       (13-14, Joseph form)

Two implementations share one interface:

* :class:`FullKalmanFilter` works on the full nr x nr covariance. O((nr)^3)
  per sample; kept as the test oracle.
* :class:`FastKalmanFilter` (the default) uses the structure of the paper's
  case: if P_0 = p0 I and Q = alpha I then P_k = Pi_k kron I_r for all k, since
  H = p^T kron I_r. The gain is K = (Pi p / s) kron I_r with the scalar
  s = p^T Pi p + beta, and the Joseph update becomes
  Pi <- (I - k p^T) Pi (I - k p^T)^T + beta k k^T, k = Pi p / s, on the
  n x n matrix Pi: O(n^2) per sample.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ddpc_common.ordered import matmul
from ddpc_common.settings import setting

from .errors import EstimatorParameterError, NetworkShapeError
from .network import NetworkDimensions, unvec, vec

INITIAL_WEIGHTS = ("unit", "ones", "zeros")


@dataclass(frozen=True)
class FilterSettings:
    """Design variables of the filter (paper: alpha = 0.01, beta = 0.001, P0 = 1e10 I).

    ``initial_weights`` reads the paper's x_0 = I_{nr x 1}:
    ``"unit"`` is MATLAB's eye(nr, 1), the first unit vector (default);
    ``"ones"`` is a vector of ones; ``"zeros"`` is the zero vector.
    """

    alpha: float = setting(0.01, "Q = alpha I, learning rate (eq. 10)", minimum=0.0, maximum=1e12, live=True)
    beta: float = setting(0.001, "R = beta I (eq. 12)", minimum=1e-300, maximum=1e12, live=True)
    initial_covariance: float = setting(1e10, "P_0 = p0 I (eq. 9)", minimum=1e-300, maximum=1e300)
    initial_weights: str = setting("unit", "x_0: unit = eye(nr,1), ones, zeros (eq. 9)", choices=INITIAL_WEIGHTS)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.alpha) and self.alpha >= 0):
            raise EstimatorParameterError(f"alpha={self.alpha!r} is invalid: must be finite and >= 0")
        if not (np.isfinite(self.beta) and self.beta > 0):
            raise EstimatorParameterError(f"beta={self.beta!r} is invalid: must be finite and > 0")
        if not (np.isfinite(self.initial_covariance) and self.initial_covariance > 0):
            raise EstimatorParameterError(
                f"initial_covariance={self.initial_covariance!r} is invalid: must be finite and > 0"
            )
        if self.initial_weights not in INITIAL_WEIGHTS:
            raise EstimatorParameterError(
                f"initial_weights={self.initial_weights!r} is invalid: valid values are {INITIAL_WEIGHTS}"
            )

    def initial_vector(self, dims: NetworkDimensions) -> np.ndarray:
        """x_0 of length nr."""
        x0 = np.zeros(dims.weight_count)
        if self.initial_weights == "unit":
            x0[0] = 1.0
        elif self.initial_weights == "ones":
            x0[:] = 1.0
        return x0


def _check_sample(dims: NetworkDimensions, regressor, output) -> tuple[np.ndarray, np.ndarray]:
    regressor = np.asarray(regressor, dtype=float)
    output = np.asarray(output, dtype=float)
    if regressor.shape != (dims.regressor_size,):
        raise NetworkShapeError(f"regressor has shape {regressor.shape}, expected ({dims.regressor_size},)")
    if output.shape != (dims.outputs,):
        raise NetworkShapeError(f"output has shape {output.shape}, expected ({dims.outputs},)")
    # NaN and Inf survive a sum: one cheap test, the element-wise one only to confirm
    if not math.isfinite(float(regressor.sum() + output.sum())) and not (
            np.isfinite(regressor).all() and np.isfinite(output).all()):
        raise ValueError("regressor and output must be finite (no NaN or Inf)")
    return regressor, output


class _KalmanFilter:
    """What both implementations share: dimensions, settings, and the start of every (re)set."""

    def __init__(self, dims: NetworkDimensions, settings: FilterSettings | None = None):
        self.dims = dims
        self.settings = settings or FilterSettings()
        self.reset()

    def reset(self, weights: np.ndarray | None = None) -> None:
        """Restart from ``weights`` (r, n), or x_0 (eq. 9), with the initial covariance."""
        raise NotImplementedError

    def retune(self, settings: FilterSettings) -> None:
        """New alpha and beta from the next update on, the weights and covariance kept (issue 17);
        P_0 and x_0 only matter at a reset."""
        self.settings = settings
        if hasattr(self, "_process_noise"):
            self._process_noise = settings.alpha * np.eye(self.dims.regressor_size)

    def _start_vector(self, weights: np.ndarray | None) -> np.ndarray:
        """x_0 (nr,): the settings' initial weights, or vec(``weights``) (r x n) to restart from."""
        return self.settings.initial_vector(self.dims) if weights is None else vec(self.dims.check_weights(weights))


class FullKalmanFilter(_KalmanFilter):
    """Eqs. 9-15 on the full covariance P (nr x nr). Test oracle."""

    STORED_COVARIANCE = "covariance"  # the attribute holding what this filter keeps of P (checkpoints)

    def reset(self, weights: np.ndarray | None = None) -> None:
        """Restart from ``weights`` (r, n), or x_0 (eq. 9), with P_0 = initial_covariance I (nr x nr)."""
        nr = self.dims.weight_count
        self.x = self._start_vector(weights)
        self.covariance = self.settings.initial_covariance * np.eye(nr)

    @property
    def weights(self) -> np.ndarray:
        """X_hat (r x n)."""
        return unvec(self.x, self.dims.outputs)

    def make_step(self, regressor, output) -> np.ndarray:
        """Update with the pair (p_k, y_{k+1}); return the innovation y - X p (r,)."""
        regressor, output = _check_sample(self.dims, regressor, output)
        r = self.dims.outputs
        nr = self.dims.weight_count
        s = self.settings
        covariance = self.covariance + s.alpha * np.eye(nr)  # (9), (10)
        h = np.kron(regressor[None, :], np.eye(r))  # (15), r x nr
        innovation = output - h @ self.x
        gain = covariance @ h.T @ np.linalg.inv(h @ covariance @ h.T + s.beta * np.eye(r))  # (12)
        self.x = self.x + gain @ innovation  # (11)
        joseph = np.eye(nr) - gain @ h
        covariance = s.beta * gain @ gain.T + joseph @ covariance @ joseph.T  # (13), (14)
        self.covariance = 0.5 * (covariance + covariance.T)  # keep exactly symmetric
        return innovation

    @property
    def covariance_trace(self) -> float:
        return float(np.trace(self.covariance))


class FastKalmanFilter(_KalmanFilter):
    """Eqs. 9-15 with P = Pi kron I_r, exact when P_0 and Q are multiples of I."""

    STORED_COVARIANCE = "pi"  # Pi (n x n); P itself is never formed

    def reset(self, weights: np.ndarray | None = None) -> None:
        n = self.dims.regressor_size
        self._weights = unvec(self._start_vector(weights), self.dims.outputs).copy()  # X (r x n)
        self.pi = self.settings.initial_covariance * np.eye(n)  # Pi (n x n)
        self._process_noise = self.settings.alpha * np.eye(n)  # Q = alpha I in the Pi form

    @property
    def weights(self) -> np.ndarray:
        return self._weights.copy()

    @property
    def x(self) -> np.ndarray:
        return vec(self._weights)

    @property
    def covariance(self) -> np.ndarray:
        """The full P = Pi kron I_r (nr x nr), for comparison only."""
        return np.kron(self.pi, np.eye(self.dims.outputs))

    @property
    def covariance_trace(self) -> float:
        return float(np.trace(self.pi)) * self.dims.outputs

    def make_step(self, regressor, output) -> np.ndarray:
        """Update with the pair (p_k, y_{k+1}); return the innovation y - X p (r,)."""
        regressor, output = _check_sample(self.dims, regressor, output)
        beta = self.settings.beta
        pi = self.pi + self._process_noise  # (9), (10): P_k+1|k = P_k|k + alpha I
        pi_p = matmul(pi, regressor)
        scale = float(matmul(regressor, pi_p)) + beta  # H P H^T + R = scale I_r
        gain = pi_p / scale  # K = gain kron I_r (12)
        innovation = output - matmul(self._weights, regressor)
        self._weights += innovation[:, None] * gain[None, :]  # (11)
        # Joseph form (13-14): (I - k p^T) Pi (I - k p^T)^T + beta k k^T, Pi symmetric so p^T Pi = (Pi p)^T
        left = pi - gain[:, None] * pi_p[None, :]  # (I - k p^T) Pi
        pi_new = left - (matmul(left, regressor) - beta * gain)[:, None] * gain[None, :]
        pi_new += pi_new.T.copy()
        pi_new *= 0.5  # keep exactly symmetric
        self.pi = pi_new
        return innovation
