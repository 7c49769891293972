"""The message contract, and the parameters the nodes declare from the ROS command line rcl reads."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ddpc_common import contract
from ddpc_common.parameters import ParameterError, ParameterSpec, ros_arguments
from ddpc_controller.controller_node import ControllerNode
from tests.nodes.fake_context import resolved

BIN = Path(sys.executable).parent


def test_encode_decode_round_trip_with_labels_and_header():
    dims, offset, data = contract.encode(contract.WEIGHTS, 7, 35.0, np.arange(12.0).reshape(3, 4))
    assert dims == [("output", 3, 12), ("regressor", 4, 4)] and offset == 2 and data[:2] == [7.0, 35.0]
    message = contract.decode(contract.WEIGHTS, dims, offset, data, (3, 4))
    assert message.sample == 7 and message.time == 35.0
    np.testing.assert_array_equal(message.values, np.arange(12.0).reshape(3, 4))
    with pytest.raises(contract.ContractError, match=r"publisher sends sizes \(2, 3\), this node is configured "
                                                     r"for \(3, 4\)"):  # the receiver's sizes decide
        contract.decode(contract.WEIGHTS, [("output", 2, 6), ("regressor", 3, 3)], 2, [0.0] * 8, (3, 4))


@pytest.mark.parametrize("dims, offset, data, kind", [
    ([("pump", 2, 2)], 2, [0.0, 0.0, 1e-5, 2e-5], "layout"),  # levels topic with pump label
    ([("tank", 3, 3)], 0, [0.0, 0.0, 0.1, 0.1, 0.1], "layout"),
    ([("tank", 2, 2)], 2, [0.0, 0.0, 0.1, 0.1], "shape"),
    ([("tank", 3, 3)], 2, [0.0, 0.0, 0.1, 0.1], "shape"),
    ([("tank", 3, 3)], 2, [0.0, 0.0, 0.1, float("nan"), 0.1], "non_finite"),
    ([("tank", 3, 3)], 2, [0.0, 0.0, 0.1, -0.2, 0.1], "range"),
    ([("tank", 3, 3)], 2, [1.5, 0.0, 0.1, 0.1, 0.1], "sample"),
])
def test_bad_messages_are_rejected_by_kind(dims, offset, data, kind):
    with pytest.raises(contract.ContractError) as caught:
        contract.decode(contract.LEVELS, dims, offset, data, (3,))
    assert caught.value.kind == kind


def test_params_file_in_ros2_format(tmp_path):
    path = tmp_path / "params.yaml"
    path.write_text("/**:\n  ros__parameters:\n    horizon: 7\n/tank1/controller_node:\n"
                    "  ros__parameters:\n    law: minls\n")
    values = resolved(ControllerNode, ["--ros-args", "--params-file", str(path)], "/tank1")
    assert values["horizon"] == 7 and values["law"] == "minls"
    assert resolved(ControllerNode, ["--ros-args", "--params-file", str(path)], "/tank2")["law"] == "mpc"


@pytest.mark.parametrize("name, value, words", [
    ("horizon", 1, ["horizon", "1"]),
    ("law", "pid", ["law", "pid", "minls"]),
    ("rank_tolerance", "abc", ["rank_tolerance", "abc"]),
])
def test_bad_parameters_name_the_value_and_the_range(name, value, words):
    with pytest.raises(ParameterError) as caught:
        resolved(ControllerNode, ros_arguments({name: value}))
    for word in words:
        assert word in str(caught.value)


def test_integer_spec_rejects_fractions_and_bools():
    spec = ParameterSpec("samples", 0, "count", 0, 10)
    assert spec.coerce(3.0) == 3
    for bad in (2.5, True):
        with pytest.raises(ParameterError):
            spec.coerce(bad)


@pytest.mark.parametrize("exe, arg", [("plant_node", "sample_time:=-1.0"), ("estimator_node", "beta:=0.0"),
                                      ("controller_node", "horizon:=1")])
def test_executables_exit_2_on_a_bad_parameter(exe, arg):
    run = subprocess.run([str(BIN / exe), "--ros-args", "-p", arg], capture_output=True, text=True, timeout=60)
    assert run.returncode == 2
    assert arg.split(":=")[0] in run.stderr and "valid" in run.stderr


def test_executables_print_their_parameters_on_help():
    run = subprocess.run([str(BIN / "controller_node"), "--help"], capture_output=True, text=True, timeout=60)
    assert run.returncode == 0
    assert "horizon" in run.stdout and "n_p, prediction horizon" in run.stdout


def test_the_interface_document_shows_the_contract_in_force():
    """docs/interfaces.md's topic table is rendered from contract.py; regenerate with `scripts/ddpc.py docs`."""
    from pathlib import Path

    from ddpc_common import contract_table

    document = (Path(__file__).resolve().parents[2] / "docs" / "interfaces.md").read_text(encoding="utf-8")
    assert contract_table.markdown() in document, "docs/interfaces.md is stale: run scripts/ddpc.py docs"
    assert "| `levels` | plant_node | estimator_node, controller_node | `tank: r` | y_k, r = `outputs` values " \
        "(h1, h2, h3) | m | [0, 10] |" in document


def test_the_parameter_document_is_rendered_from_the_node_specs():
    """docs/parameters.md is the nodes' PARAMETERS; regenerate with `scripts/ddpc.py docs`."""
    from pathlib import Path

    from ddpc_common import parameter_table
    from ddpc_experiment.loop.node_parameters import node_parameter_specs
    from ddpc_experiment.loop.scenario_fields import field_names

    document = (Path(__file__).resolve().parents[2] / "docs" / "parameters.md").read_text(encoding="utf-8")
    assert document == parameter_table.markdown(node_parameter_specs(), field_names()), \
        "docs/parameters.md is stale: run scripts/ddpc.py docs"
    assert "| `sample_time` | `5.0` | a number in [0.001, 3600] | s | Ts, the sampling period | " \
        "`plant.sample_time` |" in document
    assert "| `horizon` | `20` | an integer in [2, 500] | samples | n_p, prediction horizon | " \
        "`controller.horizon` |" in document
    assert "| `samples` | `0` | an integer in [0, 2147483648] |" in document


def test_security_policy_is_generated():
    """security/ddpc.policy.xml is ddpc_common.security_policy's; regenerate with `scripts/ddpc.py docs`."""
    from ddpc_common import security_policy

    document = (Path(__file__).resolve().parents[2] / "security" / "ddpc.policy.xml").read_text(encoding="utf-8")
    assert document == security_policy.policy_xml(), "security/ddpc.policy.xml is stale: run scripts/ddpc.py docs"


def test_security_policy_names_every_nodes_private_services_and_the_tools():
    """Issue 15: the recorder's profile named node 'recorder' while the node is 'ddpc_recorder', so its
    parameter services were refused; ~/get_type_description was missing from every profile."""
    import xml.etree.ElementTree as ElementTree

    from ddpc_common import security_policy

    parser = ElementTree.XMLParser(target=ElementTree.TreeBuilder(insert_comments=True))
    tree = ElementTree.fromstring(security_policy.policy_xml("/tank1"), parser=parser)
    # sros2 takes every child of <enclaves> for an enclave: a comment there fails generate_artifacts
    assert [child.tag for child in tree.find("enclaves")] == ["enclave"] * len(security_policy.ENCLAVES)
    profiles = {(e.get("path"), p.get("node")): p for e in tree.iter("enclave") for p in e.iter("profile")}
    assert set(profiles) >= {("/ddpc/recorder", "ddpc_recorder"), ("/ddpc/recorder", "ddpc_echo"),
                             ("/ddpc/operator", "ddpc_setpoint"), ("/ddpc/controller_node", "controller_node")}
    for profile in profiles.values():
        assert profile.get("ns") == "/tank1"
        services = {s.text for s in profile.iter("service")}
        assert "~/get_type_description" in services and "~/set_parameters" in services
        published = {t.text for group in profile.iter("topics") if group.get("publish") for t in group}
        assert "/rosout" in published  # absolute: a namespaced node still logs to /rosout
    flows_writers = {node for (_, node), p in profiles.items()
                     for group in p.iter("topics") if group.get("publish") for t in group if t.text == "flows"}
    assert flows_writers == {"controller_node"}
    allowed = security_policy.allowed("/ddpc/recorder", "ddpc_recorder", "/tank1")
    assert "/tank1/ddpc_recorder/describe_parameters" in allowed["services"]
    assert "/tank1/levels" in allowed["subscribe"] and not allowed["publish"] & {"/tank1/flows", "/tank1/levels"}


def test_shipped_params_files_are_generated_and_give_the_scenarios_parameters(tmp_path):
    """share/ddpc_experiment/config/*.yaml (issue 19, item 10): regenerate with `scripts/ddpc.py docs`. Each
    node reads from it exactly what `ddpc.py run` passes for the scenario, and a -p after the file wins."""
    from ddpc_experiment.loop.node_parameters import PLANT_NODES, node_parameters
    from ddpc_experiment.loop.params_files import CONFIG, SCENARIOS, SHIPPED, shipped_params_files
    from ddpc_experiment.loop.scenario import plant_model
    from ddpc_experiment.loop.scenario_file import load_scenario
    from ddpc_experiment.stack.container import KINDS

    for name, text in shipped_params_files().items():
        assert (CONFIG / name).read_text(encoding="utf-8") == text, f"config/{name} is stale: run scripts/ddpc.py docs"
        scenario = load_scenario(str(SCENARIOS / SHIPPED[name]))
        expected = node_parameters(scenario)
        executables = {"plant": PLANT_NODES[plant_model(scenario.plant)][1], "estimator": "estimator_node",
                       "controller": "controller_node"}
        for role, executable in executables.items():
            values = resolved(KINDS[executable], ["--ros-args", "--params-file", str(CONFIG / name)], "/tank7")
            assert {k: values[k] for k in expected[role]} == expected[role], (name, role)
        after = resolved(KINDS["estimator_node"], ["--ros-args", "--params-file", str(CONFIG / name), "-p",
                                                   "mode:=realtime"])
        assert after["mode"] == "realtime"


def test_the_previous_releases_flat_controller_parameters_still_work_with_a_warning(capfd):
    """training_*, dither_*, soft_bound_*: mapped onto training.*, dither.* and soft_bounds.legacy.*, each
    warned about; a dotted name set as well wins."""
    from ddpc_controller.controller_parameters import LEGACY_BOUND, settings_from_parameters

    old = {"training_duration": 50.0, "training_signal": "prbs,multisine", "dither_amplitude": [1e-6],
           "soft_bound_output": 2, "soft_bound_upper": 0.3, "soft_bound_weights": [500.0, 20.0],
           "soft_bound_relative_degree": 2}
    new = {"training.duration": 50.0, "training.signals": ["prbs", "multisine"], "dither.amplitudes": [1e-6],
           "soft_bound_names": [LEGACY_BOUND], f"soft_bounds.{LEGACY_BOUND}.output": 2,
           f"soft_bounds.{LEGACY_BOUND}.upper": 0.3, f"soft_bounds.{LEGACY_BOUND}.quadratic_weight": 500.0,
           f"soft_bounds.{LEGACY_BOUND}.linear_weight": 20.0, f"soft_bounds.{LEGACY_BOUND}.relative_degree": 2}
    from_old = resolved(ControllerNode, ros_arguments(old))
    assert from_old == resolved(ControllerNode, ros_arguments(new))
    assert settings_from_parameters(from_old).soft_bounds[0].quadratic_weight == 500.0
    warned = capfd.readouterr().err  # rclpy logs through rcutils, to stderr
    for name in old:
        assert f"parameter '{name}' is deprecated" in warned, name
    both = resolved(ControllerNode, ros_arguments({"training_duration": 50.0, "training.duration": 70.0}))
    assert both["training.duration"] == 70.0
    assert resolved(ControllerNode, ros_arguments({"soft_bound_output": -1}))["soft_bound_names"] == []


def test_a_soft_bound_group_name_must_be_a_parameter_name_token():
    for names, words in ((["h 3"], "valid is a letter"), (["h3", "h3"], "twice")):
        with pytest.raises(ParameterError, match=words):
            resolved(ControllerNode, ros_arguments({"soft_bound_names": names}))


@pytest.mark.parametrize("failure", ["declared", "built"])
def test_a_node_that_fails_on_a_parameter_leaves_no_writer_behind(tmp_path, failure):
    """A node that raised while it was being built kept the writers it had made in the graph until the garbage
    collector took it: writers of no ROS node, which the loops on the same topics saw as intruders."""
    import gc
    import time

    from ddpc_common.ros import init
    from ddpc_estimator.estimator_node import EstimatorNode
    from tests.nodes.stack import fresh_namespace

    init()
    namespace = fresh_namespace()
    (tmp_path / "broken.npz").write_bytes(b"not a checkpoint")
    # rcl refuses the first on its declaration (below its range); the second only once the node has built its
    # topics and reads its checkpoint
    arguments = ["-p", "alpha:=-1.0"] if failure == "declared" else ["-p", f"checkpoint:={tmp_path}/broken.npz"]
    gc.disable()  # what is left must not depend on when the collector runs
    try:
        with pytest.raises(ParameterError):
            EstimatorNode(namespace=namespace, cli_args=["--ros-args", *arguments])
        looker = EstimatorNode(namespace=f"{namespace}_looker")
        try:
            time.sleep(0.5)
            writers = [(topic, len(looker.get_publishers_info_by_topic(f"{namespace}/{topic}")))
                       for topic in ("weights", "estimator/diagnostics")]
            services = [name for name, _ in looker.get_service_names_and_types() if name.startswith(f"{namespace}/")]
            nodes = [name for name, space in looker.get_node_names_and_namespaces() if space == namespace]
            assert (writers, services, nodes) == ([("weights", 0), ("estimator/diagnostics", 0)], [], [])
        finally:
            looker.destroy_node()
    finally:
        gc.enable()
