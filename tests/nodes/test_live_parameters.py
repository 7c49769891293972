"""Live parameters on the nodes (issue 17): validated as a whole, refused with the reason, applied at the next
sample with an audit line; the worked example through the node stack equals the in-process run."""

import logging
import time
from pathlib import Path

import numpy as np
import pytest
import rclpy

from ddpc_controller.controller_node import ControllerNode
from ddpc_estimator.estimator_node import EstimatorNode
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.scenario_file import load_scenario
from ddpc_experiment.stack.in_process import run_stack_in_process
from tests.nodes.fake_context import probe

from .stack import fresh_namespace

ROOT = Path(__file__).resolve().parents[2]


@pytest.mark.parametrize("changes, words", [
    ({"horizon": 1}, "valid is an integer in [2, 500]"),
    ({"flow_max": [0.0, 0.0]}, "flow_min < flow_max"),
    ({"outputs": 4}, "read-only while the node runs"),
    ({"control_mode": "banana"}, "valid is one of ['auto', 'manual', 'hold']"),
    ({"setpoint_min": 0.5, "setpoint_max": 0.1}, "setpoint_min=0.5 is above setpoint_max=0.1"),
    ({"soft_bounds.h9.upper": 0.2}, "not declared"),
])
def test_a_refused_change_says_why_and_changes_nothing(changes, words, caplog):
    node, ctx = probe(ControllerNode)
    before = (dict(node.parameters), node.controller.settings)
    with caplog.at_level(logging.WARNING, logger="fake"):
        accepted, reason = ctx.set_parameters(changes)
    assert not accepted and words in reason, reason
    assert (dict(node.parameters), node.controller.settings) == before and not node.live.pending
    assert "refused a parameter change by a test" in caplog.text


def test_an_accepted_change_is_applied_at_the_next_sample_and_logged(caplog):
    node, ctx = probe(ControllerNode, **{"training.duration": 0.0})
    accepted, _ = ctx.set_parameters({"horizon": 40, "control_mode": "manual"}, "/operator")
    assert accepted and node.parameters["horizon"] == 40 and node.controller.settings.horizon == 20  # not yet
    with caplog.at_level(logging.INFO, logger="fake"):
        node._apply_changes(3, 15.0)
    assert node.controller.settings.horizon == 40 and node.controller.settings.control_mode == "manual"
    assert "sample 3: /operator set horizon 20 -> 40, control_mode 'auto' -> 'manual'" in caplog.text


def test_the_estimator_freezes_and_retunes_live():
    node, ctx = probe(EstimatorNode)
    assert ctx.set_parameters({"adapt": False, "alpha": 0.02}) == (True, "")
    node._apply_changes(1, 5.0)
    assert node.parameters["adapt"] is False and node.estimator.filter.settings.alpha == 0.02
    assert not ctx.set_parameters({"beta": 0.0})[0]  # beta > 0 (eq. 12): refused


def test_the_worked_example_through_the_node_stack_equals_the_in_process_run():
    """Lockstep over DDS in one process: every flow equal to the in-process run's to 1e-12, so the
    operations took effect at the same samples."""
    scenario = load_scenario(str(ROOT / "scenarios" / "operations.yaml"))
    collector = run_stack_in_process(scenario, fresh_namespace())
    assert collector.complete()
    trajectory, core = simulate(scenario)
    live = collector.trajectory()
    np.testing.assert_allclose(live.flows, trajectory.flows, rtol=1e-12, atol=1e-300)
    metrics = compute_metrics(live, scenario)
    assert metrics.e2 == pytest.approx(core.e2, rel=1e-12) and metrics.u2 == pytest.approx(core.u2, rel=1e-12)


def test_ddpc_param_sets_and_gets_a_running_controllers_live_settings():
    """`ddpc param` (rclpy's parameter client) against a controller_node process: a live setting set and read
    back, a read-only one refused with rclpy's reason, a live one out of its range with the node's."""
    import subprocess
    import sys

    namespace = fresh_namespace()
    node = subprocess.Popen([str(Path(sys.executable).parent / "controller_node"), "--ros-args", "-r",
                             f"__ns:={namespace}"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    cli = [str(Path(sys.executable).parent / "ddpc"), "param"]
    target = f"{namespace}/controller_node"
    try:
        set_run = subprocess.run([*cli, "set", target, "horizon", "40", "--timeout", "20"], capture_output=True,
                                 text=True, timeout=60)
        assert set_run.returncode == 0, set_run.stdout + set_run.stderr
        got = subprocess.run([*cli, "get", target, "horizon", "control_mode"], capture_output=True, text=True,
                             timeout=60)
        assert got.returncode == 0 and "horizon: 40" in got.stdout and "control_mode: 'auto'" in got.stdout, \
            got.stdout + got.stderr
        refused = subprocess.run([*cli, "set", target, "outputs", "4"], capture_output=True, text=True, timeout=60)
        assert refused.returncode == 1 and "read-only parameter: outputs" in refused.stderr, refused.stderr
        invalid = subprocess.run([*cli, "set", target, "control_mode", "banana"], capture_output=True, text=True,
                                 timeout=60)
        assert invalid.returncode == 1 and "valid is one of ['auto', 'manual', 'hold']" in invalid.stderr, \
            invalid.stderr
    finally:
        node.terminate()
        output, _ = node.communicate(timeout=30)
    assert "set horizon 20 -> 40" not in output  # accepted, applied only at a sample, and none came
    assert node.returncode == 0, output


def test_the_runs_recorder_keeps_every_change_and_report_lists_them(tmp_path):
    """The audit trail (issue 17, item 4): the worked example through `ddpc run` (three processes), its bag's
    /parameter_events, and `report` listing each operation where the recorder saw it, with the live figures."""
    import re
    import subprocess
    import sys

    cli = [str(Path(sys.executable).parent / "ddpc")]
    bag = tmp_path / "operated"
    run = subprocess.run([*cli, "run", "--config", str(ROOT / "scenarios" / "operations.yaml"), "--bag", str(bag)],
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    report = subprocess.run([*cli, "report", str(bag)], capture_output=True, text=True, timeout=120)
    assert report.returncode == 0, report.stderr
    lines = [line for line in report.stdout.splitlines() if "parameter change" in line]
    assert len(lines) == 4, report.stdout
    assert re.search(r"t = 600 s \(sample 120\): /controller_node set control_mode = 'manual', "
                     r"setpoint_tracking = True", lines[0])
    assert "horizon = 40" in lines[3] and "sample 200" in lines[3]
    live = re.search(r"Σe²/N = (\S+)", run.stdout).group(1)
    assert re.search(r"Σe²/N = (\S+)", report.stdout).group(1) == live
    assert float(live) == pytest.approx(simulate(load_scenario(str(ROOT / "scenarios" / "operations.yaml")))[1].e2,
                                        rel=1e-6)
    log = (bag / "controller_node.log").read_text(encoding="utf-8")
    assert "sample 200: scenario operations set horizon 20 -> 40" in log


def test_diagnostics_say_the_control_mode_and_warn_out_of_auto():
    from ddpc_common import contract, health

    node, ctx = probe(ControllerNode)
    weights = np.zeros((3, node.dims.regressor_size))
    ctx.callbacks["levels"]([("tank", 3, 1)], 2, [0.0, 0.0, 0.1, 0.1, 0.1])
    ctx.callbacks["weights"]([("output", 3, 3 * weights.shape[1]), ("regressor", weights.shape[1], 1)], 2,
                             [0.0, 0.0, *weights.ravel()])
    status = node.status()
    assert dict(status.values)["control_mode"] == "auto" and status.level == health.OK
    assert ctx.set_parameters({"control_mode": "manual"})[0]
    ctx.callbacks["levels"]([("tank", 3, 1)], 2, [1.0, 5.0, 0.1, 0.1, 0.1])
    ctx.callbacks["weights"]([("output", 3, 3 * weights.shape[1]), ("regressor", weights.shape[1], 1)], 2,
                             [1.0, 5.0, *weights.ravel()])
    status = node.status()
    assert dict(status.values)["control_mode"] == "manual" and status.level == health.WARN
    assert "control_mode manual" in status.message
    _, _, data = ctx.sent["controller/diagnostics"][-1]
    assert data[2] == contract.LAW_CODES["manual"]  # [sample, time, law, ...]
    assert ctx.sent["flows"][-1][2][2:] == ctx.sent["flows"][-2][2][2:]  # manual from the flows in force


def test_ros2_param_set_on_a_running_loop_equals_the_scenario_with_that_operation(capfd):
    """Issue 17: n_p 20 -> 40 through the controller's parameter services (rclpy's parameter client, what
    ros2 param set and ddpc param use) while the loop runs over DDS; the node logs the sample it took effect
    at, and the run equals, to 1e-12, the in-process run of the scenario with that operation at that sample."""
    import dataclasses
    import re

    from rclpy.node import Node
    from rclpy.parameter import Parameter
    from rclpy.parameter_client import AsyncParameterClient

    from ddpc_common.node_base import ROS_CLIENT
    from ddpc_experiment.loop.operations import Operation
    from ddpc_experiment.loop.paper import scenario_for

    scenario = scenario_for("mpc", 20)
    namespace = fresh_namespace()
    asked = []

    def operator(executor, nodes):
        if not asked and nodes["controller"].next_sample >= 190:
            client_node = Node("ddpc_param", namespace=namespace)
            client = AsyncParameterClient(client_node, f"{namespace}/controller_node")
            future = client.set_parameters([Parameter("horizon", value=40)])
            deadline = time.monotonic() + 10.0
            while not future.done() and time.monotonic() < deadline:
                executor.spin_once(0.01)  # the loop's nodes, ...
                rclpy.spin_once(client_node, timeout_sec=0.01)  # ... and the client's reply
            asked.append([(r.successful, r.reason) for r in future.result().results])
            client_node.destroy_node()

    applied = []
    collector = run_stack_in_process(scenario, namespace, between=lambda executor, nodes: (
        operator(executor, nodes), applied.__setitem__(slice(None), nodes["controller"].applied_changes)))
    assert collector.complete() and asked == [[(True, "")]]
    ((effective, caller, changes),) = applied
    assert changes == {"horizon": 40} and caller == ROS_CLIENT
    assert re.search(rf"sample {effective}: {re.escape(caller)} set horizon 20 -> 40", capfd.readouterr().err)
    assert 190 <= effective < scenario.samples
    operated = dataclasses.replace(scenario, operations=(
        Operation(effective * scenario.sample_time, "controller", {"horizon": 40}),))
    trajectory, _ = simulate(operated)
    np.testing.assert_allclose(collector.trajectory().flows, trajectory.flows, rtol=1e-12, atol=1e-300)
    assert not np.allclose(trajectory.flows, simulate(scenario)[0].flows)  # the change did act


def test_the_estimator_resets_its_model_on_request_and_clears_the_request():
    node, ctx = probe(EstimatorNode)
    node.estimator.filter.reset(np.full((3, node.dims.regressor_size), 0.5))  # a model that has learnt
    assert ctx.set_parameters({"reset_model": True}) == (True, "")
    node._apply_changes(7, 35.0)
    np.testing.assert_array_equal(node.estimator.filter.weights, node.estimator.filter.settings.initial_vector(
        node.dims).reshape(3, -1, order="F"))
    assert node.parameters["reset_model"] is False  # cleared by the node, through its own parameters
