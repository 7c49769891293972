"""The estimator as one sample-by-sample block: levels and flows in, weights out.

At sample k it receives the measurement y_k and the input u_{k-1} that was
applied before it, forms p_{k-1} from its own history (eqs. 5-6), updates the
filter with the pair (p_{k-1}, y_k) (eqs. 9-15) and returns X_hat_k.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .kalman import FastKalmanFilter, FilterSettings, FullKalmanFilter
from .network import NetworkDimensions, RegressorHistory

FILTERS = {"fast": FastKalmanFilter, "full": FullKalmanFilter}


@dataclass
class EstimatorStep:
    weights: np.ndarray  # X_hat_k, (r x n)
    innovation: np.ndarray  # y_k - X_hat_{k-1} p_{k-1}, (r,); zeros at k = 0
    covariance_trace: float
    updated: bool  # False at the first sample (no regressor yet)


class NetworkEstimator:
    """History plus Kalman filter; ``make_step(levels, previous_flows)`` -> :class:`EstimatorStep`."""

    def __init__(self, dims: NetworkDimensions, settings: FilterSettings | None = None, implementation: str = "fast"):
        if implementation not in FILTERS:
            raise ValueError(f"filter implementation {implementation!r} is invalid: valid values are {tuple(FILTERS)}")
        self.dims = dims
        self.filter = FILTERS[implementation](dims, settings)
        self.history = RegressorHistory(dims)
        self.samples = 0

    def make_step(self, levels, previous_flows=None) -> EstimatorStep:
        """Update with y_k = ``levels`` and u_{k-1} = ``previous_flows`` (None at the first sample)."""
        levels = np.asarray(levels, dtype=float)
        innovation = np.zeros(self.dims.outputs)
        updated = previous_flows is not None and self.samples > 0
        if updated:
            regressor = self.history.regressor(previous_flows)  # p_{k-1}
            innovation = self.filter.make_step(regressor, levels)
            self.history.push_input(previous_flows)
        self.history.push_output(levels)
        self.samples += 1
        return EstimatorStep(self.filter.weights, innovation, self.filter.covariance_trace, updated)
