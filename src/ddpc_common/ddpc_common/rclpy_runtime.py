"""Runtime on rclpy (ROS 2 Jazzy). Deliberately thin: the node logic is shared
with the Cyclone runtime, this file only maps the node context onto rclpy.

It cannot run where ROS 2 is not installed; it is written against the Jazzy
rclpy API (Node.declare_parameter with ParameterDescriptor, QoSProfile,
add_on_set_parameters_callback, spin_once, try_shutdown).
"""

from __future__ import annotations

import sys

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.duration import Duration
from rclpy.exceptions import InvalidParameterValueException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from . import contract
from .cyclone_runtime import QUEUE_DEPTH, READER_DEPTH
from .parameters import EXIT_BAD_PARAMETER, ParameterError, ParameterSpec, check_runtime_change

QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=QUEUE_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)
READER_QOS = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=READER_DEPTH,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)


def _descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    descriptor = ParameterDescriptor(description=spec.description)
    if spec.minimum is not None and spec.maximum is not None:
        if spec.kind is int:
            descriptor.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
        elif spec.kind is float:
            descriptor.floating_point_range = [
                FloatingPointRange(from_value=float(spec.minimum), to_value=float(spec.maximum), step=0.0)
            ]
    if spec.choices:
        descriptor.additional_constraints = f"one of {list(spec.choices)}"
    return descriptor


class RclpyNodeContext:
    """The node context of node_base.DdpcNode on an rclpy Node."""

    def __init__(self, node: Node, specs: list[ParameterSpec]):
        self.node = node
        self.name = node.get_name()
        self.namespace = node.get_namespace()
        self.logger = node.get_logger()
        self.done = False
        self._specs = {spec.name: spec for spec in specs}
        self._publishers = {}
        self.parameters = {}
        for spec in specs:
            default = list(spec.default) if spec.kind is list else spec.default
            node.declare_parameter(spec.name, default, _descriptor(spec))
            self.parameters[spec.name] = spec.coerce(node.get_parameter(spec.name).value)
        node.add_on_set_parameters_callback(self._on_set_parameters)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        reasons = [check_runtime_change(list(self._specs.values()), p.name, p.value) for p in parameters]
        self.logger.warning(f"parameter change refused: {'; '.join(reasons)}")
        return SetParametersResult(successful=False, reason="; ".join(reasons))

    def publisher(self, spec: contract.TopicSpec):
        pub = self.node.create_publisher(Float64MultiArray, spec.name, QOS)
        self._publishers[spec.name] = pub

        def publish(sample: int, time_s: float, values) -> None:
            dims, offset, data = contract.encode(spec, sample, time_s, values)
            msg = Float64MultiArray()
            msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
            msg.layout.data_offset = offset
            msg.data = data
            pub.publish(msg)

        return publish

    def subscription(self, spec: contract.TopicSpec, callback, keep_all: bool = False) -> None:
        def on_message(msg: Float64MultiArray) -> None:
            callback([(d.label, d.size, d.stride) for d in msg.layout.dim], msg.layout.data_offset, list(msg.data))

        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE) if keep_all else READER_QOS
        self.node.create_subscription(Float64MultiArray, spec.name, on_message, qos)

    def timer(self, period: float, callback) -> None:
        self.node.create_timer(period, callback)

    def subscriber_count(self, spec: contract.TopicSpec) -> int:
        return self._publishers[spec.name].get_subscription_count()

    def shutdown(self) -> None:
        for publisher in self._publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=1))
        self.done = True


def run_rclpy_node(node_class, default_name: str, specs: list[ParameterSpec], argv: list[str]) -> int:
    """main() in the Jazzy-safe form (demo_nodes_py talker_qos)."""
    rclpy.init(args=[sys.argv[0], *argv])
    ros_node = None
    try:
        ros_node = Node(default_name)
        context = RclpyNodeContext(ros_node, specs)
        node_class(context)
        while rclpy.ok() and not context.done:
            rclpy.spin_once(ros_node, timeout_sec=0.1)
    except (ParameterError, InvalidParameterValueException, ValueError) as error:
        print(f"[{default_name}] invalid parameter: {error}", file=sys.stderr)
        return EXIT_BAD_PARAMETER
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if ros_node is not None:
            ros_node.destroy_node()
        rclpy.try_shutdown()
    return 0


def spin_nodes(nodes: list[Node]) -> None:
    """Spin several rclpy nodes in one process (the rclpy twin of CycloneExecutor)."""
    executor = SingleThreadedExecutor()
    for node in nodes:
        executor.add_node(node)
    try:
        executor.spin()
    finally:
        executor.shutdown()
