"""A real `ros2 param list/get/set/describe/dump` on a Cyclone-runtime node (issue 22, items 3, 4 and 6): its
parameter services on the wire as rmw_cyclonedds_cpp offers them, its /parameter_events as rclpy publishes them,
and its parameter_clients policy applied to ros2cli's node. Needs ros2cli and rclpy on rmw_cyclonedds_cpp."""

import subprocess
import sys
import time

from .ros2_env import ROOT, env, require_rclpy, require_rmw_cyclonedds, require_ros2_cli, run

rclpy = require_rclpy()

NODE = "/param_probe/controller_node"


def serve(namespace: str, *clients: str) -> subprocess.Popen:
    """tests/ros2/cyclone_param_node.py on the Cyclone runtime, once it serves its parameters."""
    node = subprocess.Popen([sys.executable, "-m", "tests.ros2.cyclone_param_node", namespace, *clients], cwd=ROOT,
                            env=env("cyclonedds"), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    line = node.stdout.readline()
    assert line.startswith("serving "), line + node.stdout.read()
    return node


def stop(node: subprocess.Popen) -> str:
    node.terminate()
    output, _ = node.communicate(timeout=30)
    return output


def param(*args) -> str:
    """What `ros2 param ...` printed (a refused set goes to stderr, the rest to stdout)."""
    result = run(["ros2", "param", *args, "--no-daemon"], timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    return result.stdout + result.stderr


def test_ros2_param_lists_gets_sets_describes_and_dumps_a_cyclone_runtime_node():
    from rcl_interfaces.msg import ParameterEvent

    from ddpc_common.runtime.rclpy_runtime import ensure_init

    require_ros2_cli()
    require_rmw_cyclonedds()
    ensure_init()
    listener = rclpy.create_node("param_events_listener")
    events = []
    listener.create_subscription(ParameterEvent, "/parameter_events", events.append, 100)
    node = serve("/param_probe")
    try:
        listed = run(["ros2", "param", "list", NODE, "--no-daemon", "--spin-time", "3"], timeout=60)
        assert listed.returncode == 0, listed.stderr
        assert listed.stdout.split() == ["alpha", "flow_max", "horizon", "mode", "outputs", "parameter_clients"]
        assert param("get", NODE, "horizon").strip() == "Integer value is: 20"
        assert param("set", NODE, "horizon", "40").strip() == "Set parameter successful"
        assert param("get", NODE, "horizon").strip() == "Integer value is: 40"
        assert param("set", NODE, "alpha", "1").strip() == "Set parameter successful"  # an integer for a double
        assert param("set", NODE, "horizon", "1").strip() == ("Setting parameter failed: parameter 'horizon' = 1 is "
                                                              "invalid: valid is an integer in [2, 200]")
        assert param("set", NODE, "outputs", "4").strip() == (
            "Setting parameter failed: parameter 'outputs' is read-only while the node runs: the live ones are "
            "['alpha', 'flow_max', 'horizon', 'mode']")
        assert param("set", NODE, "mode", "banana").strip() == ("Setting parameter failed: parameter 'mode' = "
                                                                "'banana' is invalid: valid is one of ['auto', "
                                                                "'manual', 'hold']")
        described = param("describe", NODE, "outputs", "alpha")
        assert "Parameter name: outputs\n  Type: integer\n  Description: r, measured outputs\n" in described
        assert "Min value: 1\n    Max value: 1000\n" in described and "Read only: true" in described
        assert "Parameter name: alpha\n  Type: double\n  Description: forgetting [s]\n" in described
        assert described.count("Read only: true") == 1  # alpha is live
        dumped = param("dump", NODE)
        assert f"{NODE}:\n  ros__parameters:\n" in dumped and "    horizon: 40\n" in dumped
        assert "    alpha: 1.0\n" in dumped and "    flow_max:\n    - 0.0001\n    - 0.0001\n" in dumped
        deadline = time.monotonic() + 10
        changed = []
        while time.monotonic() < deadline and len(changed) < 2:
            rclpy.spin_once(listener, timeout_sec=0.1)
            changed = [(p.name, p.value) for e in events if e.node == NODE for p in e.changed_parameters]
        assert [(name, value.type) for name, value in changed] == [("horizon", 2), ("alpha", 3)]
        assert changed[0][1].integer_value == 40 and changed[1][1].double_value == 1.0
    finally:
        output = stop(node)
        listener.destroy_node()
    assert "parameters set by /_ros2cli_" in output and "horizon 20 -> 40" in output, output
    assert "refused parameter change by /_ros2cli_" in output and "(mode = 'banana')" in output, output


def test_ros2_param_set_from_a_node_parameter_clients_does_not_name_is_refused():
    require_ros2_cli()
    require_rmw_cyclonedds()
    node = serve("/param_guard", "/operator_*")
    try:
        refused = param("set", "/param_guard/controller_node", "horizon", "40").strip()
        assert refused.startswith("Setting parameter failed: /_ros2cli_"), refused
        assert refused.endswith(" may not call the parameter services of /param_guard/controller_node: "
                                "parameter_clients allows /operator_*"), refused
    finally:
        output = stop(node)
    assert "refused set_parameters request: /_ros2cli_" in output, output


def test_the_cyclone_runtime_client_calls_an_rclpy_nodes_parameter_services():
    """ParameterClient (what `ddpc param` will use without ROS) against rclpy's own parameter services."""
    import json
    import threading

    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor
    from rclpy.executors import SingleThreadedExecutor

    from ddpc_common.runtime.rclpy_runtime import ensure_init

    require_rmw_cyclonedds()
    ensure_init()
    target = rclpy.create_node("rclpy_target", namespace="/param_client_probe")
    target.declare_parameter("horizon", 20, ParameterDescriptor(
        description="n_p", integer_range=[IntegerRange(from_value=2, to_value=200, step=1)]))
    target.declare_parameter("alpha", 0.5)
    target.declare_parameter("weights", [1.0, 2.0])
    target.declare_parameter("topic", "levels", ParameterDescriptor(read_only=True))
    executor = SingleThreadedExecutor()
    executor.add_node(target)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        result = subprocess.run([sys.executable, "-m", "tests.ros2.cyclone_param_client",
                                 "/param_client_probe/rclpy_target"], cwd=ROOT, env=env("cyclonedds"),
                                capture_output=True, text=True, timeout=120)
    finally:
        executor.shutdown()
        spinner.join(timeout=10)
        target.destroy_node()
    assert result.returncode == 0, result.stdout + result.stderr
    answers = json.loads(result.stdout)
    assert {"horizon", "alpha", "weights", "topic", "use_sim_time"} <= set(answers["list"])
    assert answers["get"] == {"horizon": 20, "alpha": 0.5, "weights": [1.0, 2.0], "topic": "levels"}
    assert answers["set"]["horizon"] == [True, ""] and answers["set"]["alpha"] == [True, ""]  # 1 sent as 1.0
    assert answers["set"]["topic"] == [False, "Trying to set a read-only parameter: topic."]
    assert answers["set"]["horizon_too_far"][0] is False
    assert answers["out_of_range"]["horizon"] == [False, "Parameter horizon out of range. Min: 2, Max: 200, "
                                                         "value: 500"]
    assert answers["atomic"] == [True, ""]
    assert answers["after"] == {"horizon": 41, "alpha": 1.0, "weights": [3.0, 4.0], "topic": "levels"}
    assert answers["types"] == {"horizon": 2, "alpha": 3, "weights": 8, "topic": 4}
    assert answers["describe"]["horizon"] == {"read_only": False, "integer_range": [[2, 200, 1]],
                                              "description": "n_p"}
    assert answers["describe"]["topic"]["read_only"] is True


def test_ros2_param_on_the_real_controller_node_on_the_cyclone_runtime():
    """The mixed graph (issue 17): our controller_node on the Cyclone runtime, a real `ros2 param` from a ROS 2 on
    rmw_cyclonedds_cpp: a live setting set and read back, a read-only one and an inconsistent one refused with
    the node's reason, and `describe` saying which is which."""
    require_ros2_cli()
    require_rmw_cyclonedds()
    namespace = "/param_real"
    node = subprocess.Popen([sys.executable, "-m", "ddpc_controller.controller_node", "--ros-args", "-r",
                             f"__ns:={namespace}"], cwd=ROOT, env=env("cyclonedds"), stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)
    target = f"{namespace}/controller_node"
    try:
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline:  # until its services are discovered
            listed = run(["ros2", "param", "list", target, "--no-daemon", "--spin-time", "2"], timeout=60)
            if "horizon" in listed.stdout.split():
                break
        assert "soft_bound_names" in listed.stdout.split() and "control_mode" in listed.stdout.split()
        assert param("set", target, "horizon", "40").strip() == "Set parameter successful"
        assert param("get", target, "horizon").strip() == "Integer value is: 40"
        assert param("set", target, "control_mode", "manual").strip() == "Set parameter successful"
        assert "read-only while the node runs" in param("set", target, "outputs", "4")
        refused = param("set", target, "flow_max", "[0.0, 0.0]")
        assert "Setting parameter failed" in refused and "flow_min < flow_max" in refused
        described = param("describe", target, "horizon", "outputs")
        assert "Read only: true" in described.split("Parameter name: outputs")[1]
        assert "Read only" not in described.split("Parameter name: outputs")[0]
    finally:
        output = stop(node)
    assert "set horizon 20 -> 40" not in output  # accepted; applied at a sample, and no sample came
