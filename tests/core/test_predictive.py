"""Predictive controller, eqs. 29-32: blocking, prediction, QP against closed forms."""

import numpy as np
import pytest

from ddpc_controller.errors import ControllerParameterError, QpError
from ddpc_controller.predictive import (
    PredictiveController,
    SoftOutputBound,
    blocking_matrix,
    prediction_matrices,
)
from ddpc_controller.qp import DaqpBackend, OsqpBackend
from ddpc_estimator.network import NetworkDimensions, RegressorHistory, predict

DIMS = NetworkDimensions(outputs=3, inputs=2, output_lags=2, input_lags=2)
SELECT = np.array([[1.0, 0, 0], [0, 1.0, 0]])


def test_blocking_matrix_hand_worked():
    # n_p = 4 -> moves u_k, u_k+1, u_k+2; n_c = 2 -> u_k+2 = u_k+1
    np.testing.assert_array_equal(blocking_matrix(4, 2, 1), [[1, 0], [0, 1], [0, 1]])
    np.testing.assert_array_equal(blocking_matrix(3, 2, 2), np.eye(4))  # n_c = n_p - 1: no blocking


def test_prediction_matrices_hand_worked():
    a, b = 0.5, 2.0
    free, forced = prediction_matrices(np.array([[a]]), np.array([[b]]), np.array([[1.0]]), 3)
    np.testing.assert_allclose(free, [[1.0], [a], [a * a]])
    np.testing.assert_allclose(forced, [[0, 0], [b, 0], [a * b, b]])


def _model(seed=5):
    rng = np.random.default_rng(seed)
    weights = rng.normal(scale=0.15, size=(3, DIMS.regressor_size))
    weights[:, DIMS.input_columns] = [[1.0, 0.2], [0.1, 0.8], [0.3, 0.3]]
    history = RegressorHistory(DIMS)
    for _ in range(2):
        history.push_output(rng.normal(scale=0.1, size=3))
        history.push_input(rng.normal(scale=0.1, size=2))
    history.push_output(rng.normal(scale=0.1, size=3))
    return weights, history


def _closed_form_first_move(weights, history, reference, horizon, input_weight):
    """Unconstrained optimum by brute force: errors are affine in the moves, found by rolling (18) forward."""
    moves = horizon - 1

    rows = np.broadcast_to(reference, (horizon, 2))  # held: one row for every predicted output; preview: its own

    def errors(u_stack):
        h = RegressorHistory(DIMS)
        h.outputs, h.inputs = history.outputs.copy(), history.inputs.copy()
        out = [SELECT @ h.outputs[:3] - rows[0]]
        for j in range(moves):
            u = u_stack[2 * j : 2 * j + 2]
            y = predict(DIMS, weights, h.regressor(u))
            h.push_input(u)
            h.push_output(y)
            out.append(SELECT @ y - rows[j + 1])
        return np.concatenate(out)

    base = errors(np.zeros(2 * moves))
    jac = np.column_stack([errors(np.eye(2 * moves)[i]) - base for i in range(2 * moves)])
    hessian = jac.T @ jac + input_weight * np.eye(2 * moves)
    return np.linalg.solve(hessian, -jac.T @ base)[:2]


@pytest.mark.parametrize("horizon", [2, 5, 8])
def test_matches_closed_form_when_no_bound_is_active(horizon):
    weights, history = _model()
    reference = np.array([0.05, -0.03])
    law = PredictiveController(DIMS, SELECT, lower=-100.0, upper=100.0, horizon=horizon,
                               input_weight=0.1 * np.eye(2))
    result = law.make_step(weights, history.outputs, history.inputs, reference)
    expected = _closed_form_first_move(weights, history, reference, horizon, 0.1)
    np.testing.assert_allclose(result.flows, expected, rtol=1e-8, atol=1e-10)
    assert result.law == "mpc"


@pytest.mark.parametrize("horizon", [2, 5, 8])
def test_a_previewed_reference_matches_the_closed_form_with_one_reference_per_predicted_output(horizon):
    weights, history = _model()
    preview = np.column_stack([np.linspace(0.05, 0.2, horizon), np.linspace(-0.03, 0.1, horizon)])
    law = PredictiveController(DIMS, SELECT, lower=-100.0, upper=100.0, horizon=horizon,
                               input_weight=0.1 * np.eye(2))
    result = law.make_step(weights, history.outputs, history.inputs, preview)
    expected = _closed_form_first_move(weights, history, preview, horizon, 0.1)
    np.testing.assert_allclose(result.flows, expected, rtol=1e-8, atol=1e-10)
    held = law.make_step(weights, history.outputs, history.inputs, np.tile(preview[1], (horizon, 1)))
    np.testing.assert_allclose(held.flows, law.make_step(weights, history.outputs, history.inputs,
                                                         preview[1]).flows, rtol=1e-12)  # equal rows: held
    with pytest.raises(ControllerParameterError, match="valid is"):
        law.make_step(weights, history.outputs, history.inputs, np.zeros((horizon + 1, 2)))


def _brute_force_constrained_first_move(weights, history, reference, horizon, input_weight, bound, limit):
    """The soft-bounded, input-bounded problem solved by a general NLP solver (scipy SLSQP) on the outputs
    rolled forward with (18): independent of the controller's QP assembly and of both QP backends."""
    from scipy.optimize import minimize

    moves = horizon - 1

    def rollout(u_stack):
        h = RegressorHistory(DIMS)
        h.outputs, h.inputs = history.outputs.copy(), history.inputs.copy()
        outputs = [h.outputs[:3].copy()]
        for j in range(moves):
            u = u_stack[2 * j : 2 * j + 2]
            y = predict(DIMS, weights, h.regressor(u))
            h.push_input(u)
            h.push_output(y)
            outputs.append(y)
        return np.array(outputs)

    def cost(z):
        u, eps = z[:-1], z[-1]
        errors = rollout(u) @ SELECT.T - reference
        return 0.5 * np.sum(errors**2) + 0.5 * input_weight * np.sum(u**2) + 0.5 * bound.quadratic_weight * eps**2 \
            + bound.linear_weight * eps

    constraints = [{"type": "ineq", "fun": lambda z: bound.upper + z[-1] - rollout(z[:-1])[1:, bound.output]}]
    bounds = [(-limit, limit)] * (2 * moves) + [(0.0, None)]
    result = minimize(cost, np.zeros(2 * moves + 1), method="SLSQP", bounds=bounds, constraints=constraints,
                      options={"ftol": 1e-15, "maxiter": 2000})
    assert result.success, result.message
    return result.x[:2], result.x[-1]


@pytest.mark.parametrize("backend", [OsqpBackend, DaqpBackend])
def test_active_bounds_are_respected_and_each_backend_matches_brute_force(backend):
    weights, history = _model()
    reference = np.array([2.0, -2.0])  # far away: the bounds must bind
    bound = SoftOutputBound(output=2, upper=0.05)
    law = PredictiveController(DIMS, SELECT, lower=-0.5, upper=0.5, horizon=6, input_weight=0.1 * np.eye(2),
                               soft_bounds=(bound,), backend_factory=backend)
    result = law.make_step(weights, history.outputs, history.inputs, reference)
    expected, slack = _brute_force_constrained_first_move(weights, history, reference, 6, 0.1, bound, 0.5)
    assert np.all(result.flows >= -0.5) and np.all(result.flows <= 0.5)
    assert np.any(np.isclose(np.abs(result.flows), 0.5))
    np.testing.assert_allclose(result.flows, expected, atol=1e-5)
    assert result.slack == pytest.approx(slack, abs=1e-6)
    assert result.status == "solved" and result.fallback_reason == ""


def test_weights_that_are_not_symmetric_are_refused():
    with pytest.raises(ControllerParameterError, match="Q\\^PC must be symmetric"):
        PredictiveController(DIMS, SELECT, lower=0, upper=1, horizon=5, output_weight=[[1.0, 0.5], [0.0, 1.0]])
    with pytest.raises(ControllerParameterError, match="R\\^PC must be symmetric"):
        PredictiveController(DIMS, SELECT, lower=0, upper=1, horizon=5, input_weight=[[1.0, -2.0], [0.0, 1.0]])


@pytest.mark.parametrize("tolerance, rank", [(1e-9, 2), (0.25, 1)])
def test_the_min_ls_fallback_uses_the_configured_rank_tolerance(tolerance, rank):
    class Broken:
        exact = False  # the law tries the unconstrained minimiser first

        def __init__(self, *_):
            pass

        def solve(self, *_):
            raise QpError("no solver")

    weights = np.zeros((3, DIMS.regressor_size))
    weights[:2, DIMS.input_columns] = np.diag([1.0, 0.1])  # L N_hat has singular values 1 and 0.1
    history = RegressorHistory(DIMS)
    law = PredictiveController(DIMS, SELECT, lower=-1, upper=1, horizon=5, backend_factory=Broken,
                               soft_bounds=(SoftOutputBound(output=2, upper=-1.0),), rank_tolerance=tolerance)
    result = law.make_step(weights, history.outputs, history.inputs, np.array([0.01, 0.01]))
    assert result.status == "fallback" and result.rank == rank


def test_failing_solver_falls_back_to_min_ls_and_says_why():
    class Broken:
        exact = False  # the law tries the unconstrained minimiser first

        def __init__(self, *_):
            pass

        def solve(self, *_):
            raise QpError("solver exploded")

    weights, history = _model()
    law = PredictiveController(DIMS, SELECT, lower=-0.5, upper=0.5, horizon=4, backend_factory=Broken,
                               soft_bounds=(SoftOutputBound(output=2, upper=0.0),))
    result = law.make_step(weights, history.outputs, history.inputs, np.array([3.0, 3.0]))
    assert result.law == "minls" and result.status == "fallback"
    assert "solver exploded" in result.fallback_reason


def test_invalid_horizons_are_named():
    with pytest.raises(ControllerParameterError, match="control horizon"):
        PredictiveController(DIMS, SELECT, lower=0, upper=1, horizon=5, control_horizon=5)
    with pytest.raises(ControllerParameterError, match="horizon n_p"):
        PredictiveController(DIMS, SELECT, lower=0, upper=1, horizon=1)


@pytest.mark.parametrize("horizon, control_horizon", [(2, 1), (6, 5), (8, 3)])
def test_qp_equals_the_literal_augmented_model_of_eq_30(horizon, control_horizon):
    """build_qp forms (31) from the output prediction; the augmented state of (30) must give the same G and f."""
    from ddpc_estimator.realization import realize, state_vector

    weights, history = _model()
    reference = np.array([0.05, -0.03])
    law = PredictiveController(DIMS, SELECT, lower=-0.5, upper=0.5, horizon=horizon, control_horizon=control_horizon,
                               input_weight=0.1 * np.eye(2))
    hessian, linear, *_ = law.build_qp(weights, history.outputs, history.inputs, reference)
    model = realize(DIMS, weights)
    ns = model.state_size
    aug_a = np.block([[model.state_matrix, np.zeros((ns, 2))], [np.zeros((2, ns)), np.eye(2)]])  # (30)
    aug_n = np.vstack([model.input_matrix, np.zeros((2, 2))])
    error_c = np.hstack([SELECT @ model.output_matrix, -np.eye(2)])
    x_aug = np.concatenate([state_vector(DIMS, history.outputs, history.inputs, weights), reference])
    free = np.vstack([error_c @ np.linalg.matrix_power(aug_a, i) for i in range(horizon)])  # (31)
    forced = np.zeros((2 * horizon, 2 * (horizon - 1)))
    for i in range(1, horizon):
        for j in range(i):
            forced[2 * i:2 * i + 2, 2 * j:2 * j + 2] = error_c @ np.linalg.matrix_power(aug_a, i - 1 - j) @ aug_n
    scale = np.diag(np.full(2 * control_horizon, 1.0))  # upper - lower = 1
    m_blk = blocking_matrix(horizon, control_horizon, 2)
    offset = np.full(2 * control_horizon, -0.5)
    g = (forced @ m_blk @ scale).T @ (forced @ m_blk @ scale) + 0.1 * scale @ scale  # (32)
    f = (forced @ m_blk @ scale).T @ (free @ x_aug + forced @ m_blk @ offset) + 0.1 * scale @ offset
    np.testing.assert_allclose(hessian, g, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(linear, f, rtol=1e-10, atol=1e-12)
