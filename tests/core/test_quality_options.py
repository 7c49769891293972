"""The issue-23 options of the MPC's QP (tracking_qp.py) on hand-worked cases: the move penalty and the
steady-state error weight; and the paper's QP unchanged without them."""

from types import SimpleNamespace

import numpy as np
import pytest

from ddpc_controller.errors import ControllerParameterError
from ddpc_controller.predictive import PredictiveController
from ddpc_controller.qp import BACKENDS
from ddpc_controller.tracking_qp import TrackingQp
from ddpc_estimator.network import NetworkDimensions
from ddpc_estimator.realization import realize, state_vector

# y_k+1 = 0.5 y_k + u_k (x = [y]); inputs in [0, 2], so u = 2 v
FIRST_ORDER = SimpleNamespace(state_matrix=np.array([[0.5]]), input_matrix=np.eye(1), output_matrix=np.eye(1))


def test_move_penalty_by_hand():
    """n_p = 2, n_c = 1, y_k = 0.2, z_ref = 1, R^PC = 0.25, W = 3, u_k-1 = 1 (v_-1 = 0.5):
    cost 1/2 (0.1 + 2 v - 1)^2 + 1/2 0.25 (2 v)^2 + 1/2 3 (v - 0.5)^2 (+ the free e_k^2):
    P = 4 + 1 + 3 = 8, q = 2 (-0.9) - 3 * 0.5 = -3.3, v* = 0.4125."""
    problem = TrackingQp(2, 1, [[1.0]], [0.0], [2.0], np.eye(1), 0.25 * np.eye(1), move_weight=3.0 * np.eye(1))
    qp = problem.update(FIRST_ORDER, np.array([0.2]), np.array([1.0]), previous_input=np.array([1.0]))
    assert qp.hessian[0, 0] == pytest.approx(8.0, rel=1e-12)
    assert qp.linear[0] == pytest.approx(-3.3, rel=1e-12)
    assert problem.unconstrained_point(qp)[0] == pytest.approx(0.4125, rel=1e-12)
    plain = TrackingQp(2, 1, [[1.0]], [0.0], [2.0], np.eye(1), 0.25 * np.eye(1)).update(
        FIRST_ORDER, np.array([0.2]), np.array([1.0]))
    assert (plain.hessian[0, 0], plain.linear[0]) == pytest.approx((5.0, -1.8), rel=1e-12)  # the paper's (32)
    with pytest.raises(ControllerParameterError, match="u_k-1"):
        problem.update(FIRST_ORDER, np.array([0.2]), np.array([1.0]))


def _cost_by_simulation(v, y0, reference, previous, lower, span, input_weight, move_weight, horizon):
    """The cost written out sample by sample: the model stepped with the blocked moves, every term by name."""
    m = len(lower)
    moves = v.reshape(-1, m)
    u = lower + span * moves
    cost, y = 0.5 * np.sum((y0 - reference) ** 2), y0.copy()
    for i in range(1, horizon):
        y = 0.5 * y + u[min(i - 1, len(u) - 1)].sum()
        cost += 0.5 * np.sum((y - reference) ** 2)
    cost += 0.5 * np.sum(u * (u @ input_weight))
    previous_v = (previous - lower) / span
    for j in range(len(moves)):
        dv = moves[j] - (previous_v if j == 0 else moves[j - 1])
        cost += 0.5 * dv @ move_weight @ dv
    return cost


def test_move_penalty_is_the_cost_written_out():
    """Two inputs, n_p = 5, n_c = 3: at random points 1/2 z^T P z + q^T z differs from the simulated cost by one
    constant (a wrong difference matrix, u_k-1 or scaling breaks it)."""
    model = SimpleNamespace(state_matrix=np.array([[0.5]]), input_matrix=np.ones((1, 2)), output_matrix=np.eye(1))
    lower, upper = np.array([0.1, -1.0]), np.array([0.6, 3.0])
    weight = np.array([[2.0, 0.3], [0.3, 1.0]])
    input_weight = np.diag([0.1, 0.2])
    problem = TrackingQp(5, 3, [[1.0]], lower, upper, np.eye(1), input_weight, move_weight=weight)
    previous = np.array([0.4, 2.0])
    qp = problem.update(model, np.array([0.3]), np.array([1.2]), previous_input=previous)
    rng = np.random.default_rng(3)
    gaps = []
    for _ in range(5):
        z = rng.uniform(-1, 2, problem.size)
        quadratic = 0.5 * z @ qp.hessian @ z + qp.linear @ z
        gaps.append(_cost_by_simulation(z, np.array([0.3]), 1.2, previous, lower, upper - lower, input_weight,
                                        weight, 5) - quadratic)
    np.testing.assert_allclose(gaps, gaps[0], rtol=0, atol=1e-10)


def test_steady_state_of_a_realized_network_by_hand():
    """y_k+1 = 0.5 y_k + 0.2 y_k-1 + 0.3 u_k + 0.1 u_k-1 + 0.05 (X = [A N B b] of eq. 5, realized by (19)):
    at rest y = 0.7 y + 0.4 u + 0.05, so y_ss = (0.4 u + 0.05) / 0.3: K = 4/3, y_0 = 1/6."""
    dims = NetworkDimensions(outputs=1, inputs=1, output_lags=2, input_lags=2)
    weights = np.array([[0.5, 0.2, 0.3, 0.1, 0.05]])
    model = realize(dims, weights)
    xbar = state_vector(dims, np.array([0.9, 0.4]), np.array([0.7]), weights)
    problem = TrackingQp(3, 2, [[1.0]], [0.0], [1.0], np.eye(1), np.eye(1), steady_state_weight=1.0,
                         bias_states=1)
    gain, y0 = problem.steady_state(model, xbar)
    assert gain[0, 0] == pytest.approx(4 / 3, rel=1e-12)
    assert y0[0] == pytest.approx(1 / 6, rel=1e-12)


def test_steady_state_weight_by_hand():
    """x = [y; b], y_k+1 = 0.5 y_k + u_k + b, b = 0.1: y_ss = 2 u + 0.2. n_p = 2, n_c = 1, inputs in [0, 2]
    (u = 2 v), z_ref = 1, w_s = 2, Q^PC = 1: e_ss = 4 v - 0.8 adds P += 2 * 16 = 32 and q += 2 * 4 * (-0.8) =
    -6.4 to the paper's P = 4 + 4e-6, q = 2 (0.1 + 0.1 - 1)."""
    model = SimpleNamespace(state_matrix=np.array([[0.5, 1.0], [0.0, 1.0]]), input_matrix=np.array([[1.0], [0.0]]),
                            output_matrix=np.array([[1.0, 0.0]]))
    xbar = np.array([0.2, 0.1])
    problem = TrackingQp(2, 1, [[1.0]], [0.0], [2.0], np.eye(1), 1e-6 * np.eye(1), steady_state_weight=2.0,
                         bias_states=1)
    qp = problem.update(model, xbar, np.array([1.0]))
    assert qp.hessian[0, 0] == pytest.approx(4.0 + 4e-6 + 32.0, rel=1e-12)
    assert qp.linear[0] == pytest.approx(2 * (0.2 - 1.0) - 6.4, rel=1e-12)
    assert problem.steady_state_used == 1
    # a pole at 1 (an integrator): no equilibrium, the term is left out
    integrator = SimpleNamespace(state_matrix=np.array([[1.0, 1.0], [0.0, 1.0]]),
                                 input_matrix=np.array([[1.0], [0.0]]), output_matrix=np.array([[1.0, 0.0]]))
    assert problem.steady_state(integrator, xbar) is None
    qp = problem.update(integrator, xbar, np.array([1.0]))
    assert qp.hessian[0, 0] == pytest.approx(4.0 + 4e-6, rel=1e-12)
    assert problem.steady_state_used == 1


def test_both_backends_solve_the_options_with_a_bound_active():
    """The options inside a constrained QP: without a move penalty the unconstrained minimiser lies above the
    input bound, so the backend must solve it (u_k at the bound); with one, u_k stays between u_k-1 = 0.1 and
    the bound. DAQP and OSQP agree on both."""
    dims = NetworkDimensions(outputs=1, inputs=1, output_lags=2, input_lags=2)
    weights = np.array([[0.5, 0.2, 0.3, 0.1, 0.05]])
    history = (np.array([0.2, 0.2]), np.array([0.1]))
    for move in (None, 50.0 * np.eye(1)):
        flows = {}
        for backend in sorted(BACKENDS):
            law = PredictiveController(dims, [[1.0]], [0.0], [0.5], horizon=6, move_weight=move,
                                       steady_state_weight=3.0, backend_factory=BACKENDS[backend])
            flows[backend] = law.make_step(weights, *history, np.array([1.5])).flows[0]
            if move is None:
                assert law.problem.unconstrained_point(law.last_qp) is None  # the bound is active
        assert flows["daqp"] == pytest.approx(flows["osqp"], abs=2e-3)
        if move is None:
            assert flows["daqp"] == pytest.approx(0.5, abs=1e-9)
        else:
            assert 0.1 < flows["daqp"] < 0.5 - 1e-2


def test_the_options_are_checked():
    dims = NetworkDimensions(outputs=1, inputs=1, output_lags=2, input_lags=1)
    with pytest.raises(ControllerParameterError, match="n_u >= 2"):
        PredictiveController(dims, [[1.0]], [0.0], [1.0], 20, move_weight=np.eye(1))
    dims = NetworkDimensions(outputs=1, inputs=1, output_lags=2, input_lags=2)
    with pytest.raises(ControllerParameterError, match="steady_state_weight"):
        PredictiveController(dims, [[1.0]], [0.0], [1.0], 20, steady_state_weight=-1.0)
