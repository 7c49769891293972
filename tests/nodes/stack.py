"""Helpers to run the node stack for a scenario, in one process or as three processes."""

import itertools
import os
import subprocess
import sys
import time
from pathlib import Path

from ddpc_common.node_base import DdpcNode
from ddpc_common.parameters import ros_arguments
from ddpc_common.ros import NodeExecutor
from ddpc_experiment.bags.collector import CollectorNode
from ddpc_experiment.loop.node_parameters import node_parameters, topic_shapes

_namespaces = itertools.count()
BIN = Path(sys.executable).parent


def fresh_namespace() -> str:
    return f"/t{os.getpid()}_{next(_namespaces)}"


def listener(spec):
    """(node, received data lists, executor) of a node on a fresh namespace that keeps every ``spec`` message."""
    node = DdpcNode("listener", namespace=fresh_namespace())
    received = []
    node.array_subscription(spec, lambda dims, offset, data: received.append(list(data)))
    return node, received, NodeExecutor(node)


def venv_command(executable: str, arguments: list[str]) -> list[str]:
    return [str(BIN / executable), *arguments]


def run_processes(scenario, timeout=120.0, command=venv_command):
    """The three executables as separate processes, the collector here; returns (collector, codes, outputs)."""
    namespace = fresh_namespace()
    params = node_parameters(scenario)
    params["plant"]["wait_for_subscribers"] = 3
    executor = NodeExecutor()
    # the plant waits for the collector's levels reader, which waits until every node's writers were found
    collector = CollectorNode("collector", namespace, scenario.samples, hold_plant=True, shapes=topic_shapes(scenario))
    executor.add_node(collector)
    procs = [
        subprocess.Popen(command(exe, [*ros_arguments(params[key]), "-r", f"__ns:={namespace}"]),
                         stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        for exe, key in (("estimator_node", "estimator"), ("controller_node", "controller"), ("plant_node", "plant"))
    ]
    deadline = time.monotonic() + timeout
    try:
        while not collector.complete() and time.monotonic() < deadline:
            executor.spin_once(0.05)
        codes = [proc.wait(timeout=max(1.0, deadline - time.monotonic())) for proc in procs]
    finally:
        for proc in procs:
            if proc.poll() is None:
                proc.kill()
                proc.wait()
    outputs = [proc.stdout.read() for proc in procs]
    executor.shutdown()
    return collector, codes, outputs
