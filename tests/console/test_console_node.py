"""The console's rclpy node without a browser: it keeps reading the domain while a page's call waits."""

import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.srv import GetParameters
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from ddpc_common.ros import init
from ddpc_experiment.console.ros import ConsoleNode


def test_a_call_waiting_for_a_service_that_never_comes_does_not_stop_the_console_reading():
    init()
    console = ConsoleNode("console_under_test")
    sender = Node("status_sender")
    publisher = sender.create_publisher(DiagnosticArray, "/diagnostics", 10)
    console.start()
    try:
        waiting = console.call(GetParameters, "/nobody/get_parameters", GetParameters.Request(names=["x"]), wait=6.0)
        executor = SingleThreadedExecutor()
        executor.add_node(sender)
        deadline = time.monotonic() + 5.0
        sent = 0
        while time.monotonic() < deadline and "/loop_a/plant_node" not in console.fleet.nodes:
            publisher.publish(DiagnosticArray(status=[DiagnosticStatus(name="/loop_a/plant_node", message="ok")]))
            sent += 1
            executor.spin_once(timeout_sec=0.1)
        assert not waiting.done(), "the call gave up early"  # so the statuses came while it waited
        assert "/loop_a/plant_node" in console.fleet.nodes, f"no status read in 5 s ({sent} sent) while a call waited"
        assert isinstance(waiting.exception(timeout=10.0), TimeoutError)  # and then it says why
        assert "/nobody/get_parameters is not offered" in str(waiting.exception())
    finally:
        console.stop()
        console.destroy_node()
        sender.destroy_node()
