"""The estimator as one sample-by-sample block: levels and flows in, weights out.

At sample k it receives the measurement y_k and the input u_{k-1} that was
applied before it, forms p_{k-1} from its own history (eqs. 5-6), updates the
filter with the pair (p_{k-1}, y_k) (eqs. 9-15) and returns X_hat_k.

Numerical health is checked every sample (a Cholesky factorization of the
26 x 26 Pi, a few microseconds): if the weights or the covariance stop being
finite, P stops being positive definite, or trace(P) exceeds
``max_covariance_trace``, the filter is *reset*: the weights go back to the
last healthy estimate, P to P_0, and the reason is reported and counted.

After a gap in the data (samples missed while a node was down), the history
no longer holds consecutive samples; ``resync`` refills it and the filter
skips updates until n_y and n_u consecutive samples are in again.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .errors import EstimatorParameterError
from .kalman import FastKalmanFilter, FilterSettings, FullKalmanFilter
from .network import NetworkDimensions, RegressorHistory

FILTERS = {"fast": FastKalmanFilter, "full": FullKalmanFilter}


@dataclass
class EstimatorStep:
    weights: np.ndarray  # X_hat_k, (r x n)
    innovation: np.ndarray  # y_k - X_hat_{k-1} p_{k-1}, (r,); zeros when not updated
    covariance_trace: float
    updated: bool  # False at the first sample, while warming up after a gap, and on a reset
    reset_reason: str = ""


def covariance_health(filter_, max_trace: float) -> str:
    """'' if the filter is healthy, else why not: finite weights and covariance, trace(P) <= ``max_trace``,
    and the stored covariance (P, or Pi with P = Pi kron I_r) positive definite."""
    if not np.all(np.isfinite(filter_.x)):
        return "non-finite weights"
    matrix = getattr(filter_, filter_.STORED_COVARIANCE)
    if not np.all(np.isfinite(matrix)):
        return "non-finite covariance"
    trace = filter_.covariance_trace  # trace(P) = r trace(Pi) for the fast filter
    if trace > max_trace:
        return f"covariance trace {trace:.3g} above {max_trace:.3g}"
    try:
        np.linalg.cholesky(matrix)
    except np.linalg.LinAlgError:
        return "covariance not positive definite"
    return ""


class NetworkEstimator:
    """History plus Kalman filter; ``make_step(levels, previous_flows)`` -> :class:`EstimatorStep`."""

    def __init__(self, dims: NetworkDimensions, settings: FilterSettings | None = None, implementation: str = "fast",
                 max_covariance_trace: float = 1e20):
        if implementation not in FILTERS:
            raise ValueError(f"filter implementation {implementation!r} is invalid: valid values are {tuple(FILTERS)}")
        self.dims = dims
        self.filter = FILTERS[implementation](dims, settings)
        self.history = RegressorHistory(dims)
        self.samples = 0
        self.max_covariance_trace = max_covariance_trace
        self.resets = 0
        self.warmup = 0  # samples to go before updates resume after a gap
        self.adapt = True  # the live setting: False freezes the weights (the history still moves)
        self._healthy_weights = self.filter.weights

    def apply_changes(self, changes: dict) -> bool:
        """Live changes (issue 17), the one function the estimator node and the in-process loop both use:
        ``alpha``/``beta`` from the next update on (the weights and P kept), ``adapt`` on or off,
        ``reset_model`` true restarts the model (:meth:`reset_model`). Returns whether it reset."""
        changes = dict(changes)
        self.adapt = changes.pop("adapt", self.adapt)
        reset = changes.pop("reset_model", False)
        if changes:
            self.filter.retune(dataclasses.replace(self.filter.settings, **changes))
        if reset:
            self.reset_model()
        return bool(reset)

    def reset_model(self) -> None:
        """The model back to its initial state: x_0 and P_0 (eq. 9), as at the first sample (the history stays,
        so the next update uses the measured regressor)."""
        self.filter.reset()
        self._healthy_weights = self.filter.weights

    def resync(self, levels, previous_flows) -> None:
        """Take y_k and u_{k-1} into the history after a gap, without updating the filter."""
        if previous_flows is not None:
            self.history.push_input(previous_flows)
        self.history.push_output(np.asarray(levels, dtype=float))
        self.warmup = max(self.dims.output_lags, self.dims.input_lags)
        self.samples += 1

    def state(self) -> dict:
        """Everything needed to resume (checkpoint): arrays by name; the covariance under the name of
        what the filter stores ("pi" for the fast filter, "covariance" for the full one)."""
        field = self.filter.STORED_COVARIANCE
        return {"weights": self.filter.weights, field: getattr(self.filter, field).copy(),
                "outputs": self.history.outputs, "inputs": self.history.inputs,
                "samples": np.array([self.samples]), "resets": np.array([self.resets])}

    def restore(self, state: dict) -> None:
        """Resume from :meth:`state`; a checkpoint of the other filter or other sizes is refused."""
        weights = self.dims.check_weights(state["weights"])
        field = self.filter.STORED_COVARIANCE
        expected = getattr(self.filter, field).shape
        if field not in state:
            other = next((name for name in ("pi", "covariance") if name in state), "no")
            raise EstimatorParameterError(f"checkpoint holds {other!r} covariance, this estimator's "
                                          f"{type(self.filter).__name__} needs {field!r}: use the filter that "
                                          "wrote it or delete the checkpoint")
        matrix = np.asarray(state[field], dtype=float)
        if matrix.shape != expected:
            raise EstimatorParameterError(f"checkpoint covariance has shape {matrix.shape}, this estimator needs "
                                          f"{expected}: it was written for other lags")
        self.filter.reset(weights)
        setattr(self.filter, field, matrix.copy())
        self.history.outputs = np.asarray(state["outputs"], dtype=float).copy()
        self.history.inputs = np.asarray(state["inputs"], dtype=float).copy()
        self.samples = int(state["samples"][0])
        self.resets = int(state["resets"][0])
        self._healthy_weights = self.filter.weights

    def make_step(self, levels, previous_flows=None, adapt: bool = True) -> EstimatorStep:
        """Update with y_k = ``levels`` and u_{k-1} = ``previous_flows`` (None at the first sample).

        ``adapt=False`` keeps the weights (the history still moves): the safe action
        when the inputs can no longer be trusted.
        """
        levels = np.asarray(levels, dtype=float)
        innovation = np.zeros(self.dims.outputs)
        updated = adapt and previous_flows is not None and self.samples > 0 and self.warmup == 0
        reason = ""
        if previous_flows is not None and self.samples > 0:
            if updated:
                regressor = self.history.regressor(previous_flows)  # p_{k-1}
                innovation = self.filter.make_step(regressor, levels)
                reason = covariance_health(self.filter, self.max_covariance_trace)
                if reason:
                    self.filter.reset(self._healthy_weights)
                    self.resets += 1
                    updated = False
                    innovation = np.zeros(self.dims.outputs)
                else:
                    self._healthy_weights = self.filter.weights
            self.history.push_input(previous_flows)
        self.warmup = max(0, self.warmup - 1)
        self.history.push_output(levels)
        self.samples += 1
        return EstimatorStep(self.filter.weights, innovation, self.filter.covariance_trace, updated, reason)
