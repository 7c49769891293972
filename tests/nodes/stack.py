"""Helpers to run the node stack for a scenario, in one process or as three processes."""

import itertools
import os
import subprocess
import sys
import time
from pathlib import Path

from ddpc_common.cyclone_runtime import CycloneExecutor, CycloneNodeContext
from ddpc_common.parameters import RosArguments, resolve_parameters
from ddpc_controller.controller_node import PARAMETERS as CONTROLLER_PARAMETERS, ControllerNode
from ddpc_estimator.estimator_node import PARAMETERS as ESTIMATOR_PARAMETERS, EstimatorNode
from ddpc_experiment.collector import CollectorNode
from ddpc_experiment.node_parameters import node_parameters, ros_arguments
from ddpc_plant.plant_node import PARAMETERS as PLANT_PARAMETERS, PlantNode

_namespaces = itertools.count()
BIN = Path(sys.executable).parent


def fresh_namespace() -> str:
    return f"/t{os.getpid()}_{next(_namespaces)}"


def _context(name, namespace, specs, values):
    full = f"{namespace}/{name}"
    return CycloneNodeContext(name, namespace, resolve_parameters(specs, RosArguments(parameters=values), full))


def run_in_process(scenario, timeout=120.0, mode="lockstep", rate=1.0, namespace=None, extra_readers=0):
    """Plant, estimator, controller and a collector spun by one executor; returns the collector."""
    namespace = namespace or fresh_namespace()
    params = node_parameters(scenario, mode, rate)
    params["plant"]["wait_for_subscribers"] = 3 + extra_readers  # estimator, controller, collector, others
    executor = CycloneExecutor()
    collector = CollectorNode(CycloneNodeContext("collector", namespace, {}), scenario.samples)
    executor.add_node(collector)
    executor.add_node(PlantNode(_context("plant_node", namespace, PLANT_PARAMETERS, params["plant"])))
    executor.add_node(EstimatorNode(_context("estimator_node", namespace, ESTIMATOR_PARAMETERS, params["estimator"])))
    executor.add_node(ControllerNode(_context("controller_node", namespace, CONTROLLER_PARAMETERS, params["controller"])))
    deadline = time.monotonic() + timeout
    while not collector.complete() and time.monotonic() < deadline:
        executor.spin_once(0.05)
    executor.shutdown()  # the collector keeps what it stored
    return collector


def venv_command(executable: str, arguments: list[str]) -> list[str]:
    return [str(BIN / executable), *arguments]


def run_processes(scenario, timeout=120.0, command=venv_command):
    """The three executables as separate processes, the collector here; returns (collector, codes, outputs)."""
    namespace = fresh_namespace()
    params = node_parameters(scenario)
    params["plant"]["wait_for_subscribers"] = 3
    executor = CycloneExecutor()
    collector = CollectorNode(CycloneNodeContext("collector", namespace, {}), scenario.samples)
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
