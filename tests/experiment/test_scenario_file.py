"""Scenario files: the shipped paper scenario, round trips, clear rejections."""

from pathlib import Path

import pytest
import yaml

from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.scenario import Scenario
from ddpc_experiment.loop.scenario_file import (
    load_scenario,
    scenario_from_dict,
    scenario_to_yaml,
)

ROOT = Path(__file__).resolve().parents[2]


def test_shipped_paper_scenario_is_the_default():
    assert load_scenario(str(ROOT / "scenarios" / "paper.yaml")) == Scenario()


def test_round_trip_through_yaml():
    scenario = scenario_from_dict({"controller": {"law": "minls", "soft_bounds": [{"output": 2, "upper": 0.3}]},
                                   "duration": 600.0})
    assert scenario_from_dict(yaml.safe_load(scenario_to_yaml(scenario))) == scenario


@pytest.mark.parametrize("data, words", [
    ({"controler": {}}, ["controler", "valid fields"]),
    ({"controller": {"horizn": 5}}, ["controller.horizn", "horizon"]),
    ({"controller": {"law": "pid"}}, ["law", "pid", "minls"]),
    ({"estimator": {"beta": 0}}, ["estimator.beta", "[1e-300, 1e+12]", "estimator_node beta"]),
    ({"controller": {"flow_max": [1e-4]}}, ["flow_max", "m = 2 values"]),
    ({"initial_levels": [0.7, 0, 0]}, ["initial_levels", "0.6"]),
    ({"network": {"output_lags": 2.5}}, ["network.output_lags", "integer"]),
    ({"controller": {"soft_bounds": {"h3": {"output": 2, "uper": 0.3}}}}, ["controller.soft_bounds.h3.uper"]),
    # the nodes' own ranges, from their parameter specs
    ({"controller": {"horizon": 1}}, ["controller.horizon", "[2, 500]", "controller_node horizon"]),
    ({"training": {"harmonics": 0}}, ["training.harmonics", "controller_node training.harmonics"]),
    ({"plant": {"gamma_1": 2.0}}, ["plant.gamma_1", "[0, 1]", "plant_node gamma_1"]),
    ({"plant": {"model": "quadruple_tank", "operating_point": "p3"}}, ["plant.operating_point", "minimum_phase"]),
])
def test_bad_scenarios_are_rejected_with_the_field_named(data, words):
    with pytest.raises(ScenarioError) as caught:
        scenario_from_dict(data)
    for word in words:
        assert word in str(caught.value)


def test_every_shipped_scenario_loads_and_round_trips():
    from pathlib import Path

    import yaml

    from ddpc_experiment.loop.scenario_file import load_scenario, scenario_from_dict, scenario_to_yaml

    for path in sorted((Path(__file__).resolve().parents[2] / "scenarios").glob("*.yaml")):
        scenario = load_scenario(str(path))
        assert scenario_from_dict(yaml.safe_load(scenario_to_yaml(scenario))) == scenario, path.name


def test_a_plant_field_of_another_model_is_named():
    from ddpc_experiment.loop.scenario_file import scenario_from_dict

    with pytest.raises(ScenarioError, match=r"plant.gamma_1'\] for plant.model quadruple_tank"):
        scenario_from_dict({"plant": {"model": "quadruple_tank", "gamma_1": 0.3}})
    with pytest.raises(ScenarioError, match="plant.model' = 'five_tank' is invalid"):
        scenario_from_dict({"plant": {"model": "five_tank"}})


@pytest.mark.parametrize("name", ["paper.yaml", "quadruple_tank_mp.yaml", "quadruple_tank_nmp.yaml"])
def test_the_node_parameters_of_a_scenario_build_the_same_controller(name):
    """Scenario -> node parameters -> the node's own validation and settings: the same controller as in process."""
    import dataclasses

    import numpy as np

    from ddpc_common.parameters import ros_arguments
    from ddpc_controller.controller_parameters import settings_from_parameters
    from ddpc_experiment.loop.closed_loop import controller_settings_for
    from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameters
    from ddpc_experiment.loop.scenario import plant_model
    from ddpc_experiment.stack.container import KINDS
    from tests.nodes.fake_context import resolved as resolved_by

    scenario = load_scenario(str(ROOT / "scenarios" / name))
    scenario = dataclasses.replace(scenario, controller=dataclasses.replace(
        scenario.controller, training=dataclasses.replace(scenario.controller.training, signals=("prbs", "multisine")),
        dither=dataclasses.replace(scenario.controller.dither, amplitudes=(1e-6, 2e-6)), input_weights=(0.5, 0.25),
        reference_preview=True))
    parameters = node_parameters(scenario)
    resolved = {role: resolved_by(KINDS[executable], ros_arguments(parameters[role]))
                for role, executable in (("plant", PLANT_NODES[plant_model(scenario.plant)][1]),
                                         ("estimator", "estimator_node"),
                                         ("controller", "controller_node"))}
    from_nodes = settings_from_parameters(resolved["controller"])
    in_process = controller_settings_for(scenario)
    assert dataclasses.replace(from_nodes, references=in_process.references) == in_process
    for time in np.arange(0.0, scenario.samples * scenario.sample_time, 2.5):
        assert [p(time) for p in from_nodes.references] == [p(time) for p in in_process.references]
    assert resolved["plant"]["sample_time"] == resolved["controller"]["sample_time"] == scenario.sample_time


@pytest.mark.parametrize("name", ["paper.yaml", "quadruple_tank_mp.yaml", "quadruple_tank_nmp.yaml"])
def test_the_node_parameters_of_a_scenario_build_the_same_plant(name):
    """Issue 16: `plant.gravity` reached the in-process plant but not the plant node (9.81 there). Every plant
    field, each set to a value of its own, reaches the node's plant."""
    import dataclasses

    from ddpc_common.parameters import ros_arguments
    from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameters
    from ddpc_experiment.loop.scenario import plant_model
    from ddpc_experiment.stack.in_process import PLANTS
    from tests.nodes.fake_context import resolved

    scenario = load_scenario(str(ROOT / "scenarios" / name))
    changed = {}
    for item in dataclasses.fields(scenario.plant):
        value = getattr(scenario.plant, item.name)
        if isinstance(value, float) and item.name != "sample_time":
            changed[item.name] = value * 0.9
    scenario = dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant, **changed))
    executable = PLANT_NODES[plant_model(scenario.plant)][1]
    node_class = PLANTS[plant_model(scenario.plant)]
    assert node_class.default_name == executable
    values = resolved(node_class, ros_arguments(node_parameters(scenario)["plant"]))
    assert changed and node_class.make_plant(values).parameters == scenario.plant

def test_loading_a_scenario_loads_no_node_and_no_middleware():
    """Issue 16, item 5: scenario_from_dict imported the four node modules (inside a function) to check the
    fields; the nodes' parameters now live in middleware-free modules of their packages."""
    import subprocess
    import sys

    code = ("import sys; from ddpc_experiment.loop.scenario_file import load_scenario; "
            f"load_scenario({str(ROOT / 'scenarios' / 'paper.yaml')!r}); "
            "print(sorted(m for m in sys.modules if m.endswith('_node') or m.split('.')[0] in "
            "('rclpy',) or m in ('ddpc_common.node_base', 'ddpc_common.ros')))")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"
