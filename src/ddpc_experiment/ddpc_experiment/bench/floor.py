"""The floor of a loop-sample on rclpy: loops of bare rclpy nodes, no ddpc code in them.

Each loop is three lean nodes (no parameter services, no ``/rosout``) on one EventsExecutor, as a fleet's
container holds them: a plant whose timer publishes ``levels`` every ``period`` s, an estimator that answers
with ``weights`` (3 × 26 doubles), a controller that takes both and answers with ``flows``, which the plant
takes. No diagnostics, no guards, no law. What a loop-sample costs here is what rclpy and Fast DDS cost; what
a fleet's loop-sample costs beyond it is the project's (bench/stack.py, ``fleet_capacity``).

With ``contract`` the loops send what a fleet's loops send, in the contract's layout (ddpc_common.contract):
seven messages a loop-sample (levels, flows, weights, reference and the three diagnostics), and the estimator
also reads the flows. ``monitor`` is a process of its own (bench/stack.py does not count its CPU) that reads
the levels and the diagnostics of every loop, as the fleet's monitors do.

    python -m ddpc_experiment.bench.floor LOOPS FIRST SPREAD SECONDS WARMUP [contract]
    python -m ddpc_experiment.bench.floor monitor LOOPS SECONDS

builds loops FIRST .. FIRST + LOOPS - 1 (of SPREAD loops sharing the period), spins for SECONDS s, and prints
one JSON line: the loop-samples and CPU of the SECONDS - WARMUP s after the warm-up, and the resident memory.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time

from std_msgs.msg import Float64MultiArray, MultiArrayDimension

PERIOD = 5.0  # s, the paper's sampling time
OUTPUTS, INPUTS, CONTROLLED, REGRESSORS = 3, 2, 2, 26  # the paper's loop: weights are 3 × 26


def _message(values) -> Float64MultiArray:
    message = Float64MultiArray()
    message.data = values
    return message


def _contract_message(spec, sample: int, values) -> Float64MultiArray:
    """``values`` as a fleet's node writes them on ``spec``: the contract's dims, header and payload."""
    from ddpc_common import contract

    dims, offset, data = contract.encode(spec, sample, PERIOD * sample, values)
    message = _message(data)
    message.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
    message.layout.data_offset = offset
    return message


def build_loop(index: int, spread: int, period: float = PERIOD, contract_messages: bool = False) -> list:
    """The three nodes of loop ``index`` in namespace ``/floor<index>``; its plant samples at
    ``index / spread`` of each period, so ``spread`` loops share the period evenly. ``contract_messages``:
    the fleet's seven messages a loop-sample instead of three."""
    import numpy as np
    from rclpy.node import Node

    from ddpc_common import contract
    from ddpc_common.ros import READER_QOS, WRITER_QOS

    namespace = f"/floor{index}"
    options = {"start_parameter_services": False, "enable_rosout": False}
    plant, estimator, controller = (Node(name, namespace=namespace, **options)
                                    for name in ("plant_node", "estimator_node", "controller_node"))
    writer = {}
    for node, specs in ((plant, (contract.LEVELS, contract.PLANT_DIAGNOSTICS)),
                        (estimator, (contract.WEIGHTS, contract.ESTIMATOR_DIAGNOSTICS)),
                        (controller, (contract.FLOWS, contract.REFERENCE, contract.CONTROLLER_DIAGNOSTICS))):
        for spec in specs if contract_messages else specs[:1]:
            publisher = node.create_publisher(Float64MultiArray, spec.name, WRITER_QOS)
            if contract_messages:
                writer[spec.name] = lambda k, values, spec=spec, publisher=publisher: \
                    publisher.publish(_contract_message(spec, k, values))
            else:
                writer[spec.name] = lambda k, values, publisher=publisher: publisher.publish(_message(values))
    sizes = {contract.PLANT_DIAGNOSTICS.name: len(contract.plant_fields(OUTPUTS, INPUTS)),
             contract.ESTIMATOR_DIAGNOSTICS.name: len(contract.estimator_fields(OUTPUTS)),
             contract.CONTROLLER_DIAGNOSTICS.name: len(contract.CONTROLLER_FIELDS)}
    weights = np.full((OUTPUTS, REGRESSORS), 0.5) if contract_messages else [0.5] * (OUTPUTS * REGRESSORS)

    def send(name: str, k: int, values) -> None:
        if name in writer:
            writer[name](k, values)

    plant.loop_samples = 0
    sample = [0]

    def on_flows(_message) -> None:
        plant.loop_samples += 1

    def on_levels(_message) -> None:
        send(contract.WEIGHTS.name, sample[0], weights)
        send(contract.ESTIMATOR_DIAGNOSTICS.name, sample[0], [0.0] * sizes[contract.ESTIMATOR_DIAGNOSTICS.name])

    def on_weights(_message) -> None:
        send(contract.FLOWS.name, sample[0], [1e-5] * INPUTS)
        send(contract.REFERENCE.name, sample[0], [0.2] * CONTROLLED)
        send(contract.CONTROLLER_DIAGNOSTICS.name, sample[0], [0.0] * sizes[contract.CONTROLLER_DIAGNOSTICS.name])

    plant.create_subscription(Float64MultiArray, contract.FLOWS.name, on_flows, READER_QOS)
    estimator.create_subscription(Float64MultiArray, contract.LEVELS.name, on_levels, READER_QOS)
    if contract_messages:
        estimator.create_subscription(Float64MultiArray, contract.FLOWS.name, lambda _m: None, READER_QOS)
    controller.create_subscription(Float64MultiArray, contract.LEVELS.name, lambda _m: None, READER_QOS)
    controller.create_subscription(Float64MultiArray, contract.WEIGHTS.name, on_weights, READER_QOS)

    def measure() -> None:
        sample[0] += 1
        send(contract.LEVELS.name, sample[0], [0.1, 0.2, 0.15])
        send(contract.PLANT_DIAGNOSTICS.name, sample[0], [0.0] * sizes[contract.PLANT_DIAGNOSTICS.name])

    def first() -> None:  # at the loop's phase: from then on every period
        plant.destroy_timer(plant.first_timer)
        plant.create_timer(period, measure)
        measure()

    plant.first_timer = plant.create_timer(period * (index % spread) / spread + 0.01, first)
    return [plant, estimator, controller]


def monitor_loop(index: int) -> list:
    """A fleet monitor's readers of loop ``index``: its levels and its three diagnostics."""
    from rclpy.node import Node

    from ddpc_common import contract
    from ddpc_common.ros import READER_QOS

    node = Node("ddpc_fleet_monitor", namespace=f"/floor{index}", start_parameter_services=False,
                enable_rosout=False)
    for spec in (contract.PLANT_DIAGNOSTICS, contract.ESTIMATOR_DIAGNOSTICS, contract.CONTROLLER_DIAGNOSTICS,
                 contract.LEVELS):
        node.create_subscription(Float64MultiArray, spec.name, lambda _m: None, READER_QOS)
    return [node]


def _spin(nodes: list, seconds: float, warmup: float, plants: list) -> dict:
    from rclpy.experimental import EventsExecutor

    executor = EventsExecutor()
    for node in nodes:
        executor.add_node(node)
    start = time.monotonic()
    mark = None
    while time.monotonic() - start < seconds:
        executor.spin_once(timeout_sec=0.5)
        if mark is None and time.monotonic() - start >= warmup:
            usage = resource.getrusage(resource.RUSAGE_SELF)
            mark = (time.monotonic(), usage.ru_utime + usage.ru_stime, sum(p.loop_samples for p in plants))
    usage = resource.getrusage(resource.RUSAGE_SELF)
    with open("/proc/self/statm", encoding="ascii") as statm:
        rss_mb = int(statm.read().split()[1]) * resource.getpagesize() / 1e6
    return {"wall_s": time.monotonic() - mark[0], "cpu_s": usage.ru_utime + usage.ru_stime - mark[1],
            "loop_samples": sum(p.loop_samples for p in plants) - mark[2], "rss_mb": rss_mb}


def main(argv=None) -> None:
    from ddpc_common.ros import init

    argv = list(sys.argv[1:] if argv is None else argv)
    init()  # the loopback defaults first (ddpc_common.dds)
    if argv[0] == "monitor":
        loops, seconds = int(argv[1]), float(argv[2])
        nodes = [node for index in range(loops) for node in monitor_loop(index)]
        print("monitor ready", flush=True)
        _spin(nodes, seconds, 0.0, [])
    else:
        contract_messages = argv[5:] == ["contract"]
        loops, first, spread, seconds, warmup = (float(value) for value in argv[:5])
        nodes = [node for index in range(int(first), int(first + loops))
                 for node in build_loop(index, int(spread), contract_messages=contract_messages)]
        print(json.dumps({"loops": int(loops), **_spin(nodes, seconds, warmup, nodes[::3])}), flush=True)
    os._exit(0)  # as a fleet's container: destroying hundreds of nodes' endpoints one by one takes a minute


if __name__ == "__main__":
    main()
