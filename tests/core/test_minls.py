"""Min-norm least-squares law, eqs. 23-28."""

import numpy as np
import pytest

from ddpc_controller.errors import ControllerParameterError
from ddpc_controller.minls import MinNormLeastSquaresController, min_norm_solution
from ddpc_estimator.network import NetworkDimensions, RegressorHistory, predict

DIMS = NetworkDimensions(outputs=3, inputs=2, output_lags=2, input_lags=2)
SELECT = [[1, 0, 0], [0, 1, 0]]


def _model(seed=3):
    rng = np.random.default_rng(seed)
    weights = rng.normal(scale=0.2, size=(3, DIMS.regressor_size))
    weights[:, DIMS.input_columns] = [[2.0, 0.5], [0.3, 1.5], [0.4, 0.4]]  # L N full rank
    history = RegressorHistory(DIMS)
    history.push_output(rng.normal(size=3))
    history.push_input(rng.normal(size=2))
    history.push_output(rng.normal(size=3))
    return weights, history


def test_exact_on_a_full_rank_model():
    weights, history = _model()
    law = MinNormLeastSquaresController(DIMS, SELECT, lower=-100, upper=100)
    reference = np.array([0.3, -0.2])
    result = law.make_step(weights, history.outputs, history.inputs, reference)
    predicted = predict(DIMS, weights, history.regressor(result.flows))  # (23)
    np.testing.assert_allclose(predicted[:2], reference, atol=1e-12)
    assert result.rank == 2 and result.status == "ok" and not result.saturated


def test_min_norm_solution_of_a_rank_deficient_system():
    # [1 1; 1 1] u = [2; 2]: every u1 + u2 = 2 solves it; the min-norm one is [1, 1] (28)
    u, rank = min_norm_solution(np.array([[1.0, 1.0], [1.0, 1.0]]), np.array([2.0, 2.0]), 1e-9)
    np.testing.assert_allclose(u, [1.0, 1.0])
    assert rank == 1


def test_inconsistent_system_gets_the_least_squares_answer():
    # [1 0; 1 0] u = [1; 3]: LS solution u1 = 2, min norm u2 = 0
    u, rank = min_norm_solution(np.array([[1.0, 0.0], [1.0, 0.0]]), np.array([1.0, 3.0]), 1e-9)
    np.testing.assert_allclose(u, [2.0, 0.0])
    assert rank == 1


def test_rank_deficient_model_is_reported_and_output_clipped():
    weights, history = _model()
    weights[:, DIMS.input_columns] = [[1.0, 1.0], [1.0, 1.0], [0.0, 0.0]]
    law = MinNormLeastSquaresController(DIMS, SELECT, lower=0.0, upper=1e-4)
    result = law.make_step(weights, history.outputs, history.inputs, np.array([5.0, 5.0]))
    assert result.status == "rank_deficient" and result.rank == 1
    assert result.saturated and np.all(result.flows <= 1e-4) and np.all(result.flows >= 0)


def test_bad_settings_are_named():
    with pytest.raises(ControllerParameterError, match="selection"):
        MinNormLeastSquaresController(DIMS, [[1, 0]], lower=0, upper=1)
    with pytest.raises(ControllerParameterError, match="lower < upper"):
        MinNormLeastSquaresController(DIMS, SELECT, lower=1, upper=0)
