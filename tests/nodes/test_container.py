"""ddpc_container: several loops' nodes in one process, each loop in its own namespace, parameters from one
ROS params file; each loop runs exactly as its in-process reference."""

import dataclasses
import subprocess
import sys
import time

import pytest
import yaml

from ddpc_common.ros import NodeExecutor
from ddpc_experiment.bags.collector import CollectorNode
from ddpc_experiment.loop.closed_loop import simulate
from ddpc_experiment.loop.metrics import compute_metrics
from ddpc_experiment.loop.node_parameters import node_parameters, topic_shapes
from ddpc_experiment.loop.paper import scenario_for

from .stack import fresh_namespace

BASE = dataclasses.replace(scenario_for("minls"), duration=200.0)  # 61 samples


@pytest.mark.parametrize("lean", [False, True])
def test_three_loops_in_one_container_each_equal_their_in_process_run(tmp_path, lean):
    """``--lean``: the same runs, from nodes without parameter services, type description service or /rosout."""
    prefix = fresh_namespace()
    loops = {f"{prefix}/loop{i}": dataclasses.replace(BASE, initial_levels=(0.02 * i, 0.01 * i, 0.0))
             for i in range(3)}
    sections, names = {}, []
    for namespace, scenario in loops.items():
        params = node_parameters(scenario)
        params["plant"]["wait_for_subscribers"] = 3  # estimator, controller, the collector here
        for role, executable in (("plant", "plant_node"), ("estimator", "estimator_node"),
                                 ("controller", "controller_node")):
            sections[f"{namespace}/{executable}"] = {"ros__parameters": params[role]}
            names.append(f"{namespace}/{executable}")
    params_file = tmp_path / "fleet.yaml"
    params_file.write_text(yaml.safe_dump(sections), encoding="utf-8")
    def collector(namespace):  # each plant waits until its collector found every writer
        return CollectorNode("collector", namespace, loops[namespace].samples, hold_plant=True,
                             shapes=topic_shapes(loops[namespace]))

    controller_ns = f"{prefix}/loop0"
    collectors = {ns: collector(ns) for ns in loops if ns != controller_ns}
    executor = NodeExecutor(*collectors.values())
    watcher = next(iter(collectors.values()))
    container = subprocess.Popen([sys.executable, "-m", "ddpc_experiment.stack.container",
                                  *(["--lean"] if lean else []), *names, "--ros-args",
                                  "--params-file", str(params_file)], stdout=subprocess.PIPE,
                                 stderr=subprocess.STDOUT, text=True)
    deadline = time.monotonic() + 120
    endpoints = None  # (services, publishers) of loop 0's controller, read while its plant waits for a collector
    try:
        while endpoints is None and time.monotonic() < deadline:
            executor.spin_once(0.05)
            publishers = {name for name, _ in watcher.get_publisher_names_and_types_by_node("controller_node",
                                                                                             controller_ns)} \
                if ("controller_node", controller_ns) in watcher.get_node_names_and_namespaces() else set()
            if f"{controller_ns}/flows" in publishers:
                time.sleep(0.5)  # the node's endpoints are announced one after the other
                endpoints = ({name for name, _ in watcher.get_service_names_and_types_by_node("controller_node",
                                                                                               controller_ns)},
                             {name for name, _ in watcher.get_publisher_names_and_types_by_node("controller_node",
                                                                                                 controller_ns)})
        collectors[controller_ns] = collector(controller_ns)  # loop 0's plant starts once this one is matched
        executor.add_node(collectors[controller_ns])
        while not all(c.complete() for c in collectors.values()) and time.monotonic() < deadline:
            executor.spin_once(0.05)
        code = container.wait(timeout=60)
    finally:
        executor.shutdown()
        if container.poll() is None:
            container.kill()
    output = container.stdout.read()
    assert code == 0, output
    assert "9 nodes on rclpy" in output and ("(lean:" in output) == lean
    assert endpoints is not None, "loop 0's controller never showed its flows publisher in the graph"
    services, publishers = endpoints
    assert f"{controller_ns}/flows" in publishers
    if lean:
        assert services == set() and "/rosout" not in publishers, (services, publishers)
    else:
        assert f"{controller_ns}/controller_node/set_parameters" in services and "/rosout" in publishers
    for namespace, scenario in loops.items():
        live = compute_metrics(collectors[namespace].trajectory(), scenario)
        reference = simulate(scenario)[1]
        assert live.e2 == pytest.approx(reference.e2, rel=1e-12), namespace
        assert live.u2 == pytest.approx(reference.u2, rel=1e-12), namespace
    e2s = {round(compute_metrics(c.trajectory(), loops[ns]).e2, 12) for ns, c in collectors.items()}
    assert len(e2s) == 3  # three different loops, not one run three times


def test_a_bad_node_name_is_refused_with_what_is_valid():
    run = subprocess.run([sys.executable, "-m", "ddpc_experiment.stack.container", "/loop0/pump_node"],
                         capture_output=True, text=True, timeout=60)
    assert run.returncode == 2 and "kind one of" in run.stderr and "Traceback" not in run.stderr
