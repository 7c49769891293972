"""Every argument list and params file the orchestrator and ``ddpc.py fleet`` write, parsed by rcl itself.

A value rcl refuses (``-p events:=``, issue 15) or reads with another type (``-p output_weights:=[]``) would
stop ``ddpc.py run``. Here rcl parses what the orchestrator and the fleet produce for every shipped scenario
(each node's ROS command line, or the fleet's params file), the nodes declare their parameters on it, and the
values must be the ones the orchestrator meant; a ``ros2 param dump`` loads back.
"""

import dataclasses
from pathlib import Path

import pytest
import yaml

from ddpc_common.parameters import declared as declared_specs
from ddpc_common.parameters import ros_arguments
from ddpc_controller.tracking_qp import SoftOutputBound
from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameters
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.loop.scenario import plant_model
from ddpc_experiment.loop.scenario_file import load_scenario
from ddpc_experiment.results.robustness import EVENTS
from ddpc_experiment.stack.container import KINDS
from ddpc_experiment.stack.fleet import namespaces, params_sections
from ddpc_plant.events import events_from_dicts
from tests.nodes.fake_context import resolved

ROOT = Path(__file__).resolve().parents[2]
ALL_EVENTS = [event for items in EVENTS.values() for event in items]


def _scenarios():
    cases = {path.stem: load_scenario(str(path)) for path in sorted((ROOT / "scenarios").glob("*.yaml"))}
    cases["minls"] = scenario_for("minls", 20)
    cases["mpc constrained osqp"] = scenario_for("mpc", 10, True, qp_backend="osqp")
    preview = scenario_for("mpc", 20)
    cases["mpc preview, every event"] = dataclasses.replace(
        preview, events=events_from_dicts(ALL_EVENTS),
        controller=dataclasses.replace(preview.controller, reference_preview=True))
    two = scenario_for("mpc", 20, True)  # parameter groups and string lists
    cases["two soft bounds, prbs and multisine"] = dataclasses.replace(two, controller=dataclasses.replace(
        two.controller, soft_bounds=(*two.controller.soft_bounds, SoftOutputBound(0, lower=0.05, name="h1_low")),
        training=dataclasses.replace(two.controller.training, signals=("prbs", "multisine"))))
    return cases


SCENARIOS = _scenarios()


def _executables(scenario):
    return {"plant": PLANT_NODES[plant_model(scenario.plant)][1], "estimator": "estimator_node",
            "controller": "controller_node"}


def _meant(value):
    return list(value) if isinstance(value, tuple) else value


@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_the_orchestrators_arguments_mean_to_rcl_what_it_meant(case):
    scenario = SCENARIOS[case]
    params = node_parameters(scenario, "lockstep")
    params["estimator"]["checkpoint"] = "/tmp/a checkpoint's path.npz"  # a string rcl must not retype
    for role, executable in _executables(scenario).items():
        on_rcl = resolved(KINDS[executable], ros_arguments(params[role]))
        for name, value in params[role].items():
            assert on_rcl[name] == _meant(value), (case, executable, name)


@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_the_fleets_params_file_means_to_rcl_what_it_meant(case, tmp_path):
    scenario = SCENARIOS[case]
    spaces = namespaces("fleet", 2)
    sections = params_sections([scenario, scenario], spaces, 20.0, {1}, tmp_path)
    path = tmp_path / "fleet_params.yaml"
    path.write_text(yaml.safe_dump(sections), encoding="utf-8")
    for namespace in spaces:
        for executable in _executables(scenario).values():
            on_rcl = resolved(KINDS[executable], ["--ros-args", "--params-file", str(path)], namespace)
            meant = node_parameters(scenario, "realtime", 20.0)
            for name, value in meant[next(r for r, e in _executables(scenario).items() if e == executable)].items():
                if name not in ("wait_for_subscribers", "start_delay", "phase", "checkpoint", "health_period"):
                    assert on_rcl[name] == _meant(value), (case, namespace, executable, name)


@pytest.mark.parametrize("executable", ["controller_node", "estimator_node", "plant_node", "quadruple_tank_node"])
def test_a_parameter_dump_loads_back(tmp_path, executable):
    """Issue 19, item 5: `ros2 param dump` then `--params-file` stopped the controller (`output_weights = None`).
    The dump is written as ros2param writes it (every declared parameter's value under the node's name);
    loaded back it gives the same values, and every list is declared a double array, or a string array for a
    list of names (an empty one included, which rclpy would call a byte array)."""
    from rcl_interfaces.msg import ParameterType

    node = KINDS[executable](namespace="/dump")
    try:
        declared = dict(node.parameters)
        dump = {}
        for spec in declared_specs(node.specs, dict(declared)):  # a soft bound group's too
            value = node.get_parameter(spec.name).value
            dump[spec.name] = list(value) if spec.kind is list else value
            if spec.kind is list:
                array = ParameterType.PARAMETER_STRING_ARRAY if spec.element is str else \
                    ParameterType.PARAMETER_DOUBLE_ARRAY
                assert node.describe_parameter(spec.name).type == array, spec.name
    finally:
        node.destroy_node()
    path = tmp_path / "dump.yaml"
    path.write_text(yaml.safe_dump({f"/dump/{executable}": {"ros__parameters": dump}}), encoding="utf-8")
    assert resolved(KINDS[executable], ["--ros-args", "--params-file", str(path)], "/dump") == declared


def test_the_previous_releases_flat_names_mean_the_same_on_rcl():
    """Deprecated flat names (issue 16, item 2): the node declares the dotted successors with their values."""
    argv = ["--ros-args", "-p", "training_duration:=50.0", "-p", "soft_bound_output:=2", "-p",
            "soft_bound_upper:=0.3", "-p", "training_signal:=prbs", "-p", "dither_amplitude:=[1.0e-6]"]
    on_rcl = resolved(KINDS["controller_node"], argv)
    assert on_rcl["training.duration"] == 50.0 and on_rcl["soft_bounds.legacy.upper"] == 0.3
    assert on_rcl["training.signals"] == ["prbs"] and on_rcl["dither.amplitudes"] == [1e-6]
    assert "training_duration" not in on_rcl
