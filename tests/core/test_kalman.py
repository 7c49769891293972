"""Kalman adaptation of the weights, eqs. 9-15: hand case, fast vs full, recovery."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpc_estimator.errors import EstimatorParameterError
from ddpc_estimator.kalman import FastKalmanFilter, FilterSettings, FullKalmanFilter
from ddpc_estimator.network import NetworkDimensions, RegressorHistory
from ddpc_plant.three_tank import ThreeTankPlant

SMALL = NetworkDimensions(outputs=1, inputs=1, output_lags=1, input_lags=1)  # n = 3


@pytest.mark.parametrize("kind", [FastKalmanFilter, FullKalmanFilter])
def test_one_update_matches_hand_worked_case(kind):
    # P0 = 1 I, alpha = 0.5, beta = 0.25, x0 = 0, p = [1, 2, 1], y = 3
    flt = kind(SMALL, FilterSettings(alpha=0.5, beta=0.25, initial_covariance=1.0, initial_weights="zeros"))
    p = np.array([1.0, 2.0, 1.0])
    innovation = flt.make_step(p, np.array([3.0]))
    c, s = 1.5, 1.5 * 6 + 0.25  # P_{1|0} = c I (10);  H P H^T + R = s (12)
    np.testing.assert_allclose(innovation, [3.0])
    np.testing.assert_allclose(flt.x, 3.0 * c * p / s, rtol=1e-14)  # (11)
    expected_p = c * np.eye(3) - c**2 * np.outer(p, p) / s  # Joseph form (13-14) with the optimal gain
    np.testing.assert_allclose(flt.covariance, expected_p, rtol=1e-12, atol=1e-15)


def _paper_data(steps, seed=0):
    """(p_k, y_{k+1}) pairs from the paper plant under random flows."""
    dims = NetworkDimensions(outputs=3, inputs=2, output_lags=5, input_lags=5)
    rng = np.random.default_rng(seed)
    plant = ThreeTankPlant()
    history = RegressorHistory(dims)
    history.push_output(plant.levels)
    pairs = []
    for _ in range(steps):
        flows = rng.uniform(0.0, 1e-4, size=2)
        p = history.regressor(flows)
        history.push_input(flows)
        y = plant.make_step(flows).levels
        history.push_output(y)
        pairs.append((p, y))
    return dims, pairs


def test_fast_and_full_filters_agree_to_1e9_over_300_steps():
    dims = NetworkDimensions(outputs=3, inputs=2, output_lags=5, input_lags=5)
    cfg = FilterSettings(initial_covariance=100.0)
    fast, full = FastKalmanFilter(dims, cfg), FullKalmanFilter(dims, cfg)
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(300):
        p = np.append(rng.normal(size=dims.regressor_size - 1), 1.0)
        y = rng.normal(size=3)
        fast.make_step(p, y)
        full.make_step(p, y)
        worst = max(worst, np.linalg.norm(fast.x - full.x) / np.linalg.norm(full.x))
    assert worst < 1e-9
    rel_p = np.linalg.norm(fast.covariance - full.covariance) / np.linalg.norm(full.covariance)
    assert rel_p < 1e-9


def _fast_filter_extended_precision(dims, pairs, cfg):
    """The Pi-form update (kalman.py) in numpy.longdouble, as a rounding reference."""
    dt = np.longdouble
    n = dims.regressor_size
    weights = np.zeros((dims.outputs, n), dtype=dt)
    weights.flat[0] = 1.0  # x0 = eye(nr, 1)
    pi = np.eye(n, dtype=dt) * dt(cfg.initial_covariance)
    for p, y in pairs:
        p, y = p.astype(dt), y.astype(dt)
        pi = pi + dt(cfg.alpha) * np.eye(n, dtype=dt)
        gain = pi @ p / (p @ pi @ p + dt(cfg.beta))
        weights = weights + np.outer(y - weights @ p, gain)
        left = pi - np.outer(gain, p @ pi)
        pi = left - np.outer(left @ p, gain) + dt(cfg.beta) * np.outer(gain, gain)
        pi = (pi + pi.T) / 2
    return weights


def test_fast_and_full_filters_on_the_paper_case_agree_to_float64_conditioning():
    """With P0 = 1e10 I and levels ~0.1 m, flows ~1e-4 m^3/s the update is ill-conditioned:
    rounding alone moves the weights by ~1e-8 (fast) and ~3e-7 (full) relative to an
    extended-precision run, so 1e-9 agreement is not a float64 property here."""
    dims, pairs = _paper_data(300)
    cfg = FilterSettings()
    fast, full = FastKalmanFilter(dims, cfg), FullKalmanFilter(dims, cfg)
    worst = 0.0
    for p, y in pairs:
        fast.make_step(p, y)
        full.make_step(p, y)
        worst = max(worst, np.linalg.norm(fast.x - full.x) / np.linalg.norm(full.x))
    reference = _fast_filter_extended_precision(dims, pairs, cfg)

    def error(weights):
        return float(np.linalg.norm(weights.astype(np.longdouble) - reference) / np.linalg.norm(reference))

    assert error(fast.weights) < 1e-7
    assert error(full.weights) < 2e-6
    assert error(fast.weights) < error(full.weights)  # the O(n^2) form is also the more accurate one
    assert worst < 5e-5


@settings(max_examples=25, deadline=None)
@given(
    r=st.integers(1, 3), m=st.integers(1, 2), ny=st.integers(1, 3), nu=st.integers(1, 3),
    alpha=st.floats(0.0, 1.0), beta=st.floats(1e-3, 10.0), seed=st.integers(0, 2**16),
)
def test_fast_equals_full_for_any_sizes(r, m, ny, nu, alpha, beta, seed):
    dims = NetworkDimensions(r, m, ny, nu)
    cfg = FilterSettings(alpha=alpha, beta=beta, initial_covariance=100.0)
    fast, full = FastKalmanFilter(dims, cfg), FullKalmanFilter(dims, cfg)
    rng = np.random.default_rng(seed)
    for _ in range(15):
        p = np.append(rng.normal(size=dims.regressor_size - 1), 1.0)
        y = rng.normal(size=r)
        np.testing.assert_allclose(fast.make_step(p, y), full.make_step(p, y), rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(fast.x, full.x, rtol=1e-8, atol=1e-10)


def test_recovers_true_weights_of_a_linear_arx_system():
    dims = NetworkDimensions(outputs=2, inputs=2, output_lags=2, input_lags=2)
    rng = np.random.default_rng(7)
    truth = rng.normal(scale=0.3, size=(2, dims.regressor_size))
    truth[:, dims.past_output_columns] *= 0.5  # keep the ARX system stable
    history = RegressorHistory(dims)
    history.push_output(np.zeros(2))
    flt = FastKalmanFilter(dims, FilterSettings(alpha=0.0, beta=1e-3, initial_covariance=1e6, initial_weights="zeros"))
    for _ in range(300):
        u = rng.normal(size=2)
        p = history.regressor(u)
        y = truth @ p  # noise-free, as the paper assumes (16)
        flt.make_step(p, y)
        history.push_input(u)
        history.push_output(y)
    np.testing.assert_allclose(flt.weights, truth, atol=1e-6)


@pytest.mark.parametrize(
    "changes, word",
    [({"alpha": -1.0}, "alpha"), ({"beta": 0.0}, "beta"), ({"initial_covariance": float("inf")}, "initial_covariance"),
     ({"initial_weights": "eye"}, "initial_weights")],
)
def test_invalid_settings_are_named(changes, word):
    with pytest.raises(EstimatorParameterError, match=word):
        FilterSettings(**changes)


def test_non_finite_samples_are_rejected():
    flt = FastKalmanFilter(SMALL)
    with pytest.raises(ValueError, match="finite"):
        flt.make_step(np.array([1.0, np.nan, 1.0]), np.array([0.0]))


def test_initial_weights_readings():
    dims = NetworkDimensions(outputs=3, inputs=2, output_lags=5, input_lags=5)
    unit = FilterSettings().initial_vector(dims)
    assert unit[0] == 1.0 and unit[1:].sum() == 0.0  # MATLAB eye(nr, 1)
    assert FilterSettings(initial_weights="ones").initial_vector(dims).sum() == 78
