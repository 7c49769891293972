"""Runtime on rclpy (ROS 2 Jazzy). Deliberately thin: the node logic is shared
with the Cyclone runtime, this file only maps the node context onto rclpy.

It imports only rclpy, rcl_interfaces, std_msgs and middleware-free ddpc_common
modules: nothing a ROS 2 machine without PyPI ``cyclonedds`` lacks
(tests/nodes/test_rclpy_imports.py checks that with cyclonedds blocked).

Parameters are declared read-only (they are read at start-up), with their
description and range; numbers and lists of numbers with dynamic typing, so
``-p rate:=10`` is read as 10.0 as on the Cyclone runtime, and then checked by
the same :meth:`ParameterSpec.coerce`.
"""

from __future__ import annotations

import atexit
import dataclasses
import os
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from std_msgs.msg import Float64MultiArray, MultiArrayDimension

from .. import contract, health
from ..node_base import NodeExecutor
from ..parameters import ParameterSpec, declared, renamed_overrides
from ..qos import QUEUE_DEPTH, READER_DEPTH
from ..writers import GRAPH_GRACE, UNKNOWN_NODE_NAMES, MessageSource, Writer

NAME = "rclpy"


def _qos(depth: int | None) -> QoSProfile:
    """RELIABLE, VOLATILE, KEEP_LAST(depth), or KEEP_ALL for ``depth=None``."""
    if depth is None:
        return QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def descriptor(spec: ParameterSpec) -> ParameterDescriptor:
    """The spec's description and range, read-only unless the spec is ``live`` (what ``ros2 param describe``
    shows)."""
    result = ParameterDescriptor(description=spec.text, read_only=not spec.live,
                                 dynamic_typing=spec.kind in (float, list))
    if spec.kind is list:  # what `ros2 param describe` shows, also for an empty default (rclpy: a byte array)
        result.type = _array_type(spec)
    if spec.minimum is not None and spec.maximum is not None and spec.kind is int:
        result.integer_range = [IntegerRange(from_value=int(spec.minimum), to_value=int(spec.maximum), step=1)]
    elif spec.minimum is not None and spec.maximum is not None and spec.kind is float:
        result.floating_point_range = [FloatingPointRange(from_value=float(spec.minimum),
                                                          to_value=float(spec.maximum), step=0.0)]
    if spec.kind in (float, list) or spec.choices:
        result.additional_constraints = spec.valid_range()
    return result


def _array_type(spec: ParameterSpec) -> int:
    return ParameterType.PARAMETER_STRING_ARRAY if spec.element is str else ParameterType.PARAMETER_DOUBLE_ARRAY


def _declare(node: Node, spec: ParameterSpec):
    """Declare ``spec`` on ``node``; its value as the command line or params files set it.

    rcl has no type for an empty list (``-p x:=[]``, a params file's ``x: []``, what ``ros2 param dump``
    writes for one): rclpy declares such an override unset, and it is taken here as the empty list, so a
    dump loads back. A list's descriptor says DOUBLE_ARRAY (:func:`descriptor`)."""
    if spec.kind is not list:
        return node.declare_parameter(spec.name, spec.default, descriptor(spec)).value
    override = node._parameter_overrides.get(spec.name)  # rclpy's overrides from the command line and files
    unset = override is not None and override.type_ == Parameter.Type.NOT_SET
    if unset or (override is None and not spec.default):
        # rclpy's declare_parameter types any empty list a byte array, and has no public way to declare an
        # empty double array: declare it typed, as declare_parameters does internally
        kind = Parameter.Type.STRING_ARRAY if spec.element is str else Parameter.Type.DOUBLE_ARRAY
        node._declare_parameter_common([Parameter(spec.name, kind, [])], {spec.name: descriptor(spec)})
        return []
    default = [str(v) for v in spec.default] if spec.element is str else [float(v) for v in spec.default]
    return node.declare_parameter(spec.name, default, descriptor(spec)).value


def ensure_init(args=None, own_signals: bool = False) -> None:
    """rclpy.init() once per process (tools and tests create several contexts).

    A tool's process (recorder, echo, setpoint) takes its SROS2 enclave from ``DDPC_ENCLAVE``.
    ``own_signals`` (the node executables): rclpy installs no SIGINT/SIGTERM handler, which would shut
    the context down before the node logs its last line to ``/rosout``; the executor handles them
    (NodeExecutor.spin_until_interrupted).
    """
    if not rclpy.ok():
        if args is None and os.environ.get("DDPC_ENCLAVE"):
            args = ["ddpc", "--ros-args", "--enclave", os.environ["DDPC_ENCLAVE"]]
        options = SignalHandlerOptions.NO if own_signals else SignalHandlerOptions.ALL
        rclpy.init(args=args, signal_handler_options=options)
        atexit.register(rclpy.try_shutdown)


class RclpyNodeContext:
    """The node context of a ddpc node on an rclpy Node."""

    def __init__(self, node: Node, specs=()):
        self.node = node
        self.name = node.get_name()
        self.namespace = node.get_namespace()
        self.logger = node.get_logger()
        self.done = False
        self.keeps_all = False  # a subscription keeps every sample (the executor closes the node at once)
        self.source = None  # MessageSource of the message being delivered
        self.attributes_writers = False  # MessageInfo has the source timestamp, not the writer (Jazzy)
        self._publishers = {}
        self._subscriptions = {}
        self._unnamed_since = {}  # writer gid -> when the graph first showed it without a node
        self.parameters = {}
        items = list(specs)
        overrides = {name: parameter.value for name, parameter in node._parameter_overrides.items()}
        deprecated = renamed_overrides(items, overrides, self.logger)  # old names, mapped onto the new ones
        for spec in declared(items, self.parameters):
            if spec.name in deprecated:
                spec = dataclasses.replace(spec, default=spec.coerce(deprecated[spec.name]))
            self.parameters[spec.name] = spec.coerce(_declare(node, spec))

    def publisher(self, spec: contract.TopicSpec):
        pub = self.node.create_publisher(Float64MultiArray, spec.name, _qos(QUEUE_DEPTH))
        self._publishers[spec.name] = pub

        def publish(sample: int, time_s: float, values) -> None:
            dims, offset, data = contract.encode(spec, sample, time_s, values)
            msg = Float64MultiArray()
            msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
            msg.layout.data_offset = offset
            msg.data = data
            pub.publish(msg)

        return publish

    def health_publisher(self):
        """publish(health.Health, time s) on /diagnostics (diagnostic_msgs/DiagnosticArray)."""
        pub = self.node.create_publisher(DiagnosticArray, health.TOPIC, _qos(QUEUE_DEPTH))

        def publish(status, time_s: float) -> None:
            msg = DiagnosticArray()
            msg.header.stamp.sec, msg.header.stamp.nanosec = health.stamp(time_s)
            msg.status = [DiagnosticStatus(level=bytes([status.level]), name=status.name, message=status.message,
                                           hardware_id=status.hardware_id,
                                           values=[KeyValue(key=k, value=v) for k, v in status.values])]
            pub.publish(msg)

        return publish

    def subscription(self, spec: contract.TopicSpec, callback, keep_all: bool = False) -> None:
        def on_message(msg: Float64MultiArray, info) -> None:  # two arguments: rclpy passes the MessageInfo
            self.source = MessageSource(None, info["source_timestamp"] * 1e-9)
            try:
                callback([(d.label, d.size, d.stride) for d in msg.layout.dim], msg.layout.data_offset, msg.data)
            finally:
                self.source = None

        self._subscriptions[spec.name] = self.node.create_subscription(
            Float64MultiArray, spec.name, on_message, _qos(None if keep_all else READER_DEPTH))
        self.keeps_all = self.keeps_all or keep_all

    def writers(self, spec: contract.TopicSpec) -> list[Writer]:
        """The publishers the ROS graph shows on the (remapped) topic, with their nodes. One the graph does not
        name yet (rmw's _NODE_NAME_UNKNOWN_) is left out for GRAPH_GRACE s, then counts as of no node."""
        topic = self._subscriptions[spec.name].topic_name
        found = []
        for info in self.node.get_publishers_info_by_topic(topic):
            gid = bytes(info.endpoint_gid).hex()
            if info.node_name in UNKNOWN_NODE_NAMES or info.node_namespace in UNKNOWN_NODE_NAMES:
                first = self._unnamed_since.setdefault(gid, time.monotonic())
                if time.monotonic() - first >= GRAPH_GRACE:
                    found.append(Writer(gid, None))
            else:
                found.append(Writer(gid, f"{info.node_namespace.rstrip('/')}/{info.node_name}"))
        return found

    def parameter_events(self, callback) -> None:
        """``callback(payload)`` for every /parameter_events message, serialized (CDR), as a bag stores it."""
        from rcl_interfaces.msg import ParameterEvent
        from rclpy.qos import qos_profile_parameter_events

        self._subscriptions["/parameter_events"] = self.node.create_subscription(
            ParameterEvent, "/parameter_events", callback, qos_profile_parameter_events, raw=True)

    def serve_parameters(self, store, offer: bool = True) -> None:
        """rclpy serves the parameter services itself (and publishes /parameter_events); a set is checked
        against the descriptors (read-only, ranges) by rclpy, then by ``store`` in the set-parameters callback.
        rclpy does not say who called: the caller is "a ROS 2 parameter client" unless the node sets it."""
        self._store = store
        self._caller = "a ROS 2 parameter client"
        self.node.add_on_set_parameters_callback(self._on_set_parameters)

    def _on_set_parameters(self, parameters) -> SetParametersResult:
        ours = {p.name: p.value for p in parameters if p.name in self._store.specs}
        if not ours:  # use_sim_time and the like: rclpy's own
            return SetParametersResult(successful=True)
        ours = {name: list(value) if isinstance(value, (list, tuple)) else value for name, value in ours.items()}
        accepted, reason = self._store.set_parameters(ours, self._caller)
        return SetParametersResult(successful=accepted, reason=reason)

    def set_parameters(self, changes: dict, caller: str) -> tuple[bool, str]:
        """Through rclpy's own set_parameters (so /parameter_events announces it), as ``caller``."""
        parameters = []
        for name, value in changes.items():
            spec = self._store.specs[name]
            if spec.kind is list:
                kind = Parameter.Type.STRING_ARRAY if spec.element is str else Parameter.Type.DOUBLE_ARRAY
                value = [str(v) for v in value] if spec.element is str else [float(v) for v in value]
                parameters.append(Parameter(name, kind, value))
            else:
                parameters.append(Parameter(name, value=value))
        self._caller = caller
        try:
            result = self.node.set_parameters_atomically(parameters)
        finally:
            self._caller = "a ROS 2 parameter client"
        return result.successful, result.reason

    def timer(self, period: float, callback, phase: float = 0.0) -> None:
        if self.node.get_parameter("use_sim_time").value:
            self.logger.warning("use_sim_time is true: this node's timer runs on /clock, and samples only while "
                                "something publishes /clock (a realtime run needs use_sim_time false)")
        if phase <= 0.0:
            self.node.create_timer(period, callback)
            return
        started = []

        def start() -> None:  # one shot after ``phase`` s, then every ``period`` s
            started[0].cancel()
            callback()
            self.node.create_timer(period, callback)

        started.append(self.node.create_timer(phase, start))

    def subscriber_count(self, spec: contract.TopicSpec) -> int:
        return self._publishers[spec.name].get_subscription_count()

    def publisher_count(self, spec: contract.TopicSpec) -> int:
        return self.node.count_publishers(spec.name)  # the ROS graph's count: found by discovery

    def shutdown(self) -> None:
        self.done = True  # the executor closes the node once its readers acknowledged (NodeExecutor.LINGER)

    def acknowledged(self, timeout: float = 0.0) -> bool:
        deadline = time.monotonic() + timeout
        return all(publisher.wait_for_all_acked(Duration(nanoseconds=int(1e9 * max(0.0, deadline - time.monotonic()))))
                   for publisher in self._publishers.values())

    def close(self) -> None:
        self.node.destroy_node()


class RclpyExecutor(NodeExecutor):
    """Several ddpc nodes on one rclpy SingleThreadedExecutor."""

    def __init__(self, *nodes):
        self._executor = SingleThreadedExecutor()
        super().__init__(*nodes)

    def _attach(self, node) -> None:
        self._executor.add_node(node.context.node)

    def _detach(self, node) -> None:
        self._executor.remove_node(node.context.node)

    def _dispatch(self, timeout: float) -> None:
        self._executor.spin_once(timeout_sec=timeout)

    def spin_until_interrupted(self) -> int:
        try:
            return super().spin_until_interrupted()
        except ExternalShutdownException:
            return 0


def node_context(name: str, namespace: str = "", specs=(), overrides: dict | None = None) -> RclpyNodeContext:
    """A context on a new rclpy Node, its parameters given as overrides (tools and tests)."""
    ensure_init()
    node = Node(name, namespace=namespace or None,
                parameter_overrides=[Parameter(key, value=value) for key, value in (overrides or {}).items()])
    return RclpyNodeContext(node, specs)


def executor(*nodes) -> RclpyExecutor:
    ensure_init()
    return RclpyExecutor(*nodes)


def build_node(node_class, default_name: str, specs, argv: list[str]):
    """rclpy reads the ROS command line (``-p``, ``-r``, ``--params-file``); build ``node_class`` on it."""
    ensure_init(args=["ddpc", *argv], own_signals=True)
    return node_class(RclpyNodeContext(Node(default_name), specs))


def build_contained(node_class, name: str, namespace: str, specs, argv: list[str]):
    """One node of a container process: rclpy reads its ``namespace/name`` section of the params files."""
    ensure_init(args=["ddpc", *argv], own_signals=True)
    return node_class(RclpyNodeContext(Node(name, namespace=namespace), specs))


def configure_logging() -> None:
    """rclpy logs through rcutils; nothing to set up."""
