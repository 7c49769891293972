"""Scenario events (ddpc_plant/events.py) on hand-worked cases, and the scenario file's events section."""

import math

import numpy as np
import pytest

from ddpc_experiment.errors import ScenarioError
from ddpc_experiment.loop.scenario_file import scenario_from_dict, scenario_to_dict
from ddpc_plant.errors import PlantParameterError
from ddpc_plant.events import PlantEvent, PlantEvents, events_from_dicts, events_from_json
from ddpc_plant.three_tank import ThreeTankParameters, ThreeTankPlant

LEVELS = (0.2, 0.1, 0.15)


def wrapped(*events):
    return PlantEvents(ThreeTankPlant(ThreeTankParameters(), LEVELS), tuple(events))


def test_no_event_is_the_plant_itself():
    plain, events = ThreeTankPlant(ThreeTankParameters(), LEVELS), wrapped()
    for k in range(5):
        plain.make_step([5e-5, 3e-5])
        events.make_step(5.0 * k, [5e-5, 3e-5])
    np.testing.assert_array_equal(events.measure(25.0), plain.levels)


def test_bias_from_its_time_and_noise_from_its_seed():
    events = wrapped(PlantEvent("bias", at=10.0, offset=(0.01, 0.0, -0.02)))
    np.testing.assert_array_equal(events.measure(5.0), LEVELS)
    np.testing.assert_allclose(events.measure(10.0), np.add(LEVELS, [0.01, 0.0, -0.02]))
    noisy = wrapped(PlantEvent("noise", sigma=(0.001, 0.002, 0.0), seed=3))
    draws = np.random.default_rng(3).normal(0.0, 1.0, (2, 3)) * [0.001, 0.002, 0.0]
    np.testing.assert_allclose(noisy.measure(0.0), np.add(LEVELS, draws[0]))
    np.testing.assert_allclose(noisy.measure(5.0), np.add(LEVELS, draws[1]))
    np.testing.assert_array_equal(noisy.plant.levels, LEVELS)  # the state is not touched


def test_a_valve_change_scales_its_coefficient_once_from_its_time():
    events = wrapped(PlantEvent("parameter", at=10.0, name="gamma_1", factor=0.7))
    events.make_step(5.0, [0.0, 0.0])
    assert events.plant.parameters.gamma_1 == 0.22
    events.make_step(10.0, [0.0, 0.0])
    events.make_step(15.0, [0.0, 0.0])
    assert events.plant.parameters.gamma_1 == pytest.approx(0.22 * 0.7, rel=1e-15)


def test_a_leak_drains_its_tank_by_torricelli_after_each_sample():
    events, plain = wrapped(PlantEvent("leak", at=0.0, tank=2, area=1e-5)), ThreeTankPlant(ThreeTankParameters(),
                                                                                             LEVELS)
    plain.make_step([0.0, 0.0])
    events.make_step(0.0, [0.0, 0.0])
    h3 = plain.levels[2]
    expected = h3 - 5.0 * 1e-5 * math.sqrt(2 * 9.81 * h3) / 0.0154
    assert events.plant.levels[2] == pytest.approx(expected, rel=1e-14)
    np.testing.assert_array_equal(events.plant.levels[:2], plain.levels[:2])


def test_a_stuck_actuator_keeps_the_value_it_had_until_it_frees():
    events = wrapped(PlantEvent("stuck", at=5.0, until=15.0, input=1))
    applied = [events.make_step(t, [1e-5 * (k + 1), 2e-5 * (k + 1)]).applied_flows[1]
               for k, t in enumerate((0.0, 5.0, 10.0, 15.0))]
    np.testing.assert_allclose(applied, [2e-5, 4e-5, 4e-5, 8e-5])


@pytest.mark.parametrize("item, message", [
    ({"kind": "flood"}, "kind"), ({"kind": "noise", "sigma": [0.1]}, "3 finite values"),
    ({"kind": "parameter", "name": "colour"}, "valid is one of"), ({"kind": "leak", "tank": 5, "area": 1e-5}, "tank"),
    ({"kind": "stuck", "input": 2}, "input"), ({"kind": "bias", "at": -1.0, "offset": [0, 0, 0]}, "at=-1"),
    ({"kind": "noise", "sigma": [0, 0, 0], "colour": 1}, "unknown keys"),
])
def test_bad_events_are_refused_with_what_is_valid(item, message):
    with pytest.raises(PlantParameterError, match=message):
        wrapped(*events_from_dicts([item]))


def test_the_plant_node_parameter_is_json():
    assert events_from_json("") == ()
    assert events_from_json('[{"kind": "stuck", "at": 800, "input": 0}]') == (PlantEvent("stuck", at=800.0),)
    with pytest.raises(PlantParameterError, match="not valid JSON"):
        events_from_json("[{kind: stuck}]")


def test_the_scenario_file_section_round_trips_and_names_a_bad_field():
    data = {"events": [{"kind": "parameter", "at": 800.0, "name": "gamma_1", "factor": 0.7},
                       {"kind": "stuck", "at": 600.0, "until": None, "input": 1}]}
    scenario = scenario_from_dict(data)
    assert scenario.events[1].until == math.inf
    again = scenario_from_dict(scenario_to_dict(scenario))
    assert again.events == scenario.events
    with pytest.raises(ScenarioError, match=r"events\[0\]"):
        scenario_from_dict({"events": [{"kind": "leak", "tank": 9, "area": 1e-5}]})
