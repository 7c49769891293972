"""The QP problem object (tracking_qp.py) on a hand-worked integrator, and the soft bound in closed loop."""

import dataclasses
from types import SimpleNamespace

import numpy as np
import pytest

from ddpc_controller.errors import ControllerParameterError
from ddpc_controller.qp import BACKENDS
from ddpc_controller.tracking_qp import SoftOutputBound, TrackingQp
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.results.ensemble import perturbed, run_members

# y_k+1 = y_k + u_k (one output, one input, x = [y]): y_k+i = y_k + u_k + ... + u_k+i-1
INTEGRATOR = SimpleNamespace(state_matrix=np.eye(1), input_matrix=np.eye(1), output_matrix=np.eye(1))


def integrator_qp(bound: SoftOutputBound, horizon: int = 4, control_horizon: int = 3, upper_input: float = 2.0):
    return TrackingQp(horizon, control_horizon, [[1.0]], [0.0], [upper_input], np.eye(1), np.eye(1) * 1e-6,
                      (bound,))


def test_per_sample_rows_by_hand():
    """n_p = 4, n_c = 3, inputs in [0, 2] (v = u / 2): rows y_k+1..y_k+3 <= 1 - margin, one slack each."""
    bound = SoftOutputBound(0, upper=1.0, quadratic_weight=50.0, linear_weight=3.0, scale=0.5, margin=0.1)
    problem = integrator_qp(bound)
    qp = problem.update(INTEGRATOR, np.array([0.7]), np.array([0.0]))
    n = problem.size
    assert n == 3 + 3  # 3 moves, 3 slacks
    # sign (y_k+i - (1 - 0.1)) - 0.5 s_i <= 0 with y_k+i = 0.7 + 2 (v_0 + ... + v_i-1)
    np.testing.assert_allclose(qp.constraints[n:, :3], [[2, 0, 0], [2, 2, 0], [2, 2, 2]])
    np.testing.assert_allclose(qp.constraints[n:, 3:], -0.5 * np.eye(3))
    np.testing.assert_allclose(qp.upper[n:], [0.9 - 0.7] * 3)
    np.testing.assert_allclose(np.diag(qp.hessian)[3:], [50.0 * 0.25] * 3)  # w2 scale^2
    np.testing.assert_allclose(qp.linear[3:], [3.0 * 0.5] * 3)  # w1 scale
    np.testing.assert_array_equal(qp.constraints[:n], np.eye(n))
    np.testing.assert_allclose(qp.upper[:n], [1, 1, 1, np.inf, np.inf, np.inf])


def test_relative_degree_drops_the_rows_the_inputs_cannot_reach_and_shared_has_one_slack():
    degree2 = integrator_qp(SoftOutputBound(0, upper=1.0, relative_degree=2))
    qp = degree2.update(INTEGRATOR, np.array([0.7]), np.array([0.0]))
    np.testing.assert_allclose(qp.constraints[degree2.size:, :3], [[2, 2, 0], [2, 2, 2]])  # y_k+2, y_k+3
    shared = integrator_qp(SoftOutputBound(0, upper=1.0, slack="shared", scale=0.2))
    qp = shared.update(INTEGRATOR, np.array([0.7]), np.array([0.0]))
    assert shared.size == 4
    np.testing.assert_allclose(qp.constraints[shared.size:, 3], [-0.2] * 3)  # one slack for the three rows
    assert shared.masks[1].sum() == 4 + 3 * 3 + 3  # identity, the input gains, the slack column


@pytest.mark.parametrize("scale", [1.0, 0.25])  # slack units: the violation is in metres whatever the scale
@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_an_unavoidable_violation_is_priced_where_it_happens(backend, scale):
    """y_k+1 = 0.5 y_k + u_k from y_k = 2.4 with u >= 0: y_k+1 >= 1.2 must exceed the bound 1.0.

    The reference 2 pulls every sample up. Per sample, y_k+2 and y_k+3 stay
    at the bound (the reference's pull, 1 per m, is below w1 = 2 per m); with
    one shared slack, eps = 0.2 is paid anyway, so they rise to 1.2 for free.
    Worked by hand: per sample u = (0, 0.4, 0.5), shared u = (0, 0.6, 0.6).
    """
    decay = SimpleNamespace(state_matrix=0.5 * np.eye(1), input_matrix=np.eye(1), output_matrix=np.eye(1))
    moves, violations = {}, {}
    for slack in ("per_sample", "shared"):
        problem = integrator_qp(SoftOutputBound(0, upper=1.0, quadratic_weight=10.0, linear_weight=2.0,
                                                slack=slack, scale=scale), upper_input=1.0)
        qp = problem.update(decay, np.array([2.4]), np.array([2.0]))
        x = BACKENDS[backend](*problem.masks).solve(*qp).x
        moves[slack], violations[slack] = x[:3], problem.violations(x)[0]
    np.testing.assert_allclose(moves["per_sample"], [0.0, 0.4, 0.5], atol=1e-5)
    np.testing.assert_allclose(violations["per_sample"], [0.2, 0.0, 0.0], atol=1e-5)
    np.testing.assert_allclose(moves["shared"], [0.0, 0.6, 0.6], atol=1e-5)
    np.testing.assert_allclose(violations["shared"], [0.2], atol=1e-5)


def test_soft_bound_fields_are_checked():
    for field, value in (("slack", "some"), ("scale", 0.0), ("relative_degree", 0), ("margin", -1.0)):
        with pytest.raises(ControllerParameterError, match=field):
            SoftOutputBound(0, upper=1.0, **{field: value}).check(1)
    with pytest.raises(ControllerParameterError, match="margin"):
        SoftOutputBound(0, upper=1.0, lower=0.9, margin=0.06).check(1)


def _constrained(backend: str, move_weights=None, **bound_changes):
    """The paper's bounded run with ``bound_changes`` to its h3 bound; ``move_weights`` (0,): the paper's QP."""
    scenario = scenario_for("mpc", 20, constrained=True, qp_backend=backend)
    bounds = tuple(dataclasses.replace(b, **bound_changes) for b in scenario.controller.soft_bounds)
    controller = dataclasses.replace(scenario.controller, soft_bounds=bounds)
    if move_weights is not None:
        controller = dataclasses.replace(controller, move_weights=move_weights)
    return dataclasses.replace(scenario, controller=controller)


@pytest.mark.slow
@pytest.mark.parametrize("backend", sorted(BACKENDS))
@pytest.mark.parametrize("training_inside_duration", [False, True])
def test_constrained_paper_run_keeps_h3_below_0_302_with_every_backend(backend, training_inside_duration):
    """h3 <= 0.3 m soft (eq. 44) holds to 2 mm with the exact solver as with OSQP, held reference; Σe²/N within
    25 % of the true-model NMPC's 4.020e-3 (training inside). On 32 ensemble members, DAQP: max h3 at most
    0.3006 m, Σe²/N 4.43e-3 [4.42, 4.87] inside and 4.14e-3 [4.14, 4.57] first; OSQP: 0.2998 m, 4.40e-3
    [4.36, 4.44] and 4.11e-3 [4.07, 4.16] (docs/control-quality.md)."""
    scenario = dataclasses.replace(_constrained(backend), training_inside_duration=training_inside_duration)
    _, metrics = simulate(scenario)
    assert metrics.h3_max <= 0.302, (backend, training_inside_duration, metrics.h3_max)
    assert metrics.e2 < 1.25 * 4.020e-3, (backend, training_inside_duration, metrics.e2)


def _slack_ratio(member):
    """Σe²/N with one shared slack over Σe²/N with one per sample, both with rows from y_k+1 and no back-off (the
    formulation before the per-sample slack) and the paper's QP (no move weight), ensemble member ``member``."""
    runs = [simulate(perturbed(_constrained("daqp", (0.0,), relative_degree=1, margin=0.0, **slack), member))[1].e2
            for slack in ({}, {"slack": "shared"})]
    return runs[1] / runs[0]


@pytest.mark.slow
def test_one_shared_slack_tracks_worse_than_one_per_sample():
    """On every one of 4 ensemble members (measured on 8: 1.21 ... 2.91 times the per-sample Σe²/N)."""
    ratios = run_members(_slack_ratio, 4)
    assert all(ratio > 1.1 for ratio in ratios), ratios
