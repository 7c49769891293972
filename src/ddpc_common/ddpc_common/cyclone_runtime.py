"""Runtime on the PyPI ``cyclonedds`` package, wire-compatible with ROS 2 (rmw_cyclonedds_cpp).

* DDS topic ``rt/<namespace>/<topic>``, type ``std_msgs::msg::dds_::Float64MultiArray_``
  (final structs, so XCDR1 as rmw_cyclonedds writes it).
* QoS as the rclpy adapter requests: RELIABLE, VOLATILE, KEEP_LAST(10), plus the
  USER_DATA ``typehash=...;`` entry ROS 2 Jazzy puts on every endpoint.
* Loopback-only domain configuration unless the user configured Cyclone (dds_config.py).
* One participant per process; :class:`CycloneExecutor` spins any number of nodes with a
  Cyclone WaitSet and their timers.
"""

from __future__ import annotations

import logging
import time
from cyclonedds.core import DDSException, GuardCondition, InstanceState, ReadCondition, SampleState, ViewState, WaitSet
from cyclonedds.domain import Domain, DomainParticipant
from cyclonedds.pub import DataWriter
from cyclonedds.qos import Policy, Qos
from cyclonedds.sub import DataReader
from cyclonedds.topic import Topic
from cyclonedds.util import duration

from . import contract
from .dds_config import domain_id, effective_config
from .ros_types import Float64MultiArray, MultiArrayDimension, MultiArrayLayout

FLOAT64_MULTI_ARRAY_TYPEHASH = "RIHS01_1025ddc6b9552d191f89ef1a8d2f60f3d373e28b283d8891ddcc974e8c55397f"
QUEUE_DEPTH = 10  # writers, as rclpy's default
READER_DEPTH = 100  # readers: a burst from another writer on the topic must not evict real samples


def to_dds(dims, data_offset, data) -> Float64MultiArray:
    return Float64MultiArray(
        MultiArrayLayout([MultiArrayDimension(label, size, stride) for label, size, stride in dims], data_offset),
        list(data),
    )


def endpoint_qos(keep_all: bool = False, depth: int = QUEUE_DEPTH) -> Qos:
    """The QoS of every ddpc endpoint; ``keep_all`` for readers that must not drop (recorders)."""
    return Qos(
        Policy.Reliability.Reliable(duration(milliseconds=100)),
        Policy.Durability.Volatile,
        Policy.History.KeepAll if keep_all else Policy.History.KeepLast(depth),
        Policy.Userdata(f"typehash={FLOAT64_MULTI_ARRAY_TYPEHASH};".encode()),
        Policy.DataRepresentation(use_cdrv0_representation=True),
    )


def dds_topic_name(namespace: str, topic: str) -> str:
    namespace = namespace.strip("/")
    return "rt/" + (f"{namespace}/" if namespace else "") + topic


_participant: DomainParticipant | None = None
_domain: Domain | None = None


def participant() -> DomainParticipant:
    """The process's participant, created once with the loopback configuration by default."""
    global _participant, _domain
    if _participant is None:
        ident = domain_id()
        config = effective_config()
        if config is not None:
            _domain = Domain(ident, config)
        _participant = DomainParticipant(ident)
    return _participant


class CycloneNodeContext:
    """What a ddpc node sees of its runtime: publishers, subscriptions, timers, logger, parameters."""

    def __init__(self, name: str, namespace: str, parameters: dict):
        self.name = name
        self.namespace = namespace
        self.parameters = parameters
        self.logger = logging.getLogger(f"{namespace.strip('/').replace('/', '.') + '.' if namespace.strip('/') else ''}{name}")
        self._participant = participant()
        self._topics: dict[str, Topic] = {}
        self.writers: dict[str, DataWriter] = {}
        self.readers: list[tuple[DataReader, ReadCondition, object]] = []
        self.timers: list[list] = []  # [period, next_due, callback]
        self.done = False

    def _topic(self, name: str) -> Topic:
        if name not in self._topics:
            self._topics[name] = Topic(self._participant, dds_topic_name(self.namespace, name), Float64MultiArray)
        return self._topics[name]

    def publisher(self, spec: contract.TopicSpec):
        writer = DataWriter(self._participant, self._topic(spec.name), qos=endpoint_qos())
        self.writers[spec.name] = writer

        def publish(sample: int, time_s: float, values) -> None:
            writer.write(to_dds(*contract.encode(spec, sample, time_s, values)))

        return publish

    def subscription(self, spec: contract.TopicSpec, callback, keep_all: bool = False) -> None:
        """``callback(dims, data_offset, data)`` for every valid sample received.

        ``keep_all``: the reader keeps every sample until it is taken (a recorder
        that falls behind then loses nothing); otherwise the newest READER_DEPTH.
        """
        reader = DataReader(self._participant, self._topic(spec.name), qos=endpoint_qos(keep_all, READER_DEPTH))
        condition = ReadCondition(reader, SampleState.Any | ViewState.Any | InstanceState.Any)
        self.readers.append((reader, condition, callback))

    def timer(self, period: float, callback) -> None:
        self.timers.append([period, time.monotonic() + period, callback])

    def subscriber_count(self, spec: contract.TopicSpec) -> int:
        return self.writers[spec.name].get_publication_matched_status().current_count

    def close(self) -> None:
        """Delete this node's DDS entities now (cyclonedds-python deletes an entity in ``__del__``
        and offers no other call; waiting for the garbage collector would leave a KEEP_ALL reader
        filling up behind a finished node)."""
        for reader, condition, _ in self.readers:
            condition.__del__()
            reader.__del__()
        for writer in self.writers.values():
            writer.__del__()
        self.readers, self.writers = [], {}
        self.timers = []

    def shutdown(self) -> None:
        """Stop after the current callback, once every reader has acknowledged what was written."""
        for name, writer in self.writers.items():
            try:
                writer.wait_for_acks(duration(seconds=1))
            except (DDSException, AttributeError):
                # cyclonedds 11.0.1 raises AttributeError on its own timeout path (pub.py wait_for_acks)
                self.logger.info(f"{name}: not every reader acknowledged within 1 s (reader gone?)")
        self.done = True


class ContextNode:
    """The smallest node: a context and nothing else (tools that only publish or subscribe)."""

    def __init__(self, context: CycloneNodeContext):
        self.context = context


class CycloneExecutor:
    """Spins nodes (objects with a ``context``) until all of them asked to shut down."""

    def __init__(self, *nodes):
        self.nodes = []
        self._waitset = WaitSet(participant())
        self._guard = GuardCondition(participant())
        self._waitset.attach(self._guard)
        for node in nodes:
            self.add_node(node)

    def add_node(self, node) -> None:
        self.nodes.append(node)
        for _, condition, _ in node.context.readers:
            self._waitset.attach(condition)

    def wake(self) -> None:
        self._guard.set(True)

    def spin_once(self, timeout: float = 0.1) -> None:
        now = time.monotonic()
        due = [t[1] for n in self.nodes for t in n.context.timers]
        wait = max(0.0, min([timeout, *(d - now for d in due)]))
        self._waitset.wait(duration(microseconds=int(wait * 1e6)))
        self._guard.set(False)
        for node in list(self.nodes):
            for reader, _, callback in node.context.readers:
                for sample in reader.take(N=64):
                    if sample.sample_info.valid_data:  # a disposed writer leaves invalid samples
                        callback([(d.label, d.size, d.stride) for d in sample.layout.dim],
                                 sample.layout.data_offset, sample.data)
            now = time.monotonic()
            for entry in node.context.timers:
                if entry[1] <= now:
                    entry[1] = max(entry[1] + entry[0], now)
                    entry[2]()
        for node in [n for n in self.nodes if n.context.done]:
            self._retire(node)

    def _retire(self, node) -> None:
        """Take a finished node off the waitset and delete its entities."""
        for _, condition, _ in node.context.readers:
            self._waitset.detach(condition)
        node.context.close()
        self.nodes.remove(node)

    def shutdown(self) -> None:
        """Retire every node (for ``finally`` blocks of tools and tests)."""
        for node in list(self.nodes):
            self._retire(node)

    def spin(self) -> None:
        while self.nodes:
            self.spin_once()

    def spin_until_interrupted(self) -> int:
        """``spin()`` for a command's main: 0 when every node is done, 130 on Ctrl-C."""
        try:
            self.spin()
        except KeyboardInterrupt:
            return 130
        return 0
