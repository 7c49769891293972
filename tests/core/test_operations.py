"""Operating the loop (issue 17): modes, bumpless transfer, move limits, live retuning; pure blocks, no DDS."""

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from ddpc_controller.controller import AdaptiveController, ControllerSettings
from ddpc_controller.controller_parameters import apply_parameter_changes
from ddpc_controller.errors import ControllerParameterError
from ddpc_controller.tracking_qp import TrackingQp
from ddpc_estimator.network import NetworkDimensions
from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario_file import load_scenario, scenario_from_dict, scenario_to_dict

ROOT = Path(__file__).resolve().parents[2]
DIMS = NetworkDimensions(3, 2, 1, 1)


def test_move_limit_rows_of_the_qp_by_hand():
    """n_p = 4, n_c = 3, m = 1, bounds [0, 2] (scale 2), move_max 0.5: the first move's box is
    [(u_prev - 0.5) / 2, (u_prev + 0.5) / 2] within [0, 1], the later ones |v_j - v_j-1| <= 0.25."""
    qp = TrackingQp(4, 3, [[1.0]], [0.0], [2.0], np.eye(1), np.eye(1), move_max=[0.5])
    moves = qp._constraints[qp.size:]
    np.testing.assert_array_equal(moves, [[-1.0, 1.0, 0.0], [0.0, -1.0, 1.0]])
    np.testing.assert_allclose(qp._lower[qp.size:], [-0.25, -0.25])
    np.testing.assert_allclose(qp._upper[qp.size:], [0.25, 0.25])

    class Model:  # y_k+1 = y_k + u_k: one state, the integrator
        state_matrix, input_matrix, output_matrix = np.eye(1), np.eye(1), np.eye(1)

    data = qp.update(Model, np.array([0.0]), np.array([1.5]), previous_input=[1.8])
    assert data.lower[0] == pytest.approx(0.65) and data.upper[0] == pytest.approx(1.0)  # (1.8 -+ 0.5) / 2
    data = qp.update(Model, np.array([0.0]), np.array([1.5]), previous_input=[3.0])  # far above the bound: it wins
    assert data.lower[0] == data.upper[0] == 1.0


@pytest.mark.parametrize("law", ["mpc", "minls"])
def test_every_law_move_keeps_the_move_limit_and_off_changes_nothing(law):
    scenario = scenario_for(law, 20)
    limited = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, move_max=(5e-6,)))
    trajectory, metrics = simulate(limited)
    moves = np.abs(np.diff(trajectory.flows, axis=0))[~trajectory.training[1:]]
    assert moves.max() <= 5e-6 * (1 + 1e-12)
    assert metrics.e2 > simulate(scenario)[1].e2  # the limit costs tracking: it acted


def test_manual_holds_then_applies_the_operators_flows_and_hold_freezes_them():
    settings = ControllerSettings(law="minls", training=dataclasses.replace(ControllerSettings().training,
                                                                            duration=0.0))
    controller = AdaptiveController(DIMS, settings)
    weights = np.zeros((3, DIMS.regressor_size))
    weights[:, 3:5] = np.eye(3)[:, :2] * 1e3
    levels = np.array([0.1, 0.1, 0.1])
    auto = controller.make_step(5.0, levels, weights).flows
    controller.retune(apply_parameter_changes(controller.settings, {"control_mode": "manual"}))
    held = controller.make_step(10.0, levels, weights)
    assert held.law == "manual" and np.array_equal(held.flows, auto)  # starts from the last auto flows
    controller.retune(apply_parameter_changes(controller.settings, {"manual_flows": [2e-5, 3e-5]}))
    assert np.array_equal(controller.make_step(15.0, levels, weights).flows, [2e-5, 3e-5])
    controller.retune(apply_parameter_changes(controller.settings, {"control_mode": "hold"}))
    frozen = controller.make_step(20.0, levels * 2, weights)
    assert frozen.law == "hold" and np.array_equal(frozen.flows, [2e-5, 3e-5])
    controller.retune(apply_parameter_changes(controller.settings, {"control_mode": "auto"}))
    assert controller.make_step(25.0, levels, weights).law == "minls"


def test_an_inconsistent_change_is_refused_and_changes_nothing():
    controller = AdaptiveController(DIMS, ControllerSettings())
    before = controller.settings
    for changes, words in (({"flow_max": (0.0, 0.0)}, "flow_min < flow_max"),
                           ({"control_horizon": 30}, "control horizon"),
                           ({"manual_flows": (1.0, 0.0)}, "manual_flows"),
                           ({"control_mode": "banana"}, "control_mode")):
        with pytest.raises(ControllerParameterError, match=words):
            controller.retune(apply_parameter_changes(controller.settings, changes))
        assert controller.settings is before


def test_the_worked_example_returns_to_auto_bumplessly():
    """docs/operations.md: manual at 600 s (setpoint tracking), pump 1 raised at 650 s, auto at 800 s, n_p
    20 -> 40 at 1000 s. The first auto move after manual is no larger than the largest auto move of the 10
    samples before manual; the horizon took effect."""
    scenario = load_scenario(str(ROOT / "scenarios" / "operations.yaml"))
    seen = {}
    trajectory, _ = simulate(scenario, observe=lambda k, controller, result: seen.setdefault(
        k, (result.law, controller.settings.horizon)))
    moves = np.abs(np.diff(trajectory.flows, axis=0)).max(axis=1)  # moves[k - 1] = |u_k - u_k-1|
    manual, auto = 120, 160  # t = 600 s and 800 s
    assert all(seen[k][0] == "manual" for k in range(manual, auto))
    assert np.array_equal(trajectory.flows[manual], trajectory.flows[manual - 1])  # starts from the flows in force
    np.testing.assert_array_equal(trajectory.flows[130], [4e-5, 5.5e-5])
    np.testing.assert_array_equal(trajectory.references[auto], trajectory.levels[auto - 1][:2])  # tracked
    assert moves[auto - 1] <= moves[manual - 11 : manual - 1].max()
    assert seen[199][1] == 20 and seen[200][1] == 40


def test_with_a_move_limit_the_switches_keep_it():
    data = scenario_to_dict(load_scenario(str(ROOT / "scenarios" / "operations.yaml")))
    data["controller"]["move_max"] = [4e-6]
    trajectory, _ = simulate(scenario_from_dict(data))
    moves = np.abs(np.diff(trajectory.flows, axis=0)).max(axis=1)
    assert moves[160 - 1] <= 4e-6 * (1 + 1e-12) and moves[120 - 1] == 0.0  # back to auto, and into manual


@pytest.mark.parametrize("operation, words", [
    ({"at": 10.0, "node": "controller", "set": {"horizon": 1}}, "horizon"),
    ({"at": 10.0, "node": "controller", "set": {"outputs": 4}}, "read-only while the node runs"),
    ({"at": 10.0, "node": "controller", "set": {"control_mode": "banana"}}, "control_mode"),
    ({"at": 10.0, "node": "controller", "set": {"flow_max": [0.0, 0.0]}}, "flow_min < flow_max"),
    ({"at": 10.0, "node": "plant", "set": {"gamma_1": 0.2}}, "valid is one of .'controller', 'estimator'."),
    ({"at": 10.0, "node": "estimator", "set": {"alpha": -1.0}}, "alpha"),
])
def test_a_bad_operation_is_refused_with_its_reason(operation, words):
    with pytest.raises(ScenarioError, match=words):
        scenario_from_dict({"operations": [operation]})


def test_an_estimator_reset_and_freeze_in_a_scenario_act_on_the_model():
    """estimator operations: reset_model restarts from x_0 and P_0 (eq. 9: trace P back to the order of
    p0 nr), adapt false freezes the weights."""
    from ddpc_experiment.loop.closed_loop import build_blocks
    from ddpc_experiment.loop.operations import InProcessOperations

    data = scenario_to_dict(scenario_for("minls", 20))
    data["operations"] = [{"at": 500.0, "node": "estimator", "set": {"reset_model": True}},
                          {"at": 800.0, "node": "estimator", "set": {"adapt": False}}]
    scenario = scenario_from_dict(data)
    plant, estimator, controller = build_blocks(scenario)
    operations = InProcessOperations(scenario.operations)
    steps, previous = [], None
    for k in range(scenario.samples):
        time = k * scenario.sample_time
        measured = plant.measure(time)
        operations.apply(time, estimator, controller)
        steps.append(estimator.make_step(measured, previous, adapt=estimator.adapt))
        previous = controller.make_step(time, measured, steps[-1].weights).flows
        plant.make_step(time, previous)
    p0 = scenario.estimator.initial_covariance * scenario.dims.weight_count
    assert steps[99].covariance_trace < 0.1 * p0 < 0.5 * p0 < steps[100].covariance_trace  # P back near P_0
    assert all(np.array_equal(steps[k].weights, steps[160].weights) for k in range(160, scenario.samples))
    assert not np.array_equal(steps[159].weights, steps[140].weights)  # adapting before the freeze
