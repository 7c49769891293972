"""A million samples on the paper plant under persistent excitation: P stays finite and positive definite."""

import numpy as np
import pytest

from ddpc_estimator.estimator import NetworkEstimator
from ddpc_estimator.kalman import FilterSettings
from ddpc_estimator.network import NetworkDimensions
from ddpc_plant.three_tank import ThreeTankPlant

pytestmark = pytest.mark.slow

SAMPLES = 10**6


def test_million_sample_run_keeps_the_covariance_healthy():
    estimator = NetworkEstimator(NetworkDimensions(3, 2, 5, 5), FilterSettings())
    plant = ThreeTankPlant()
    rng = np.random.default_rng(2026)
    previous = None
    worst_min_eigenvalue = np.inf
    for block in range(SAMPLES // 10**5):
        flows = rng.uniform(0.0, 1e-4, size=(10**5, 2))
        for u in flows:
            step = estimator.make_step(plant.levels, previous)
            plant.make_step(u)
            previous = u
        pi = estimator.filter.pi
        assert np.all(np.isfinite(pi)) and np.array_equal(pi, pi.T)
        worst_min_eigenvalue = min(worst_min_eigenvalue, np.linalg.eigvalsh(pi)[0])
        np.linalg.cholesky(pi)  # positive definite
    assert estimator.resets == 0 and estimator.samples == SAMPLES
    assert worst_min_eigenvalue > 0
    assert np.all(np.isfinite(step.weights)) and step.covariance_trace < 1e8
