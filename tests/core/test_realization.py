"""State-space realization (19-21) reproduces the one-step prediction (18)."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from ddpc_estimator.network import NetworkDimensions, RegressorHistory, predict
from ddpc_estimator.realization import realize, shift_matrix, state_vector


def test_shift_matrices_hand_worked():
    np.testing.assert_array_equal(shift_matrix(1, 3), [[1, 0, 0], [0, 1, 0]])  # T for r = 1, n_y = 3
    assert shift_matrix(2, 1).shape == (0, 2)  # n_y = 1: T is empty


def test_realization_blocks_hand_worked():
    # r = 1, m = 1, n_y = 2, n_u = 2: xbar = [y_k, y_{k-1}, u_{k-1}, b]
    dims = NetworkDimensions(outputs=1, inputs=1, output_lags=2, input_lags=2)
    weights = np.array([[0.5, 0.2, 0.7, 0.3, 0.1]])  # [a1 a2 | n | b1 | bias]
    model = realize(dims, weights)
    np.testing.assert_array_equal(
        model.state_matrix,
        [[0.5, 0.2, 0.3, 1.0], [1.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 1.0]],
    )
    np.testing.assert_array_equal(model.input_matrix, [[0.7], [0.0], [1.0], [0.0]])
    np.testing.assert_array_equal(model.output_matrix, [[1.0, 0.0, 0.0, 0.0]])


@settings(max_examples=60, deadline=None)
@given(r=st.integers(1, 3), m=st.integers(1, 3), ny=st.integers(1, 4), nu=st.integers(1, 4),
       seed=st.integers(0, 2**16), steps=st.integers(1, 4))
def test_realization_reproduces_prediction(r, m, ny, nu, seed, steps):
    """Iterating (19) equals iterating (18) with the history shifted, for random weights and sizes."""
    dims = NetworkDimensions(r, m, ny, nu)
    rng = np.random.default_rng(seed)
    weights = rng.normal(size=(r, dims.regressor_size))
    history = RegressorHistory(dims)
    for _ in range(max(ny, nu)):
        history.push_output(rng.normal(size=r))
        history.push_input(rng.normal(size=m))
    history.push_output(rng.normal(size=r))
    model = realize(dims, weights)
    x = state_vector(dims, history.outputs, history.inputs, weights)
    for _ in range(steps):
        u = rng.normal(size=m)
        y_next = predict(dims, weights, history.regressor(u))  # (18)
        x = model.state_matrix @ x + model.input_matrix @ u  # (19)
        np.testing.assert_allclose(model.output_matrix @ x, y_next, rtol=1e-9, atol=1e-9)
        history.push_input(u)
        history.push_output(y_next)
        np.testing.assert_allclose(x[: r * ny], history.outputs, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(x[r * ny : r * ny + m * (nu - 1)], history.inputs, rtol=1e-9, atol=1e-9)
