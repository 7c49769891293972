"""Regressor (eqs. 2, 5, 6), vec (eq. 7) and H = p^T kron I_r (eq. 15)."""

import numpy as np
import pytest

from ddpc_estimator.errors import NetworkShapeError
from ddpc_estimator.network import (
    NetworkDimensions,
    RegressorHistory,
    predict,
    unvec,
    vec,
)


def test_paper_sizes():
    dims = NetworkDimensions(outputs=3, inputs=2, output_lags=5, input_lags=5)
    assert dims.regressor_size == 26  # 3*5 + 2*5 + 1
    assert dims.weight_count == 78


def test_regressor_layout_hand_worked():
    dims = NetworkDimensions(outputs=2, inputs=1, output_lags=2, input_lags=3)
    history = RegressorHistory(dims)
    history.push_output([1.0, 2.0])  # y_0
    history.push_input([10.0])  # u_0
    history.push_output([3.0, 4.0])  # y_1
    history.push_input([20.0])  # u_1
    history.push_output([5.0, 6.0])  # y_2
    # p_2 = [y_2; y_1; u_2; u_1; u_0; 1]
    np.testing.assert_array_equal(history.regressor([30.0]), [5, 6, 3, 4, 30, 20, 10, 1])


def test_vec_is_column_major_and_h_times_x_is_x_times_p():
    weights = np.arange(6.0).reshape(2, 3)
    np.testing.assert_array_equal(vec(weights), [0, 3, 1, 4, 2, 5])
    np.testing.assert_array_equal(unvec(vec(weights), 2), weights)
    p = np.array([1.0, -2.0, 0.5])
    h = np.kron(p[None, :], np.eye(2))  # eq. 15
    np.testing.assert_allclose(h @ vec(weights), weights @ p)


def test_split_and_predict():
    dims = NetworkDimensions(outputs=1, inputs=1, output_lags=1, input_lags=2)
    weights = np.array([[0.9, 0.5, 0.2, 0.1]])  # [A N B b]
    a, n, b, bias = dims.split(weights)
    assert (a.item(), n.item(), b.item(), bias.item()) == (0.9, 0.5, 0.2, 0.1)
    # y_1 = 0.9*2 + 0.5*1 + 0.2*3 + 0.1 (eq. 18)
    assert predict(dims, weights, np.array([2.0, 1.0, 3.0, 1.0])).item() == pytest.approx(3.0)


def test_shape_errors_name_the_expected_shape():
    dims = NetworkDimensions(outputs=3, inputs=2, output_lags=5, input_lags=5)
    with pytest.raises(NetworkShapeError, match=r"\(3, 26\)"):
        dims.check_weights(np.zeros((3, 25)))
    with pytest.raises(NetworkShapeError, match="output_lags"):
        NetworkDimensions(outputs=3, inputs=2, output_lags=0, input_lags=5)
