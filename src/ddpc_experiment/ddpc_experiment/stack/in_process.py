"""Plant, estimator and controller nodes and a collector, spun by one executor in this process.

The node stack over DDS without extra processes, on one executor: what the tests and the "one process"
benchmark run.
"""

from __future__ import annotations

import time

from ddpc_quadruple_tank.quadruple_tank_node import QuadrupleTankNode

from ddpc_common.ros import NodeExecutor
from ddpc_controller.controller_node import ControllerNode
from ddpc_estimator.estimator_node import EstimatorNode
from ddpc_experiment.bags.collector import CollectorNode
from ddpc_experiment.loop.node_parameters import node_parameters, topic_shapes
from ddpc_experiment.loop.scenario import plant_model
from ddpc_plant.plant_node import PlantNode

NODES = ((EstimatorNode, "estimator"), (ControllerNode, "controller"))
PLANTS = {"three_tank": PlantNode, "quadruple_tank": QuadrupleTankNode}


def run_stack_in_process(scenario, namespace: str, timeout: float = 120.0, mode: str = "lockstep", rate: float = 1.0,
                         extra_readers: int = 0, between=None) -> CollectorNode:
    """Run ``scenario`` until the collector has every sample (or ``timeout`` s); returns the collector.

    ``extra_readers``: levels readers outside this process the plant must also wait for (a recorder).
    ``between(executor, nodes)``, if given, runs between two spins (an operator acting on the running loop:
    nodes by role, "plant", "estimator", "controller").
    """
    params = node_parameters(scenario, mode, rate)
    params["plant"]["wait_for_subscribers"] = 3 + extra_readers  # estimator, controller, collector, others
    executor = NodeExecutor()
    collector = CollectorNode("collector", namespace, scenario.samples, shapes=topic_shapes(scenario))
    executor.add_node(collector)
    nodes = [node_class(f"{key}_node", namespace=namespace, values=params[key])
             for node_class, key in ((PLANTS[plant_model(scenario.plant)], "plant"), *NODES)]
    for node in nodes:
        executor.add_node(node)
    deadline = time.monotonic() + timeout
    by_role = dict(zip(("plant", "estimator", "controller"), nodes))
    while not collector.complete() and time.monotonic() < deadline:
        executor.spin_once(0.05)
        if between is not None:
            between(executor, by_role)
    for node in nodes:
        if not node.done:
            node.finish()  # every reader, here or elsewhere (a recorder), has acknowledged
    executor.shutdown()  # the collector keeps what it stored
    return collector
