"""The floor of a loop-sample on rclpy: loops of bare rclpy nodes, no ddpc code in them.

Each loop is three lean nodes (no parameter services, no ``/rosout``) on one EventsExecutor, as a fleet's
container holds them: a plant whose timer publishes ``levels`` every ``period`` s, an estimator that answers
with ``weights`` (3 × 26 doubles), a controller that takes both and answers with ``flows``, which the plant
takes. No diagnostics, no guards, no law. What a loop-sample costs here is what rclpy and Fast DDS cost; what
a fleet's loop-sample costs beyond it is the project's (bench/stack.py, ``fleet_capacity``).

    python -m ddpc_experiment.bench.floor LOOPS FIRST SPREAD SECONDS WARMUP

builds loops FIRST .. FIRST + LOOPS - 1 (of SPREAD loops sharing the period), spins for SECONDS s, and prints
one JSON line: the loop-samples and CPU of the SECONDS - WARMUP s after the warm-up, and the resident memory.
"""

from __future__ import annotations

import json
import os
import resource
import sys
import time

from std_msgs.msg import Float64MultiArray

PERIOD = 5.0  # s, the paper's sampling time
WEIGHTS = 3 * 26  # doubles in a weights message of the paper's network


def _message(values) -> Float64MultiArray:
    message = Float64MultiArray()
    message.data = values
    return message


def build_loop(index: int, spread: int, period: float = PERIOD) -> list:
    """The three nodes of loop ``index`` in namespace ``/floor<index>``; its plant samples at
    ``index / spread`` of each period, so ``spread`` loops share the period evenly."""
    from rclpy.node import Node

    from ddpc_common.ros import READER_QOS, WRITER_QOS

    namespace = f"/floor{index}"
    options = {"start_parameter_services": False, "enable_rosout": False}
    plant, estimator, controller = (Node(name, namespace=namespace, **options)
                                    for name in ("plant_node", "estimator_node", "controller_node"))
    levels = plant.create_publisher(Float64MultiArray, "levels", WRITER_QOS)
    weights = estimator.create_publisher(Float64MultiArray, "weights", WRITER_QOS)
    flows = controller.create_publisher(Float64MultiArray, "flows", WRITER_QOS)
    plant.loop_samples = 0

    def on_flows(_message) -> None:
        plant.loop_samples += 1

    plant.create_subscription(Float64MultiArray, "flows", on_flows, READER_QOS)
    estimator.create_subscription(Float64MultiArray, "levels",
                                  lambda _m: weights.publish(_message([0.5] * WEIGHTS)), READER_QOS)
    controller.create_subscription(Float64MultiArray, "levels", lambda _m: None, READER_QOS)
    controller.create_subscription(Float64MultiArray, "weights",
                                   lambda _m: flows.publish(_message([1e-5] * 4)), READER_QOS)
    sample = [0]

    def measure() -> None:
        sample[0] += 1
        levels.publish(_message([float(sample[0]), PERIOD * sample[0], 0.1, 0.2, 0.15]))

    def first() -> None:  # at the loop's phase: from then on every period
        plant.destroy_timer(plant.first_timer)
        plant.create_timer(period, measure)
        measure()

    plant.first_timer = plant.create_timer(period * (index % spread) / spread + 0.01, first)
    return [plant, estimator, controller]


def main(argv=None) -> None:
    from rclpy.experimental import EventsExecutor

    from ddpc_common.ros import init

    loops, first, spread, seconds, warmup = (float(value) for value in (argv or sys.argv[1:]))
    init()  # the loopback defaults first (ddpc_common.dds)
    nodes = [node for index in range(int(first), int(first + loops)) for node in build_loop(index, int(spread))]
    plants = nodes[::3]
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
    print(json.dumps({"loops": int(loops), "wall_s": time.monotonic() - mark[0],
                      "cpu_s": usage.ru_utime + usage.ru_stime - mark[1],
                      "loop_samples": sum(p.loop_samples for p in plants) - mark[2], "rss_mb": rss_mb}), flush=True)
    os._exit(0)  # as a fleet's container: destroying hundreds of nodes' endpoints one by one takes a minute


if __name__ == "__main__":
    main()
