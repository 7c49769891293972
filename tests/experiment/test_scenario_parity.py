"""Every scenario field reaches the node stack (issue 16, item 3).

For each field of the scenario file, a scenario with a value of its own goes through ``node_parameters``
and the nodes' own parsing (``-p`` values, rclpy) and must build the same blocks as the in-process
loop (``closed_loop.build_blocks``): the plant (its parameters, initial levels and events), the
estimator (dimensions, filter settings and implementation) and the controller (every setting, the
references sampled over the run). It would have caught ``plant.gravity`` (issue 16).
"""

import copy
import dataclasses

import numpy as np
import pytest

from ddpc_controller.controller_node import ControllerNode
from ddpc_estimator.estimator_node import EstimatorNode
from ddpc_experiment.loop.closed_loop import build_blocks
from ddpc_experiment.loop.node_parameters import node_parameters
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario import plant_model
from ddpc_experiment.loop.scenario_file import scenario_from_dict, scenario_to_dict
from ddpc_experiment.stack.in_process import PLANTS
from tests.nodes.fake_context import probe

BOUND = "controller.soft_bounds.h3"
# scenario-file path -> a valid value other than the paper's (a path per field of the file)
CHANGES = {
    "plant.tank_area": 0.02, "plant.pipe_area": 4e-5, "plant.max_level": 0.7, "plant.max_flow": 1.2e-4,
    "plant.gamma_1": 0.2, "plant.gamma_2": 0.3, "plant.gamma_3": 0.25, "plant.gamma_10": 0.3, "plant.gravity": 9.5,
    "plant.sample_time": 2.5, "plant.integrator": "rk4", "plant.substeps": 20,
    "initial_levels": [0.01, 0.02, 0.03], "duration": 1000.0,
    "network.output_lags": 3, "network.input_lags": 2,
    "estimator.alpha": 0.02, "estimator.beta": 0.002, "estimator.initial_covariance": 1e9,
    "estimator.initial_weights": "ones", "estimator.filter": "full",
    "training.duration": 50.0, "training.amplitude": 1e-5, "training.offset": 7e-5, "training.period": 60.0,
    "training.inside_duration": True, "training.signals": ["prbs"], "training.phases": [0.0, 1.0],
    "training.seed": 3, "training.hold": 7.0, "training.harmonics": 4,
    "controller.reference_timing": "current", "controller.reference_preview": True,
    "references.profiles": [{"ends": [300.0, 1500.0], "values": [0.1, 0.2]},
                            {"ends": [500.0, 1500.0], "values": [0.25, 0.1]}],
    "controller.law": "minls", "controller.horizon": 15, "controller.control_horizon": 5,
    "controller.qp_backend": "osqp", "controller.rank_tolerance": 1e-8, "controller.flow_min": [1e-6, 2e-6],
    "controller.flow_max": [9e-5, 8e-5], "controller.selection": [[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]],
    "controller.output_weights": [2.0, 3.0], "controller.input_weights": [0.5, 0.25],
    "controller.control_mode": "manual", "controller.manual_flows": [5e-5, 4e-5], "controller.move_max": [2e-6, 3e-6],
    "controller.setpoint_tracking": True, "controller.move_weights": [1e-3, 2e-3], "controller.steady_state_weight": 3.0,
    "controller.dither.amplitudes": [1e-6, 2e-6], "controller.dither.hold": 5.0, "controller.dither.seed": 2,
    f"{BOUND}.output": 1, f"{BOUND}.upper": 0.35, f"{BOUND}.lower": 0.05, f"{BOUND}.quadratic_weight": 500.0,
    f"{BOUND}.linear_weight": 20.0, f"{BOUND}.slack": "shared", f"{BOUND}.scale": 0.05,
    f"{BOUND}.relative_degree": 1, f"{BOUND}.margin": 0.002,
    "events": [{"kind": "leak", "at": 600.0, "tank": 0, "area": 5e-6}],
}


def _set(data: dict, path: str, value) -> None:
    keys = path.split(".")
    node = data
    for key in keys[:-1]:
        node = node[int(key)] if isinstance(node, list) else node.setdefault(key, {})
    node[keys[-1]] = value


def _compare_controllers(node_settings, in_process, scenario):
    references = [p for p in in_process.references]
    assert dataclasses.replace(node_settings, references=in_process.references) == in_process
    for time in np.arange(0.0, scenario.samples * scenario.sample_time, 2.5):
        assert [p(time) for p in node_settings.references] == [p(time) for p in references], time


def test_every_field_of_the_scenario_file_is_changed_here():
    """The list above covers every field the scenario file has (a field added without a case fails)."""
    def leaves(data, prefix=""):
        for key, value in data.items():
            path = f"{prefix}{key}"
            if isinstance(value, dict):
                yield from leaves(value, f"{path}.")
            else:
                yield path
    fields = set(leaves(scenario_to_dict(scenario_for("mpc", 20, True))))
    conventions = {"metrics.samples", "metrics.error_alignment", "plant.model"}  # not node parameters
    assert fields - conventions - {"events", "operations"} <= set(CHANGES), sorted(fields - conventions - set(CHANGES))


@pytest.mark.parametrize("path", sorted(CHANGES))
def test_a_changed_field_builds_the_same_blocks_in_the_nodes(path):
    data = copy.deepcopy(scenario_to_dict(scenario_for("mpc", 20, True)))
    _set(data, path, CHANGES[path])
    scenario = scenario_from_dict(data)
    params = node_parameters(scenario)
    plant_class = PLANTS[plant_model(scenario.plant)]
    plant, _ = probe(plant_class, **params["plant"])
    estimator, _ = probe(EstimatorNode, **params["estimator"])
    controller, _ = probe(ControllerNode, **params["controller"])
    blocks = build_blocks(scenario)
    assert plant.plant.parameters == blocks[0].plant.parameters
    np.testing.assert_array_equal(plant.plant.levels, blocks[0].plant.levels)
    assert plant.events.events == blocks[0].events
    assert estimator.estimator.dims == blocks[1].dims
    assert estimator.estimator.filter.settings == blocks[1].filter.settings
    assert type(estimator.estimator.filter) is type(blocks[1].filter)
    _compare_controllers(controller.controller.settings, blocks[2].settings, scenario)
    assert controller.parameters["samples"] == scenario.samples


QUADRUPLE_CHANGES = {"plant.operating_point": "non_minimum_phase", "plant.tank_areas": [3e-3, 3.3e-3, 2.7e-3, 3.1e-3],
                     "plant.outlet_areas": [7e-6, 6e-6, 7e-6, 6e-6], "plant.max_level": 0.25, "plant.max_flow": 1.1e-4,
                     "plant.gravity": 9.7, "plant.substeps": 20, "plant.sample_time": 2.0,
                     "initial_levels": [0.1, 0.1, 0.05, 0.05]}


def test_every_quadruple_tank_field_is_changed_here():
    from ddpc_quadruple_tank.quadruple_tank import QuadrupleTankParameters

    from ddpc_common.settings import setting_names

    assert {f"plant.{name}" for name in setting_names(QuadrupleTankParameters)} <= set(QUADRUPLE_CHANGES)


@pytest.mark.parametrize("path", sorted(QUADRUPLE_CHANGES))
def test_a_changed_quadruple_tank_field_builds_the_same_plant_in_the_node(path):
    """Issue 16: tank_areas and outlet_areas were scenario fields the quadruple-tank node never got."""
    from pathlib import Path

    from ddpc_experiment.loop.scenario_file import load_scenario

    base = load_scenario(str(Path(__file__).resolve().parents[2] / "scenarios" / "quadruple_tank_mp.yaml"))
    data = copy.deepcopy(scenario_to_dict(base))
    _set(data, path, QUADRUPLE_CHANGES[path])
    scenario = scenario_from_dict(data)
    plant_class = PLANTS[plant_model(scenario.plant)]
    plant, _ = probe(plant_class, **node_parameters(scenario)["plant"])
    blocks = build_blocks(scenario)
    assert plant.plant.parameters == blocks[0].plant.parameters
    np.testing.assert_array_equal(plant.plant.levels, blocks[0].plant.levels)


def test_two_named_soft_bounds_reach_the_node_as_parameter_groups():
    """Issue 16, item 2: soft_bounds.<name>.* groups, so a node has as many bounds as the scenario."""
    data = scenario_to_dict(scenario_for("mpc", 20, True))
    data["controller"]["soft_bounds"]["h1_low"] = {"output": 0, "lower": 0.05, "quadratic_weight": 300.0}
    scenario = scenario_from_dict(data)
    params = node_parameters(scenario)["controller"]
    assert params["soft_bound_names"] == ["h3", "h1_low"] and params["soft_bounds.h1_low.lower"] == 0.05
    controller, _ = probe(ControllerNode, **params)
    assert controller.controller.settings.soft_bounds == scenario.controller.soft_bounds
    assert [b.name for b in controller.controller.settings.soft_bounds] == ["h3", "h1_low"]
    assert controller.controller.settings.soft_bounds[1].has_lower and \
        not controller.controller.settings.soft_bounds[1].has_upper


def test_the_previous_releases_scenario_keys_still_load_with_a_warning(caplog):
    """training.signal, controller.dither.amplitude, references.timing/preview and a list of soft bounds: the
    same scenario as the new keys, each named in a warning."""
    new = scenario_to_dict(scenario_for("mpc", 20, True))
    new["training"]["signals"] = ["prbs"]
    new["controller"].update(reference_timing="current", reference_preview=True)
    new["controller"]["dither"]["amplitudes"] = [1e-6, 1e-6]
    old = copy.deepcopy(new)
    old["training"]["signal"] = old["training"].pop("signals")[0]
    old["controller"]["dither"]["amplitude"] = old["controller"]["dither"].pop("amplitudes")[0]
    old["references"]["timing"] = old["controller"].pop("reference_timing")
    old["references"]["preview"] = old["controller"].pop("reference_preview")
    old["controller"]["soft_bounds"] = [dict(old["controller"]["soft_bounds"]["h3"])]
    with caplog.at_level("WARNING", logger="ddpc.scenario"):
        migrated = scenario_from_dict(old)
    expected = scenario_from_dict(new)
    bound = dataclasses.replace(expected.controller.soft_bounds[0], name="bound")  # a list names its bound so
    assert migrated == dataclasses.replace(expected, controller=dataclasses.replace(expected.controller,
                                                                                    soft_bounds=(bound,)))
    for key in ("training.signal", "controller.dither.amplitude", "references.timing", "references.preview",
                "soft_bounds' as a list"):
        assert key in caplog.text, key
