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
    ({"estimator": {"beta": 0}}, ["beta", "> 0"]),
    ({"controller": {"flow_max": [1e-4]}}, ["controller.flow_max", "2 numbers"]),
    ({"initial_levels": [0.7, 0, 0]}, ["initial_levels", "0.6"]),
    ({"network": {"output_lags": 2.5}}, ["network.output_lags", "integer"]),
    ({"controller": {"soft_bounds": [{"output": 2, "uper": 0.3}]}}, ["soft_bounds[0].uper"]),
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
