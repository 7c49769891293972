"""Every argument list and params file the orchestrator and ``ddpc.py fleet`` write, parsed by rcl itself.

The Cyclone runtime has its own parser of the ROS command line; a value that it accepts and rcl refuses
(``-p events:=``, issue 15) or reads with another type (``-p output_weights:=[]``) broke ``ddpc.py run`` on a
real ROS 2 while every other test passed. Here rcl (``rclpy.init(args=...)``) parses what the orchestrator
and the fleet produce for every shipped scenario, the nodes declare their parameters on it, and the values
must equal what the Cyclone runtime resolves from the same arguments.
"""

import dataclasses
from pathlib import Path

import pytest
import yaml

from .ros2_env import require_rclpy

rclpy = require_rclpy()

from rclpy.node import Node  # noqa: E402

from ddpc_common.parameters import declared as declared_specs  # noqa: E402
from ddpc_common.parameters import documented, parse_ros_arguments, resolve_parameters, ros_arguments  # noqa: E402
from ddpc_common.runtime.rclpy_runtime import RclpyNodeContext  # noqa: E402
from ddpc_controller.tracking_qp import SoftOutputBound  # noqa: E402
from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameter_specs, node_parameters  # noqa: E402
from ddpc_experiment.loop.paper import scenario_for  # noqa: E402
from ddpc_experiment.loop.scenario import plant_model  # noqa: E402
from ddpc_experiment.loop.scenario_file import load_scenario  # noqa: E402
from ddpc_experiment.results.robustness import EVENTS  # noqa: E402
from ddpc_experiment.stack.fleet import namespaces, params_sections  # noqa: E402
from ddpc_plant.events import events_from_dicts  # noqa: E402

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


def _declared_on_rcl(argv: list[str], name: str, namespace: str, specs) -> dict:
    """The node's parameters as rcl parses ``argv`` and rclpy declares them (the node's own code path)."""
    context = rclpy.Context()
    rclpy.init(args=["ddpc", *argv], context=context)
    try:
        node = Node(name, namespace=namespace or None, context=context)
        try:
            return RclpyNodeContext(node, specs).parameters
        finally:
            node.destroy_node()
    finally:
        rclpy.shutdown(context=context)


@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_the_orchestrators_arguments_mean_the_same_to_rcl(case):
    scenario = SCENARIOS[case]
    specs = node_parameter_specs()
    params = node_parameters(scenario, "lockstep")
    params["estimator"]["checkpoint"] = "/tmp/a checkpoint's path.npz"  # a string rcl must not retype
    for role, executable in _executables(scenario).items():
        argv = ros_arguments(params[role])
        on_rcl = _declared_on_rcl(argv, executable, "", specs[executable])
        on_cyclone = resolve_parameters(specs[executable], parse_ros_arguments(argv), f"/{executable}")
        assert on_rcl == on_cyclone, f"{case}, {executable}"
        for name, value in params[role].items():  # and both are the value the orchestrator meant
            assert on_rcl[name] == (list(value) if isinstance(value, tuple) else value), (case, executable, name)


@pytest.mark.parametrize("case", sorted(SCENARIOS))
def test_the_fleets_params_file_means_the_same_to_rcl(case, tmp_path):
    scenario = SCENARIOS[case]
    specs = node_parameter_specs()
    spaces = namespaces("fleet", 2)
    path = tmp_path / "fleet_params.yaml"
    path.write_text(yaml.safe_dump(params_sections([scenario, scenario], spaces, 20.0, {1}, tmp_path)),
                    encoding="utf-8")
    argv = ["--ros-args", "--params-file", str(path)]
    for namespace in spaces:
        for executable in _executables(scenario).values():
            on_rcl = _declared_on_rcl(argv, executable, namespace, specs[executable])
            on_cyclone = resolve_parameters(specs[executable], parse_ros_arguments(argv), f"{namespace}/{executable}")
            assert on_rcl == on_cyclone, f"{case}, {namespace}/{executable}"


PARAMS_FILE = """
/**:
  ros__parameters:
    mode: realtime          # not a controller parameter: ignored by rcl and by the Cyclone runtime
    horizon: 7
    qp_backend: osqp
/**/controller_node:
  ros__parameters:
    law: minls
    horizon: 10
tank1:
  controller_node:
    ros__parameters:
      horizon: 12
      flow_max: [2.0e-4, 2.0e-4]
/tank2/*:
  ros__parameters:
    rank_tolerance: 1.0e-6
"""


@pytest.mark.parametrize("namespace", ["", "/tank1", "/tank2", "/plant/area3"])
@pytest.mark.parametrize("before, after", [
    ([], []), (["-p", "horizon:=30"], []), ([], ["-p", "horizon:=30", "-p", "qp_backend:=daqp"]),
    ([], ["-p", "controller_node:horizon:=5"]), (["-p", "law:=mpc"], ["-p", "law:=mpc"])])
def test_params_file_rules_and_precedence_are_rcls(tmp_path, namespace, before, after):
    """Wildcards (``/**``, ``/**/node``, ``/ns/*``), nested namespaces, undeclared names in a ``/**`` section,
    and where ``-p`` before or after the file wins: the Cyclone runtime resolves what rcl and rclpy do."""
    from ddpc_controller.controller_parameters import PARAMETERS

    path = tmp_path / "params.yaml"
    path.write_text(PARAMS_FILE, encoding="utf-8")
    argv = ["--ros-args", *before, "--params-file", str(path), *after]
    on_rcl = _declared_on_rcl(argv, "controller_node", namespace, PARAMETERS)
    on_cyclone = resolve_parameters(PARAMETERS, parse_ros_arguments(argv), f"{namespace}/controller_node")
    assert on_rcl == on_cyclone


@pytest.mark.parametrize("executable", ["controller_node", "estimator_node", "plant_node", "quadruple_tank_node"])
def test_a_parameter_dump_loads_back_on_both_runtimes(tmp_path, executable):
    """Issue 19, item 5: `ros2 param dump` then `--params-file` stopped the controller (`output_weights = None`).
    The dump is written as ros2param writes it (every declared parameter's value under the node's name);
    loaded back it gives the same values on rclpy and on the Cyclone runtime, and every list is declared
    a double array, or a string array for a list of names (an empty one included, which rclpy would call a
    byte array)."""
    from rcl_interfaces.msg import ParameterType

    specs = node_parameter_specs()[executable]
    context = rclpy.Context()
    rclpy.init(args=["ddpc"], context=context)
    try:
        node = Node(executable, namespace="/dump", context=context)
        declared = RclpyNodeContext(node, specs).parameters
        dump = {}
        for spec in declared_specs(specs, dict(declared)):  # a soft bound group's too
            value = node.get_parameter(spec.name).value
            dump[spec.name] = list(value) if spec.kind is list else value
            if spec.kind is list:
                array = ParameterType.PARAMETER_STRING_ARRAY if spec.element is str else \
                    ParameterType.PARAMETER_DOUBLE_ARRAY
                assert node.describe_parameter(spec.name).type == array, spec.name
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
    path = tmp_path / "dump.yaml"
    path.write_text(yaml.safe_dump({f"/dump/{executable}": {"ros__parameters": dump}}), encoding="utf-8")
    argv = ["--ros-args", "--params-file", str(path)]
    assert _declared_on_rcl(argv, executable, "/dump", specs) == declared
    assert resolve_parameters(specs, parse_ros_arguments(argv), f"/dump/{executable}") == declared


@pytest.mark.parametrize("name", ["paper.yaml", "quadruple_tank_mp.yaml", "quadruple_tank_nmp.yaml"])
def test_the_installed_params_files_mean_the_same_to_rcl(name):
    CONFIG = ROOT / "src" / "ddpc_experiment" / "config"  # noqa: N806 (the files colcon installs)
    specs = node_parameter_specs()
    for executable in ("plant_node", "quadruple_tank_node", "estimator_node", "controller_node"):
        realtime = ["-p", "mode:=realtime"] if any(s.name == "mode" for s in documented(specs[executable])) else []
        argv = ["--ros-args", "--params-file", str(CONFIG / name), *realtime]  # an unknown -p: refused on Cyclone
        on_rcl = _declared_on_rcl(argv, executable, "/tank3", specs[executable])
        assert on_rcl == resolve_parameters(specs[executable], parse_ros_arguments(argv), f"/tank3/{executable}")
        if "mode" in on_rcl:
            assert on_rcl["mode"] == "realtime"


def test_the_previous_releases_flat_names_mean_the_same_on_rcl():
    """Deprecated flat names (issue 16, item 2): rclpy declares the dotted successors with their values."""
    from ddpc_controller.controller_parameters import PARAMETERS

    argv = ["--ros-args", "-p", "training_duration:=50.0", "-p", "soft_bound_output:=2", "-p",
            "soft_bound_upper:=0.3", "-p", "training_signal:=prbs", "-p", "dither_amplitude:=[1.0e-6]"]
    on_rcl = _declared_on_rcl(argv, "controller_node", "", PARAMETERS)
    assert on_rcl == resolve_parameters(PARAMETERS, parse_ros_arguments(argv), "/controller_node")
    assert on_rcl["training.duration"] == 50.0 and on_rcl["soft_bounds.legacy.upper"] == 0.3
    assert on_rcl["training.signals"] == ["prbs"] and on_rcl["dither.amplitudes"] == [1e-6]
    assert "training_duration" not in on_rcl
