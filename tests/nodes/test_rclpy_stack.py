"""The node stack on rclpy: one executor, three processes, the ROS interfaces a user and ros2cli see."""

import dataclasses
import re
import signal
import subprocess
import sys

import pytest
import rclpy

from ddpc_common.ros import init
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.paper import scenario_for
from ddpc_experiment.results.table2 import table2_rows
from ddpc_experiment.stack.in_process import run_stack_in_process
from tests.nodes.stack import fresh_namespace
from tests.ros2.ros2_env import CLI, env, run


def _assert_same(live, core):
    for name in ("u2", "e2", "h3_max", "h3_violation"):
        assert getattr(live, name) == pytest.approx(getattr(core, name), rel=1e-12, abs=1e-300), name


@pytest.mark.parametrize("law, constrained", [("minls", False), ("mpc", False), ("mpc", True)])
def test_three_nodes_on_one_rclpy_executor_match_the_core(law, constrained):
    scenario = scenario_for(law, 20, constrained)
    collector = run_stack_in_process(scenario, fresh_namespace(), timeout=300)
    assert collector.complete(), collector.store.missing()
    _assert_same(compute_metrics(collector.trajectory(), scenario), simulate(scenario)[1])
    assert collector.rejected_total == 0


def test_ddpc_run_on_rclpy_prints_the_table2_figure(tmp_path):
    # its own namespace: a writer on /weights that is not this run's is an intruder to its controller (one of no
    # ROS node, from no process of the run, was seen there in a full-suite run)
    result = run([*CLI, "run", "--controller", "mpc", "--np", "20", "--namespace", fresh_namespace(),
                  "--bag", str(tmp_path / "bag")])
    assert result.returncode == 0, result.stdout + result.stderr
    expected = next(r for r in table2_rows() if r.np == 20 and not r.constrained)
    assert f"Σe²/N = {expected.e2:.6e}" in result.stdout
    log = (tmp_path / "bag" / "controller_node.log").read_text(encoding="utf-8")
    assert "started on rclpy" in log and "finished: 321 samples" in log


def _node_and_probe(module: str, probe_name: str):
    """(namespace, a node process of ``module`` in a fresh namespace, an rclpy probe node)."""
    from rclpy.node import Node

    namespace = fresh_namespace()
    process = subprocess.Popen([sys.executable, "-m", module, "--ros-args", "-r", f"__ns:={namespace}"], env=env())
    init()
    return namespace, process, Node(probe_name)


@pytest.mark.parametrize("args, words", [
    (["-p", "horizon:=1"], "horizon"),  # out of range
    (["-p", "horizon:=2.5"], "horizon"),  # wrong type for an integer
    (["-p", "law:=pid"], "law"),  # not one of the choices
    (["-p", "flow_max:=[1e-4]"], "flow_max"),  # wrong size
])
def test_bad_parameters_exit_with_status_2(args, words):
    result = run([sys.executable, "-m", "ddpc_controller.controller_node", "--ros-args", *args], timeout=60)
    assert result.returncode == 2, result.stdout + result.stderr
    assert "invalid parameter" in result.stderr and words in result.stderr
    assert "Traceback" not in result.stderr


def test_numbers_without_a_decimal_point_are_accepted_for_doubles():
    result = run([sys.executable, "-m", "ddpc_plant.plant_node", "--ros-args", "-p", "mode:=realtime",
                  "-p", "rate:=100", "-p", "samples:=3", "-p", "wait_for_subscribers:=0", "-p", "start_delay:=0"],
                 timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert re.search(r"started on rclpy .*realtime at 100x", result.stdout + result.stderr)


def test_live_parameters_are_writable_and_the_rest_read_only_for_ros2_param_set():
    """Issue 17: what ros2 param set does (the SetParameters service): a live setting is accepted (and read
    back), a read-only one refused by rclpy, a value out of its range refused with the range."""
    import time

    from rcl_interfaces.srv import DescribeParameters, GetParameters, SetParameters
    from rclpy.parameter import Parameter


    namespace, node, client_node = _node_and_probe("ddpc_controller.controller_node", "param_probe")
    try:
        describe = client_node.create_client(DescribeParameters, f"{namespace}/controller_node/describe_parameters")
        setter = client_node.create_client(SetParameters, f"{namespace}/controller_node/set_parameters")
        assert describe.wait_for_service(timeout_sec=30) and setter.wait_for_service(timeout_sec=30)

        def call(client, request):
            # rmw_fastrtps drops a response whose client reader it has not matched yet ("failed to send response
            # (timeout)"), just after wait_for_service: ask again, as a ROS 2 client would, up to 30 s in all
            deadline = time.monotonic() + 30
            while time.monotonic() < deadline:
                future = client.call_async(request)
                attempt = min(deadline, time.monotonic() + 5)
                while not future.done() and time.monotonic() < attempt:
                    rclpy.spin_once(client_node, timeout_sec=0.1)
                if future.done():
                    return future.result()
                client.remove_pending_request(future)
            raise AssertionError(f"no answer from {client.srv_name} within 30 s")

        horizon, outputs = call(describe, DescribeParameters.Request(names=["horizon", "outputs"])).descriptors
        assert not horizon.read_only and horizon.integer_range[0].to_value == 500 and outputs.read_only
        assert "prediction horizon" in horizon.description

        def set_one(name, value):
            request = SetParameters.Request(parameters=[Parameter(name, value=value).to_parameter_msg()])
            (result,) = call(setter, request).results
            return result

        refused = set_one("outputs", 4)
        assert not refused.successful and "read-only" in refused.reason
        out_of_range = set_one("horizon", 1)
        assert not out_of_range.successful and "2" in out_of_range.reason
        assert set_one("horizon", 40).successful
        getter = client_node.create_client(GetParameters, f"{namespace}/controller_node/get_parameters")
        assert getter.wait_for_service(timeout_sec=30)
        (value,) = call(getter, GetParameters.Request(names=["horizon"])).values
        assert value.integer_value == 40
    finally:
        client_node.destroy_node()
        node.terminate()
        node.wait(timeout=30)


def test_realtime_on_rclpy_tracks():
    scenario = dataclasses.replace(scenario_for("minls"), duration=100.0)
    collector = run_stack_in_process(scenario, fresh_namespace(), mode="realtime", rate=100.0)
    assert collector.complete()
    assert compute_metrics(collector.trajectory(), scenario).e2 < 2 * simulate(scenario)[1].e2


def test_a_failed_run_under_ros2_run_leaves_no_node_behind(tmp_path):
    """Issue 15: after a failed run an estimator_node kept running under its stopped ros2 run wrapper."""
    from tests.experiment.orphans import failed_run_leaves_nothing

    failed_run_leaves_nothing(tmp_path)


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM])
def test_a_node_stopped_by_its_operator_exits_0_and_its_last_line_reaches_rosout(number):
    """Issue 19, item 7: Ctrl-C exited 130 and the last line failed to reach /rosout (rclpy's own signal
    handler had shut the context down); SIGTERM said "finished"."""
    import time

    from rcl_interfaces.msg import Log
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy

    from tests.nodes.stopping import assert_stopped_quietly, stop_a_running_plant

    init()
    namespace = f"/probe_rosout{number}{fresh_namespace().strip('/')}"
    listener = rclpy.create_node("rosout_listener")
    lines = []
    # transient local, as rcl's /rosout writers are: the plant's first lines arrive even if discovery was late
    listener.create_subscription(Log, "/rosout", lambda msg: lines.append((msg.name, msg.msg)),
                                 QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
    executor = rclpy.executors.SingleThreadedExecutor()
    executor.add_node(listener)
    import threading

    done = threading.Event()
    spinner = threading.Thread(target=lambda: [executor.spin_once(0.05) for _ in iter(done.is_set, True)])
    spinner.start()
    ours = f"{namespace.strip('/')}.plant_node"
    try:  # stopped once the listener has the plant's first line: then its writer is matched
        code, err = stop_a_running_plant(namespace, number, ready=lambda: any(n == ours for n, _ in lines))
        deadline = time.monotonic() + 5
        while time.monotonic() < deadline and not any(n == ours and "stopped" in m for n, m in lines):
            time.sleep(0.05)
    finally:
        done.set()
        spinner.join()
        listener.destroy_node()
    assert_stopped_quietly(code, err, number)
    assert any(n == ours and f"stopped ({signal.Signals(number).name})" in m for n, m in lines), lines


def test_the_controller_announces_its_parameters_on_parameter_events():
    """What `report` reads from a `ros2 bag record -a` bag (bags/bag_facts.py): rclpy publishes every
    parameter a node declares on /parameter_events, with its value."""
    import time

    from rcl_interfaces.msg import ParameterEvent

    from ddpc_controller.controller_node import ControllerNode

    init()
    namespace = fresh_namespace()
    listener = rclpy.create_node("events_listener")
    events = []
    listener.create_subscription(ParameterEvent, "/parameter_events", events.append, 100)
    time.sleep(0.5)  # discovery of the listener before the node declares
    node = ControllerNode(namespace=namespace, values={"horizon": 12, "soft_bound_names": ["h3"],
                                                       "soft_bounds.h3.output": 2, "soft_bounds.h3.upper": 0.3})
    deadline = time.monotonic() + 10
    declared = {}
    while time.monotonic() < deadline and "soft_bounds.h3.upper" not in declared:
        rclpy.spin_once(listener, timeout_sec=0.1)
        for event in events:
            if event.node == f"{namespace}/controller_node":
                declared.update({p.name: p.value for p in event.new_parameters})
    node.destroy_node()
    listener.destroy_node()
    assert declared["horizon"].integer_value == 12 and declared["soft_bounds.h3.output"].integer_value == 2
    assert list(declared["soft_bound_names"].string_array_value) == ["h3"]
    assert declared["soft_bounds.h3.upper"].double_value == 0.3


def test_every_node_reports_its_health_on_diagnostics():
    """/diagnostics (diagnostic_msgs/DiagnosticArray) from the three nodes on rclpy: one status per node, OK in a
    nominal run, with the node's diagnostics fields as key-value pairs (what rqt_robot_monitor shows)."""
    from diagnostic_msgs.msg import DiagnosticArray

    init()
    listener = rclpy.create_node("diagnostics_listener")
    statuses = {}
    listener.create_subscription(DiagnosticArray, "/diagnostics",
                                 lambda msg: statuses.update({s.name: s for s in msg.status}), 100)
    namespace = fresh_namespace()
    scenario = dataclasses.replace(scenario_for("minls"), duration=100.0)
    import threading

    done = threading.Event()
    spinner = threading.Thread(target=lambda: [rclpy.spin_once(listener, timeout_sec=0.05)
                                               for _ in iter(done.is_set, True)])
    spinner.start()
    try:
        collector = run_stack_in_process(scenario, namespace, mode="realtime", rate=50.0)
        import time

        time.sleep(0.5)
    finally:
        done.set()
        spinner.join()
        listener.destroy_node()
    assert collector.complete()
    ours = {name: status for name, status in statuses.items() if name.startswith(namespace)}
    assert set(ours) == {f"{namespace}/plant_node", f"{namespace}/estimator_node", f"{namespace}/controller_node"}
    for status in ours.values():
        assert status.level == b"\x00" and status.message == "ok", (status.name, status.message)
    keys = {kv.key for kv in ours[f"{namespace}/controller_node"].values}
    assert {"law", "status", "fallback", "watchdog"} <= keys and ours[f"{namespace}/plant_node"].hardware_id == "plant"
